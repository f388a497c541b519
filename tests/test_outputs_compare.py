"""`v2f compare`: Table I from the registry, in every format, and its one-line refusals."""

from __future__ import annotations

import csv
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from outputs_runs import one_error_line
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.registry.runs import RunFolder

runner = CliRunner()
#: The cost rows under the front's: env steps per run.
COST = ["training steps", "replay steps"]


def compare(*args, fmt="json"):
    result = runner.invoke(app, ["compare", *args, "--episodes", "2", "--format", fmt])
    assert result.exit_code == 0, result.output
    return result.stdout


def clone(root, run, new_id, **changes):
    shutil.copytree(root / run, root / new_id)
    path = root / new_id / "run.json"
    record = json.loads(path.read_text()) | {"id": new_id} | changes
    path.write_text(json.dumps(record))


def test_default_is_latest_run_of_each_label_with_cached_numbers(runs):
    root, ccs, ppo = runs
    data = json.loads(compare())
    assert data["env"] == "toy"
    assert data["rows"] == ["R1", "R2", "env return", "episode length"]
    assert [c["label"] for c in data["columns"]] == ["PPO (R1)", "PPO_CCS"]
    for col, run in zip(data["columns"], [ppo, ccs], strict=True):
        (entry,) = col["runs"]
        assert entry["run"] == run and col["n_runs"] == 1 and col["n_episodes"] == 2
        blob = json.loads(Path(entry["cache_file"]).read_text())
        selected = json.loads((root / run / "run.json").read_text())["summary"]["selected"]
        assert blob["policy"] == entry["policy"] == selected
        assert col["mean"] == [*blob["mean"], blob["scalar_mean"], blob["length_mean"]]
        assert col["std"] == [*blob["std"], blob["scalar_std"], blob["length_std"]]


def test_make_runs_comparison_has_a_column_for_ppo_on_the_env_reward(runs):
    """`make run` trains PPO on the env reward beside the paper's two baselines; its
    `v2f compare --env` takes the latest run of every label, so that one gets a column."""
    root, ccs, ppo = runs
    train = ["train", "toy", "--algo", "ppo", "--objective", "env", "--steps", "512"]
    result = runner.invoke(app, [*train, "--envs", "4", "--num-steps", "64"])
    assert result.exit_code == 0, result.output
    data = json.loads(compare("--env", "toy"))
    labels = [c["label"] for c in data["columns"]]
    assert labels == ["PPO (R1)", "PPO (env reward)", "PPO_CCS"]
    env_ppo = data["columns"][1]["runs"][0]["run"]
    assert env_ppo not in (ccs, ppo)
    assert RunFolder(root / env_ppo).load().config["objective"] == "env"


def test_every_format_carries_the_same_numbers(runs):
    data = json.loads(compare())
    every = list(csv.DictReader(io.StringIO(compare(fmt="csv"))))
    rows = [r for r in every if r["objective"] in data["rows"]]
    assert len(rows) == len(data["rows"]) * len(data["columns"])
    front_rows = [r for r in every if r["objective"] not in [*data["rows"], *COST]]
    assert len(front_rows) == 7 * len(data["columns"])  # toy: no test preferences
    for r in front_rows:
        front = next(c for c in data["columns"] if c["label"] == r["label"])["front"]
        expected = {
            "hypervolume": (front["hypervolume_mean"], front["hypervolume_std"]),
            "expected utility": (front["expected_utility_mean"], front["expected_utility_std"]),
            "hypervolume, union": (front["union"]["hypervolume"], None),
            "expected utility, union": (front["union"]["expected_utility"], None),
            "policies, union": (front["union"]["policies"], None),
            "raw hypervolume": (front["raw_hypervolume_mean"], front["raw_hypervolume_std"]),
            "raw hypervolume, union": (front["union"]["raw_hypervolume"], None),
        }[r["objective"]]
        assert int(r["n_runs"]) == 1 and r["n_episodes"] == ""
        assert float(r["mean"]) == expected[0]
        assert (r["std"] == "") if expected[1] is None else float(r["std"]) == expected[1]
    for r in rows:
        col = next(c for c in data["columns"] if c["label"] == r["label"])
        i = data["rows"].index(r["objective"])
        assert float(r["mean"]) == col["mean"][i] and float(r["std"]) == col["std"][i]
        assert int(r["n_runs"]) == col["n_runs"] and int(r["n_episodes"]) == col["n_episodes"]

    md = [line for line in compare(fmt="markdown").splitlines() if line.startswith("|")]
    header = [c.strip() for c in md[0].strip("|").split("|")]
    assert header[1].startswith("PPO (R1) (1 run, 2 ep.)")
    n_rows = len(data["rows"])
    assert [line.split("|")[1].strip() for line in md[2 + n_rows :]] == [
        "hypervolume",
        "expected utility",
        "hypervolume, union",
        "expected utility, union",
        "policies, union",
        "raw hypervolume",
        "raw hypervolume, union",
        *COST,
    ]
    for line, (i, row) in zip(md[2 : 2 + n_rows], enumerate(data["rows"]), strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0] == row
        for cell, col in zip(cells[1:], data["columns"], strict=True):
            assert cell == f"{col['mean'][i]:.2f} ± {col['std'][i]:.2f}"

    tex = compare(fmt="latex")
    assert r"\begin{tabular}{lrr}" in tex and r"PPO\_CCS" in tex
    col = data["columns"][1]
    assert f"${col['mean'][0]:.2f} \\pm {col['std'][0]:.2f}$" in tex
    hv = col["front"]
    assert f"${hv['hypervolume_mean']:.4f} \\pm {hv['hypervolume_std']:.4f}$" in tex

    table = compare(fmt="table")
    assert "PPO_CCS" in table and "episode length" in table


def test_front_quality_is_the_ccs_engines_metrics_of_the_evaluated_policies(runs):
    from v2f_cli.ccs.metrics import eum_weights, expected_utility, hypervolume

    root, ccs, ppo = runs
    data = json.loads(compare())

    def offered(run):
        names = RunFolder(root / run).load().summary.offered  # members, selected, refined
        return np.array(
            [
                json.loads((root / run / "eval" / f"{n}-n2-s0.json").read_text())["mean"]
                for n in names
            ]
        )

    values = {run: offered(run) for run in (ppo, ccs)}
    assert len(values[ppo]) == 1 and len(values[ccs]) >= 2  # PPO: its one policy
    # toy has no front block: reference and spans from the range of every policy compared
    every = np.concatenate(list(values.values()))
    lo, hi = every.min(axis=0), every.max(axis=0)
    ref = lo - 0.01 * (hi - lo)
    scale = data["front_scale"]
    assert scale["source"] == "range"
    np.testing.assert_allclose(scale["reference"], ref)
    np.testing.assert_allclose(scale["span"], hi - ref)
    for col, run in zip(data["columns"], [ppo, ccs], strict=True):
        z = (values[run] - ref) / (hi - ref)
        (per_run,) = col["front"]["per_run"]
        assert per_run["policies"] == len(z)
        assert per_run["hypervolume"] == pytest.approx(hypervolume(z, np.zeros(2)))
        assert per_run["expected_utility"] == pytest.approx(
            expected_utility(z, eum_weights(2, 100, 0))
        )
        assert col["front"]["hypervolume_std"] == 0.0  # one run per column
        assert col["front"]["union"] == per_run
    # the CCS holds the trade-offs, the one PPO policy is a single point
    ccs_col = data["columns"][1]["front"]
    assert ccs_col["union"]["hypervolume"] > 0


def test_a_label_pools_its_runs(runs):
    root, _, ppo = runs
    clone(root, ppo, "zz-second-seed", seed=1)
    data = json.loads(compare("ppo (r1)"))
    (col,) = data["columns"]
    assert col["n_runs"] == 2 and col["n_episodes"] == 4
    assert {r["run"] for r in col["runs"]} == {ppo, "zz-second-seed"}
    blob = json.loads(Path(col["runs"][0]["cache_file"]).read_text())
    pooled = np.concatenate([np.asarray(blob["returns"])] * 2)
    np.testing.assert_allclose(col["mean"][:2], pooled.mean(axis=0))


def test_bad_input(runs, tmp_path):
    root, ccs, ppo = runs
    clone(root, ppo, "zz-other-env", env="toy3")
    line = one_error_line(runner.invoke(app, ["compare", ccs, "zz-other-env"]))
    assert "different envs" in line
    line = one_error_line(runner.invoke(app, ["compare", "no-such-thing"]))
    assert "neither a run nor the label" in line
    empty = tmp_path / "empty"
    line = one_error_line(runner.invoke(app, ["compare", "--runs-dir", str(empty)]))
    assert "no finished runs" in line


def test_single_objective_vs_ppo_ccs_gives_every_single_objective_label(runs):
    """The design card's usage: one column per single-objective label, then PPO_CCS."""
    root, ccs, ppo = runs
    record = json.loads((root / ppo / "run.json").read_text())
    config = record["config"] | {"objective": "target2"}
    clone(root, ppo, "20990101-000000-toy-ppo-r2", label="PPO (R2)", config=config)
    data = json.loads(compare("single-objective", "vs", "PPO_CCS"))
    labels = [c["label"] for c in data["columns"]]
    assert sorted(labels[:2]) == ["PPO (R1)", "PPO (R2)"] and labels[2] == "PPO_CCS"
    assert data == json.loads(compare("single-objective", "VS", "ppo_ccs"))
    md = compare("single-objective", "vs", "PPO_CCS", fmt="markdown")
    header = md.splitlines()[0]
    assert all(label in header for label in labels)
    rows = list(
        csv.DictReader(io.StringIO(compare("single-objective", "vs", "PPO_CCS", fmt="csv")))
    )
    assert {r["label"] for r in rows} == set(labels)
    tex = compare("single-objective", "vs", "PPO_CCS", fmt="latex")
    assert all(label.replace("_", r"\_") in tex for label in labels)
    table = compare("single-objective", "vs", "PPO_CCS", fmt="table")
    assert "PPO (R2)" in table and "PPO_CCS" in table


def test_single_objective_with_no_such_runs_is_one_line(runs):
    root, ccs, ppo = runs
    shutil.rmtree(root / ppo)
    line = one_error_line(runner.invoke(app, ["compare", "single-objective", "vs", "PPO_CCS"]))
    assert "no finished single-objective runs" in line and "--algo ppo" in line
    line = one_error_line(runner.invoke(app, ["compare", "vs"]))
    assert "nothing to compare" in line


def test_labels_without_env_take_the_env_every_name_has(runs):
    """A PPO run on another env, newer than all, does not break the design card's usage."""
    root, ccs, ppo = runs
    clone(root, ppo, "20990101-000000-toy3-ppo", env="toy3", created="2099-01-01T00:00:00")
    data = json.loads(compare("single-objective", "vs", "PPO_CCS"))
    assert data["env"] == "toy" and [c["label"] for c in data["columns"]] == ["PPO (R1)", "PPO_CCS"]
    only = json.loads(compare("single-objective"))
    assert only["env"] == "toy3"


def test_a_sweep_over_several_envs_is_compared_one_env_at_a_time(runs):
    from v2f_cli.sweep.record import open_or_create, save_record
    from v2f_cli.sweep.spec import SweepSpec

    root, ccs, _ = runs
    clone(root, ccs, "20990101-000000-toy3-ppo-ccs-0000", env="toy3")
    spec = SweepSpec.model_validate(
        {"name": "two-envs", "envs": ["toy", "toy3"], "methods": [{"algo": "ppo-ccs"}]}
    )
    record = open_or_create(root, spec)
    for trial, run in zip(record.trials, [ccs, "20990101-000000-toy3-ppo-ccs-0000"], strict=True):
        trial.status, trial.run = "finished", run
    save_record(root, record)
    mixed = runner.invoke(app, ["compare", "--sweep", record.id])
    assert "runs from different envs" in one_error_line(mixed) and "--env" in mixed.output
    data = json.loads(compare("--sweep", record.id, "--env", "toy"))
    assert data["env"] == "toy" and [r["run"] for c in data["columns"] for r in c["runs"]] == [ccs]
    missing = runner.invoke(app, ["compare", "--sweep", record.id, "--env", "reacher"])
    assert "no finished trial on reacher (it has toy, toy3)" in one_error_line(missing)


def _evaluated_values(root, run):
    names = RunFolder(root / run).load().summary.offered
    return np.array(
        [json.loads((root / run / "eval" / f"{n}-n2-s0.json").read_text())["mean"] for n in names]
    )


def test_without_a_front_block_there_are_no_test_preferences_and_raw_hv_is_stated(runs):
    data = json.loads(compare())
    assert data["test_weights"] is None
    assert all(c["preferences"] is None for c in data["columns"])
    span = np.prod(data["front_scale"]["span"])
    for col in data["columns"]:
        union = col["front"]["union"]
        assert union["raw_hypervolume"] == pytest.approx(union["hypervolume"] * span)
    table = " ".join(compare(fmt="table").split())
    assert "no test preferences: env preset 'toy' has no front block" in table
    assert "utility at w=" not in compare(fmt="latex") + compare(fmt="csv")


def test_a_front_block_gives_utilities_and_losses_in_every_format(runs, tmp_path, monkeypatch):
    """toy with a front block (a user preset of the same name): each column's utility at
    the 5 test weights, its loss against the table's best, and raw HV, in every format."""
    from v2f_cli.envs.presets import get_preset

    root, ccs, ppo = runs
    compare()  # evaluates every offered policy (2 episodes, seed 0) into the cache
    values = {run: _evaluated_values(root, run) for run in (ppo, ccs)}
    every = np.concatenate(list(values.values()))
    ref = every.min(axis=0) - 1.0
    span = every.max(axis=0) - ref + 1.0
    preset = get_preset("toy").model_dump() | {
        "front": {"reference": ref.tolist(), "span": span.tolist()}
    }
    (tmp_path / "toy.json").write_text(json.dumps(preset))
    monkeypatch.setenv("V2F_PRESETS_PATH", str(tmp_path))

    data = json.loads(compare())
    assert data["front_scale"]["source"] == "preset"
    t = np.linspace(0, 1, 5)
    weights = np.column_stack([t, 1 - t])
    np.testing.assert_allclose(data["test_weights"], weights)
    # by hand: per column the best w.z of its policies, the loss against the best column
    u = np.array([np.max(weights @ ((values[r] - ref) / span).T, axis=1) for r in (ppo, ccs)])
    loss = u.max(axis=0) - u
    for k, col in enumerate(data["columns"]):
        prefs = col["preferences"]
        np.testing.assert_allclose(prefs["utilities"], u[k])
        np.testing.assert_allclose(prefs["loss"], loss[k], atol=1e-12)
        assert prefs["loss_max"] == pytest.approx(loss[k].max())
        assert prefs["loss_mean"] == pytest.approx(loss[k].mean())
        union = col["front"]["union"]
        assert union["raw_hypervolume"] == pytest.approx(union["hypervolume"] * np.prod(span))
    assert min(c["preferences"]["loss_max"] for c in data["columns"]) >= 0
    assert np.allclose(loss.min(axis=0), 0)  # some column is the best at each weight

    names = [f"utility at w=({a:g}, {b:g})" for a, b in weights]
    names += ["utility loss, max", "utility loss, mean"]
    lines = list(csv.DictReader(io.StringIO(compare(fmt="csv"))))
    for col in data["columns"]:
        mine = {r["objective"]: r for r in lines if r["label"] == col["label"]}
        p = col["preferences"]
        for name, value in zip(
            names, [*p["utilities"], p["loss_max"], p["loss_mean"]], strict=True
        ):
            assert float(mine[name]["mean"]) == value and mine[name]["std"] == ""
        raw = mine["raw hypervolume, union"]
        assert float(raw["mean"]) == col["front"]["union"]["raw_hypervolume"]

    tex = compare(fmt="latex")
    for name in names:
        (line,) = [x for x in tex.splitlines() if x.startswith(name + " &")]
    cells = [c.strip().strip("$") for c in line.removesuffix(r"\\").split("&")[1:]]
    assert cells == [f"{c['preferences']['loss_mean']:.4f}" for c in data["columns"]]
    md = compare(fmt="markdown")
    assert all(f"| {name} |" in md for name in names)
    table = compare(fmt="table")
    assert "utility loss, max" in table and "raw hypervolume" in table


def test_each_column_states_its_training_and_replay_steps_in_every_format(runs):
    root, ccs, ppo = runs
    data = json.loads(compare())
    totals = {r: json.loads((root / r / "run.json").read_text())["totals"] for r in (ccs, ppo)}
    cost = {c["label"]: c["cost"] for c in data["columns"]}
    for label, run in (("PPO_CCS", ccs), ("PPO (R1)", ppo)):
        assert cost[label]["training_steps"] == totals[run]["steps"]
        assert cost[label]["replay_steps"] == totals[run]["replay_steps"]
    ccs_cost = cost["PPO_CCS"]
    assert ccs_cost["replay_steps"] > 0 and cost["PPO (R1)"]["replay_steps"] == 0
    assert ccs_cost["replay_share"] == ccs_cost["replay_steps"] / ccs_cost["training_steps"]
    lines = list(csv.DictReader(io.StringIO(compare(fmt="csv"))))
    for r in (line for line in lines if line["objective"] in COST):
        key = "training_steps" if r["objective"] == "training steps" else "replay_steps"
        assert float(r["mean"]) == cost[r["label"]][key] and r["std"] == ""
    assert sum(1 for line in lines if line["objective"] in COST) == 2 * len(data["columns"])
    share = f"{100 * ccs_cost['replay_share']:.1f}%"
    replays = f"{ccs_cost['replay_steps']:,.0f} ({share})"
    md = {line.split("|")[1].strip(): line for line in compare(fmt="markdown").splitlines()}
    assert md["replay steps"].rstrip(" |").endswith(replays)  # PPO_CCS is the last column
    assert f"| {ccs_cost['training_steps']:,.0f} |" in md["training steps"]
    assert replays.replace("%", r"\%") in compare(fmt="latex")
    assert "replay steps" in compare(fmt="table")
