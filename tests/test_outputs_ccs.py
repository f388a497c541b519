"""`v2f ccs RUN`: S, corners and Delta_r from the log; the --plot PNG; a ppo run has no CCS."""

from __future__ import annotations

import json

import numpy as np
import pytest
from outputs_runs import one_error_line
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.learn.records import TOPIC_CCS, TOPIC_IORM
from v2f_cli.registry.mcap_log import read_log
from v2f_cli.registry.runs import RunFolder

runner = CliRunner()


def test_json_is_the_log_and_the_record(runs):
    root, ccs, _ = runs
    result = runner.invoke(app, ["ccs", ccs, "--format", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    summary = json.loads((root / ccs / "run.json").read_text())["summary"]
    logged = [m.data for m in read_log(root / ccs / "log.mcap", [TOPIC_CCS])]
    iorm = [m.data for m in read_log(root / ccs / "log.mcap", [TOPIC_IORM])]

    assert [m["snapshot"] for m in data["members"]] == [m["snapshot"] for m in summary["ccs"]]
    for shown, kept in zip(data["members"], summary["ccs"], strict=True):
        assert shown["raw"] == kept["raw"] and shown["weight"] == kept["weight"]
        assert shown["utility"] == pytest.approx(kept["utility"])
        assert shown["selected"] == (kept["snapshot"] == summary["selected"])
        assert (root / ccs / "policies" / f"{shown['snapshot']}.pt").is_file()
    # a finished run's bound: over the whole simplex, as its summary keeps it
    final = summary["final_bound"]
    for key in ("corner_weights", "improvements", "marginal_weight", "converged"):
        assert data[key] == final[key]
    assert (data["delta_max"], data["delta_r"]) == (summary["delta_max"], summary["delta_r"])
    assert data["bound_over"] == "simplex"
    assert [h["delta_r"] for h in data["history"]] == [d["delta_r"] for d in logged]
    assert [h["episodes"] for h in data["history"]] == [d["episodes"] for d in logged]
    assert np.all(np.diff([h["episodes"] for h in data["history"]]) >= 0)
    assert [r["W"] for r in data["iorm"]] == [d["W"] for d in iorm]
    assert data["plot"] is None
    # front quality of the evaluated CCS (10 episodes from seed 0, from the eval cache)
    front = data["front"]
    names = RunFolder(root / ccs).load().summary.offered  # members, selected, refined
    assert front["evaluated"] == names and front["policies"] == len(names)
    assert (front["episodes"], front["seed"]) == (10, 0)
    from v2f_cli.ccs.metrics import eum_weights, expected_utility, hypervolume

    means = np.array(
        [json.loads((root / ccs / "eval" / f"{n}-n10-s0.json").read_text())["mean"] for n in names]
    )
    z = (means - np.asarray(front["scale"]["reference"])) / np.asarray(front["scale"]["span"])
    assert front["hypervolume"] == pytest.approx(hypervolume(z, np.zeros(2)))
    assert front["expected_utility"] == pytest.approx(expected_utility(z, eum_weights(2, 100, 0)))


def test_table_and_plot(runs, tmp_path):
    _, ccs, _ = runs
    png = tmp_path / "ccs.png"
    result = runner.invoke(app, ["ccs", ccs, "--plot", str(png)])
    assert result.exit_code == 0, result.output
    for word in (
        "Corner weights",
        "Delta_r over training",
        "(selected)",
        "marginal",
        "hypervolume",
    ):
        assert word in result.stdout
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 10_000
    assert not list(tmp_path.glob(".*tmp*"))  # written atomically, no leftovers


def test_infinite_delta_r_is_marked_not_plotted(runs, tmp_path):
    from v2f_cli.report.ccs_report import ccs_run_data
    from v2f_cli.report.plots import ccs_figure

    root, ccs, _ = runs
    folder = RunFolder(root / ccs)
    data = ccs_run_data(folder, folder.load())
    data["history"][0]["delta_r"] = None
    path = ccs_figure(data, tmp_path / "inf.png")
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_bad_input(runs, tmp_path):
    root, ccs, ppo = runs
    line = one_error_line(runner.invoke(app, ["ccs", ppo]))
    assert "single-objective PPO" in line and "no CCS" in line
    assert "no run 'gone'" in one_error_line(runner.invoke(app, ["ccs", "gone"]))
    line = one_error_line(runner.invoke(app, ["ccs", ccs, "--plot", "/no/such/dir/x.png"]))
    assert "cannot write plot" in line
    pts = tmp_path / "p.json"
    pts.write_text("[[1, 2]]")
    assert "not both" in one_error_line(runner.invoke(app, ["ccs", ccs, "--points", str(pts)]))


def test_a_delta_r_above_one_says_the_bound_is_below_the_gap():
    """Seed 2 of the paper-shape grid ended with Delta_max 0.17313 and Delta_r 14.7681:
    |V_US| = 0.17313 / 14.7681 = 0.01172 at the marginal weight."""
    from v2f_cli.report.bound_text import delta_r_note

    (line,) = delta_r_note(0.17313, 14.7681)
    assert "0.01172" in line and "less than the gap" in line
    assert delta_r_note(0.17313, 0.5) == []  # an ordinary ratio needs no note
    assert delta_r_note(None, None) == [] and delta_r_note(0.0, 0.0) == []


def test_the_final_bound_reads_as_in_the_train_summary(runs):
    from v2f_cli.report.bound_text import bound_meaning
    from v2f_cli.report.ccs_report import ccs_run_data, summary_lines

    root, ccs, _ = runs
    folder = RunFolder(root / ccs)
    data = ccs_run_data(folder, folder.load())
    gap = f"{data['delta_max']:.5f}"
    first, meaning = summary_lines(data)[:2]
    assert f"Delta_max {gap} normalised units (objective / its scale)" in first
    assert f"Delta_r {data['delta_r']:.4f} (relative: Delta_max / |V_US|" in first
    assert meaning == bound_meaning(data["delta_max"], True, data["converged"])
    assert f"by more than {gap} normalised units" in meaning


def test_the_plot_draws_s_from_the_values_s_keeps(runs):
    """S's points are the replayed values AOLS got (value_by = eval at the defaults): each
    member's snapshot meta and the /ccs record it entered by, not training returns."""
    from v2f_cli.learn.snapshots import load_snapshot
    from v2f_cli.report.ccs_report import ccs_run_data
    from v2f_cli.report.plots import s_points

    root, ccs, _ = runs
    folder = RunFolder(root / ccs)
    data = ccs_run_data(folder, folder.load())
    assert data["value_by"] == "eval"
    points, measured = s_points(data)
    logged = [m.data for m in read_log(folder.log_path, [TOPIC_CCS])]
    entered = {d["snapshot"]: d for d in logged if d["snapshot"]}
    for point, member in zip(points, data["members"], strict=True):
        name = member["snapshot"]
        meta = load_snapshot(folder.policies / f"{name}.pt").meta
        assert meta["measured_by"] == "eval"
        assert point.tolist() == meta["measured_raw"]
        if name in entered:  # the untrained policy enters S before any /ccs record
            assert point.tolist() == entered[name]["measured_raw"]
            assert point.tolist() != entered[name]["training_raw"]  # what training measured
    assert "deterministic replays" in measured and "value_by = eval" in measured
    by_training = s_points(data | {"value_by": "training"})[1]
    assert "training episodes" in by_training and "replays" not in by_training


def iorm_phases(phases: int, per_phase: int = 3) -> list[dict]:
    """Synthetic /iorm records: ``per_phase`` iterations in each of phases 1..phases."""
    records = []
    for phase in range(1, phases + 1):
        for k in range(per_phase):
            step = 100 * (phase * per_phase + k)
            records.append({"step": step, "phase": phase, "row": phase - 1, "W": [[1.0]]})
    return records


def test_the_iorm_panel_shows_every_phase_end():
    """Four phases (Ant): the first record and all four ends, where 4 heatmaps dropped one."""
    from v2f_cli.report.plots import w_moments, w_note

    iorm = iorm_phases(4)
    moments = w_moments(iorm)
    assert moments.first is iorm[0] and moments.left_out == []
    assert [r["phase"] for r in moments.ends] == [1, 2, 3, 4]
    assert all(r is iorm[3 * p + 2] for p, r in enumerate(moments.ends))  # each phase's last
    assert w_note({"iorm": iorm}) is None
    single = iorm_phases(1, per_phase=1)  # the first record is the only phase end
    assert w_moments(single).first is None and w_moments(single).ends == single


def test_too_many_phases_for_the_panel_are_named(runs, tmp_path, monkeypatch):
    from v2f_cli.report import ccs_report
    from v2f_cli.report.plots import MAX_HEATMAPS, w_moments, w_note

    iorm = iorm_phases(MAX_HEATMAPS + 2)
    moments = w_moments(iorm)
    shown = [r["phase"] for r in moments.ends]
    assert len(shown) == MAX_HEATMAPS and shown[0] == 1 and shown[-1] == MAX_HEATMAPS + 2
    assert sorted(shown + moments.left_out) == list(range(1, MAX_HEATMAPS + 3))
    assert len(moments.left_out) == 2 and moments.first is None
    note = w_note({"iorm": iorm})
    assert note is not None
    phases = ", ".join(map(str, moments.left_out))
    assert f"leave out the end of phases {phases}: the figure has room for {MAX_HEATMAPS}" in note

    real = ccs_report.ccs_run_data
    monkeypatch.setattr(ccs_report, "ccs_run_data", lambda *a: real(*a) | {"iorm": iorm})
    _, ccs, _ = runs
    result = runner.invoke(app, ["ccs", ccs, "--plot", str(tmp_path / "w.png")])
    assert result.exit_code == 0, result.output
    assert note in " ".join(result.stdout.split())  # printed, whatever the console wraps
    assert (tmp_path / "w.png").read_bytes()[:4] == b"\x89PNG"
