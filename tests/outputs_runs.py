"""Tiny real runs on the toy task, trained once per test session and copied per test.

Two runs: PPO_CCS (``toy``, 2048 steps) and single-objective PPO on ``target1``
(1024 steps). Tests get a fresh copy of both in their own runs dir, so nothing a
test writes (eval caches, logs) leaks into another.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from typer.testing import CliRunner

from v2f_cli.cli import app

runner = CliRunner()
TINY = ["--envs", "4", "--num-steps", "64"]
_template: dict[str, Path] = {}


def _train(runs: Path, *args: str) -> str:
    before = {p.name for p in runs.iterdir()} if runs.exists() else set()
    result = runner.invoke(app, ["train", "toy", *args, *TINY, "--runs-dir", str(runs)])
    assert result.exit_code == 0, result.output
    (new,) = {p.name for p in runs.iterdir()} - before
    return new


def template_runs(tmp_path_factory) -> Path:
    """The trained runs dir (trained on first use); never write into it."""
    if "runs" not in _template:
        runs = tmp_path_factory.mktemp("outputs-template") / "runs"
        ccs = _train(runs, "--steps", "2048")
        ppo = _train(runs, "--algo", "ppo", "--objective", "target1", "--steps", "1024")
        (runs / "ids.json").write_text(json.dumps({"ccs": ccs, "ppo": ppo}))
        _template["runs"] = runs
    return _template["runs"]


def copy_runs(tmp_path_factory, dest: Path) -> tuple[Path, str, str]:
    """A private copy of the trained runs at ``dest``: (runs dir, PPO_CCS id, PPO id)."""
    template = template_runs(tmp_path_factory)
    shutil.copytree(template, dest, dirs_exist_ok=True)
    ids = json.loads((dest / "ids.json").read_text())
    (dest / "ids.json").unlink()
    return dest, ids["ccs"], ids["ppo"]


def cli_json(*args: str):
    """The parsed ``--format json`` output of a v2f command that must succeed."""
    result = runner.invoke(app, [*args, "--format", "json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def one_error_line(result) -> str:
    """The single ``error: ...`` line of a user mistake (exit 2, no traceback)."""
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    return lines[0]
