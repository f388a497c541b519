"""`v2f compare`: Table I from the registry, in every format, and its one-line refusals."""

from __future__ import annotations

import csv
import io
import json
import shutil
from pathlib import Path

import numpy as np
from outputs_runs import one_error_line
from typer.testing import CliRunner

from v2f_cli.cli import app

runner = CliRunner()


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


def test_every_format_carries_the_same_numbers(runs):
    data = json.loads(compare())
    rows = list(csv.DictReader(io.StringIO(compare(fmt="csv"))))
    assert len(rows) == len(data["rows"]) * len(data["columns"])
    for r in rows:
        col = next(c for c in data["columns"] if c["label"] == r["label"])
        i = data["rows"].index(r["objective"])
        assert float(r["mean"]) == col["mean"][i] and float(r["std"]) == col["std"][i]
        assert int(r["n_runs"]) == col["n_runs"] and int(r["n_episodes"]) == col["n_episodes"]

    md = [line for line in compare(fmt="markdown").splitlines() if line.startswith("|")]
    header = [c.strip() for c in md[0].strip("|").split("|")]
    assert header[1].startswith("PPO (R1) (1 run, 2 ep.)")
    for line, (i, row) in zip(md[2:], enumerate(data["rows"]), strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0] == row
        for cell, col in zip(cells[1:], data["columns"], strict=True):
            assert cell == f"{col['mean'][i]:.2f} ± {col['std'][i]:.2f}"

    tex = compare(fmt="latex")
    assert r"\begin{tabular}{lrr}" in tex and r"PPO\_CCS" in tex
    col = data["columns"][1]
    assert f"${col['mean'][0]:.2f} \\pm {col['std'][0]:.2f}$" in tex

    table = compare(fmt="table")
    assert "PPO_CCS" in table and "episode length" in table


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
