"""The command line as a user meets it: help, envs, and honest not-yet-built commands."""

from __future__ import annotations

import json
import subprocess
import sys

from typer.testing import CliRunner

from v2f_cli.cli import app

runner = CliRunner()


def test_help_lists_every_command():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for command in ("train", "eval", "explain", "ccs", "compare", "runs", "envs"):
        assert command in result.stdout


def test_envs_prints_ants_four_objectives():
    result = runner.invoke(app, ["envs"])
    assert result.exit_code == 0
    for label in ("Rctrl", "Rcont", "Rsurv", "Rfor", "Ant-v5"):
        assert label in result.stdout


def test_envs_json_is_the_same_data():
    data = json.loads(runner.invoke(app, ["envs", "--format", "json"]).stdout)
    ant = next(e for e in data if e["name"] == "ant")
    assert [o["short"] for o in ant["objectives"]] == ["Rctrl", "Rcont", "Rsurv", "Rfor"]
    assert [o["direction"] for o in ant["objectives"]] == [
        "minimize",
        "minimize",
        "maximize",
        "maximize",
    ]
    assert {"toy", "toy3", "hopper"} <= {e["name"] for e in data}
    pooled = {e["name"] for e in data if e["envpool"]}
    assert {"ant", "halfcheetah", "swimmer", "humanoid"} == pooled


def test_python_dash_m_works():
    out = subprocess.run(
        [sys.executable, "-m", "v2f_cli", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.startswith("v2f ")
