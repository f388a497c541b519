"""Run registry: folders, ids, status, and the `v2f runs` commands."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.errors import UserError
from v2f_cli.registry.checkpoints import load_checkpoint, save_checkpoint
from v2f_cli.registry.runs import (
    create_run,
    list_runs,
    make_run_id,
    open_run,
    resolve_runs_dir,
    shown_status,
)
from v2f_cli.registry.schema import CHECKPOINT

runner = CliRunner()


def new_run(runs_dir, **extra):
    fields = {"env": "toy", "algo": "ppo-ccs", "label": "PPO_CCS", "seed": 1} | extra
    return create_run(runs_dir, fields)


def test_run_folder_layout_and_record(isolated_runs_dir):
    folder, record = new_run(isolated_runs_dir, config={"steps": 10})
    assert folder.path.parent == isolated_runs_dir
    assert (folder.path / "run.json").is_file()
    assert folder.checkpoints.is_dir() and folder.policies.is_dir()
    data = json.loads(folder.record_path.read_text())
    assert data["status"] == "running" and data["config"] == {"steps": 10}
    assert {"python", "torch", "gymnasium", "mujoco", "v2f"} <= set(data["versions"])
    assert re.fullmatch(r"\d{8}-\d{6}-toy-ppo-ccs-[0-9a-f]{4}", record.id)


def test_ids_never_collide(isolated_runs_dir):
    ids = {new_run(isolated_runs_dir)[1].id for _ in range(30)}
    assert len(ids) == 30


def test_id_reads_as_what_it_is():
    from datetime import datetime

    rid = make_run_id("mo:mo-hopper-v5", "ppo", datetime(2026, 1, 2, 3, 4, 5))
    assert rid.startswith("20260102-030405-mo-mo-hopper-v5-ppo-")


def test_runs_dir_resolution(monkeypatch, tmp_path):
    monkeypatch.setenv("V2F_RUNS_DIR", str(tmp_path / "a"))
    assert resolve_runs_dir(None) == tmp_path / "a"
    assert resolve_runs_dir(tmp_path / "b") == tmp_path / "b"
    monkeypatch.delenv("V2F_RUNS_DIR")
    assert str(resolve_runs_dir(None)) == "runs"


def test_open_run_by_id_and_path(isolated_runs_dir, tmp_path):
    folder, record = new_run(isolated_runs_dir)
    assert open_run(record.id, isolated_runs_dir).path == folder.path
    assert open_run(str(folder.path)).path == folder.path
    with pytest.raises(UserError, match="not a run folder"):
        open_run(tmp_path)
    with pytest.raises(UserError, match="no run 'nope'"):
        open_run("nope", isolated_runs_dir)


def test_status_of_a_dead_process_is_stale(isolated_runs_dir):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    folder, record = new_run(isolated_runs_dir, pid=dead.pid)
    assert shown_status(record) == "running (stale)"
    record = folder.update(pid=os.getpid())
    assert shown_status(record) == "running"
    record = folder.update(status="failed", error="boom")
    assert shown_status(record) == "failed"


def test_unwritable_runs_dir_is_a_user_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(UserError, match="cannot create runs dir"):
        new_run(blocker / "runs")


def test_checkpoint_round_trip_and_damage(tmp_path):
    import torch

    path = tmp_path / "c" / "last.pt"
    save_checkpoint(path, {"w": torch.arange(3.0)}, {"rng": [2**100, 0.1], "name": "x"}, CHECKPOINT)
    tensors, meta = load_checkpoint(path, CHECKPOINT)
    assert torch.equal(tensors["w"], torch.arange(3.0))
    assert meta == {"rng": [2**100, 0.1], "name": "x"}
    assert not (tmp_path / "c" / "last.pt.tmp").exists()
    path.write_bytes(b"garbage")
    with pytest.raises(UserError, match="cannot be read"):
        load_checkpoint(path, CHECKPOINT)


def test_runs_list_empty_and_populated(isolated_runs_dir):
    result = runner.invoke(app, ["runs", "list"])
    assert result.exit_code == 0 and "No runs yet" in result.stdout
    _, first = new_run(isolated_runs_dir)
    folder, second = new_run(isolated_runs_dir, env="ant", label="PPO (Rfor)", algo="ppo")
    folder.update(status="finished")
    result = runner.invoke(app, ["runs", "list"])
    assert result.exit_code == 0
    assert first.id in result.stdout and second.id in result.stdout
    assert "finished" in result.stdout and "PPO (Rfor)" in result.stdout
    listed = json.loads(runner.invoke(app, ["runs", "list", "--format", "json"]).stdout)
    assert [r["id"] for r in listed] == [r.id for _, r in list_runs(isolated_runs_dir)]


def test_runs_show(isolated_runs_dir):
    _, record = new_run(isolated_runs_dir, config={"lr": 0.0003})
    result = runner.invoke(app, ["runs", "show", record.id])
    assert result.exit_code == 0
    shown = json.loads(result.stdout)
    assert shown["id"] == record.id and shown["config"] == {"lr": 0.0003}


def test_runs_show_bad_ref_is_one_line_exit_2(tmp_path):
    result = runner.invoke(app, ["runs", "show", str(tmp_path)])
    assert result.exit_code == 2
    assert result.stderr.strip().count("\n") == 0 and "not a run folder" in result.stderr
