"""`v2f ccs --points`: JSON contents, the table, and one line + exit 2 for bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rich.console import Console
from typer.testing import CliRunner

from v2f_cli.ccs.metrics import hypervolume
from v2f_cli.cli import app
from v2f_cli.commands.ccs import ccs_result, ccs_table

runner = CliRunner()

DST = [[1, -1], [2, -3], [3, -5], [5, -7], [8, -8], [16, -9], [24, -13], [50, -14],
       [74, -17], [124, -19]]  # fmt: skip


def write(tmp_path, data, name="points.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


def test_json_output(tmp_path):
    path = write(tmp_path, {"objectives": ["treasure", "time"], "points": DST})
    result = runner.invoke(app, ["ccs", "--points", path, "--format", "json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert set(out) == {
        "objectives", "ccs", "corner_weights", "values_at_corners", "hypervolume",
        "reference_point",
    }  # fmt: skip
    assert out["objectives"] == ["treasure", "time"]
    assert out["ccs"] == [0, 9]
    # corners: e_1, the weight where 1 - 2 w1 ... (1,-1) and (124,-19) tie, e_2
    # w1 * 1 - (1 - w1) = 124 w1 - 19 (1 - w1)  ->  w1 = 18 / 141
    assert np.allclose(out["corner_weights"], [[1, 0], [18 / 141, 123 / 141], [0, 1]])
    assert np.allclose(out["values_at_corners"], [124, 18 / 141 - 123 / 141, -1])
    # default reference: min minus 1% of the range
    assert np.allclose(out["reference_point"], [1 - 1.23, -19 - 0.18])
    pts = np.array(DST, float)
    assert out["hypervolume"] == pytest.approx(hypervolume(pts[[0, 9]], out["reference_point"]))


def test_json_is_printed_like_every_other_command(tmp_path):
    """One JSON printer (commands/console.py: print_json), as in the README's example."""
    path = write(tmp_path, [[1, 0], [0, 1], [0.4, 0.4], [0.6, 0.6]])
    result = runner.invoke(app, ["ccs", "--points", path, "--format", "json"])
    assert result.exit_code == 0, result.output
    assert result.stdout == json.dumps(json.loads(result.stdout), indent=2) + "\n"


def test_bare_list_and_ref(tmp_path):
    path = write(tmp_path, [[1, 0], [0, 1], [0.2, 0.2], [1, 1]])
    result = runner.invoke(app, ["ccs", "--points", path, "--format", "json", "--ref", "0,0"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["objectives"] == ["o1", "o2"]
    assert out["ccs"] == [3]
    assert out["hypervolume"] == 1.0 and out["reference_point"] == [0.0, 0.0]


def test_zero_range_reference(tmp_path):
    path = write(tmp_path, [[1, 2], [1, 2]])
    out = json.loads(runner.invoke(app, ["ccs", "--points", path, "--format", "json"]).stdout)
    assert out["ccs"] == [0] and out["reference_point"] == [0.0, 1.0]
    assert out["hypervolume"] == 1.0


def test_table_output(tmp_path):
    path = write(tmp_path, {"objectives": ["treasure", "time"], "points": DST})
    result = runner.invoke(app, ["ccs", "--points", path])
    assert result.exit_code == 0, result.output
    assert "treasure" in result.stdout and "124" in result.stdout
    assert "hypervolume" in result.stdout


def test_table_function():
    pts = np.array(DST, float)
    result = ccs_result(["treasure", "time"], pts, None)
    console = Console(record=True, width=100)
    console.print(ccs_table(result, pts))
    text = console.export_text()
    assert "CCS: 2 of 10 points" in text
    rows = [line for line in text.splitlines() if "│" in line]
    assert [r.split("│")[1].strip() for r in rows] == ["0", "9"]


@pytest.mark.parametrize(
    ("content", "args", "needle"),
    [
        (None, [], "no such file"),
        ("{not json", [], "invalid JSON"),
        ([[1, 2], [1, 2, 3]], [], "row 1 has 3 values"),
        ("[[1, NaN], [0, 1]]", [], "NaN"),
        ("[[1, Infinity], [0, 1]]", [], "NaN or infinity"),
        ([[1], [2]], [], "at least 2"),
        ([], [], "no points"),
        ({"objectives": ["a"], "points": []}, [], "no points"),
        ({"objectives": ["a", "b", "c"], "points": [[1, 2]]}, [], "objective names"),
        ([[1, "x"]], [], "not a number"),
        ({"pts": [[1, 2]]}, [], "no 'points'"),
        ([[1, 2], [2, 1]], ["--ref", "0,0,0"], "one per objective"),
        ([[1, 2], [2, 1]], ["--ref", "a,b"], "numbers"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, content, args, needle):
    path = str(tmp_path / "missing.json") if content is None else write(tmp_path, content)
    result = runner.invoke(app, ["ccs", "--points", path, *args])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    assert needle in lines[0]


def test_run_mode_missing_run():
    result = runner.invoke(app, ["ccs", "runs/some-run"])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "no run 'runs/some-run'" in lines[0]


def test_no_arguments():
    result = runner.invoke(app, ["ccs"])
    assert result.exit_code == 2 and "--points" in result.output
