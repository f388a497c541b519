"""The command line as a user meets it: help (every command, its defaults and --format
choices), envs, and the registry listing."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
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


COMMANDS = [["train"], ["eval"], ["explain"], ["ccs"], ["compare"], ["envs"]]
COMMANDS += [["runs", "list"], ["runs", "show"]]


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(command):
    result = runner.invoke(app, [*command, "--help"], env={"COLUMNS": "300"})
    assert result.exit_code == 0, result.output
    assert "--runs-dir" in result.stdout or command == ["envs"]


def wide_help(*command: str) -> str:
    result = runner.invoke(app, [*command, "--help"], env={"COLUMNS": "300"})
    assert result.exit_code == 0, result.output
    return " ".join(result.stdout.split())


def test_bracketed_defaults_in_help_are_not_eaten_as_markup():
    assert "seg007 [default: selected]" in wide_help("eval")
    explain = wide_help("explain")
    for default in ("range / 10", "the best value seen", "1"):
        assert f"[default: {default}]" in explain


@pytest.mark.parametrize(
    ("command", "choices"),
    [
        (["envs"], "table|json"),
        (["runs", "list"], "table|json"),
        (["eval"], "table|json"),
        (["ccs"], "table|json"),
        (["explain"], "text|json"),
        (["compare"], "table|markdown|latex|csv|json"),
    ],
)
def test_format_choices(command, choices):
    assert choices in wide_help(*command)
    result = runner.invoke(app, [*command, "--format", "xml"])
    assert result.exit_code == 2


def test_empty_registry_lists_as_json(tmp_path):
    result = runner.invoke(app, ["runs", "list", "--runs-dir", str(tmp_path), "--format", "json"])
    assert result.exit_code == 0 and json.loads(result.stdout) == []
