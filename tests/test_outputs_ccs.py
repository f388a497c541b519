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


def test_a_delta_r_above_one_says_the_bound_is_near_zero():
    """Seed 2 of the paper-shape grid ended with Delta_max 0.17313 and Delta_r 14.7681:
    |V_US| = 0.17313 / 14.7681 = 0.01172 at the marginal weight."""
    from v2f_cli.report.ccs_report import delta_r_note

    (line,) = delta_r_note(0.17313, 14.7681)
    assert "0.01172" in line and "near zero" in line
    assert delta_r_note(0.17313, 0.5) == []  # an ordinary ratio needs no note
    assert delta_r_note(None, None) == [] and delta_r_note(0.0, 0.0) == []
