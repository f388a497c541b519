"""`v2f eval RUN`: deterministic replay, the cache (a hit does no simulation), /eval in the log."""

from __future__ import annotations

import json
import os
import socket

import numpy as np
import pytest
from outputs_runs import cli_json, one_error_line
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.learn.records import TOPIC_EVAL
from v2f_cli.registry.mcap_log import read_log
from v2f_cli.registry.runs import RunFolder

runner = CliRunner()


def eval_json(*args):
    return cli_json("eval", *args)


def test_eval_selected_is_cached_and_logged(runs):
    root, ccs, _ = runs
    folder = RunFolder(root / ccs)
    record = json.loads(folder.record_path.read_text())
    before = [(m.topic, m.data) for m in read_log(folder.log_path)]

    out = eval_json(ccs, "--episodes", "3", "--seed", "5")
    (res,) = out["results"]
    assert res["policy"] == record["summary"]["selected"] and res["selected"]
    assert not res["cached"] and res["episodes"] == 3 and res["seed"] == 5
    returns = np.asarray(res["returns"])
    assert returns.shape == (3, 2)
    np.testing.assert_allclose(res["mean"], returns.mean(axis=0))
    np.testing.assert_allclose(res["std"], returns.std(axis=0))
    # toy: the env's scalar reward is the sum of the components
    np.testing.assert_allclose(res["scalar_returns"], returns.sum(axis=1))
    assert res["lengths"] == [8, 8, 8]

    cache = folder.path / "eval" / f"{res['policy']}-n3-s5.json"
    assert res["cache_file"] == str(cache) and cache.is_file()
    after = [(m.topic, m.data) for m in read_log(folder.log_path)]
    assert after[: len(before)] == before  # nothing recorded is lost or changed
    (logged,) = [d for t, d in after[len(before) :]]
    assert after[-1][0] == TOPIC_EVAL
    assert logged["policy"] == res["policy"] and logged["episodes"] == 3 and logged["seed"] == 5
    assert logged["mean"] == res["mean"] and logged["step"] == record["totals"]["steps"]


def test_cache_hit_does_not_simulate(runs, monkeypatch):
    root, ccs, _ = runs
    first = eval_json(ccs, "--episodes", "2")["results"][0]
    cache = root / ccs / "eval" / f"{first['policy']}-n2-s0.json"
    log = root / ccs / "log.mcap"
    stamps = (cache.stat().st_mtime_ns, log.stat().st_mtime_ns)

    def no_simulation(*args, **kwargs):
        raise AssertionError("a cache hit must not simulate")

    monkeypatch.setattr("v2f_cli.learn.replays.run_episodes", no_simulation)
    second = eval_json(ccs, "--episodes", "2")["results"][0]
    assert second["cached"] and second["mean"] == first["mean"]
    assert (cache.stat().st_mtime_ns, log.stat().st_mtime_ns) == stamps
    # another key (seed) is a new evaluation
    with pytest.raises(AssertionError, match="must not simulate"):
        runner.invoke(app, ["eval", ccs, "--episodes", "2", "--seed", "1"], catch_exceptions=False)


def test_replay_is_deterministic_and_changed_snapshot_is_reevaluated(runs):
    root, ccs, _ = runs
    a = eval_json(ccs, "--policy", "final", "--episodes", "2")["results"][0]
    cache = root / ccs / "eval" / "final-n2-s0.json"
    cache.unlink()
    b = eval_json(ccs, "--policy", "final", "--episodes", "2")["results"][0]
    assert a["returns"] == b["returns"]
    # a snapshot replaced after the evaluation makes the cache stale
    snap = root / ccs / "policies" / "final.pt"
    (root / ccs / "policies" / "seg000.pt").replace(snap)
    c = eval_json(ccs, "--policy", "final", "--episodes", "2")["results"][0]
    assert not c["cached"] and c["snapshot_sha256"] != b["snapshot_sha256"]


def test_eval_all_covers_every_ccs_member(runs):
    root, ccs, _ = runs
    summary = json.loads((root / ccs / "run.json").read_text())["summary"]
    # the default refinement's policy is offered beside S, and --all evaluates it too
    assert summary["refined"]["snapshot"] == "final"
    offered = [m["snapshot"] for m in summary["ccs"]] + ["final"]
    out = eval_json(ccs, "--all", "--episodes", "1")
    assert [r["policy"] for r in out["results"]] == offered
    assert sum(r["selected"] for r in out["results"]) == 1
    logged = [m.data["policy"] for m in read_log(root / ccs / "log.mcap", [TOPIC_EVAL])]
    assert logged == offered


def test_eval_table_names_the_objectives(runs):
    _, ccs, ppo = runs
    result = runner.invoke(app, ["eval", ppo, "--episodes", "1"])
    assert result.exit_code == 0, result.output
    for word in ("R1", "R2", "env return", "length", "final (selected)"):
        assert word in result.stdout


def test_bad_input(runs):
    root, ccs, _ = runs
    assert "no run 'nope'" in one_error_line(runner.invoke(app, ["eval", "nope"]))
    line = one_error_line(runner.invoke(app, ["eval", ccs, "--policy", "seg999"]))
    assert "no snapshot 'seg999'" in line and "seg000" in line
    line = one_error_line(runner.invoke(app, ["eval", ccs, "--policy", "../run.json"]))
    assert "no snapshot" in line
    line = one_error_line(runner.invoke(app, ["eval", ccs, "--all", "--policy", "final"]))
    assert "not both" in line


def test_a_running_run_is_not_evaluated(runs):
    root, ccs, _ = runs
    path = root / ccs / "run.json"
    record = json.loads(path.read_text())
    record |= {"status": "running", "pid": os.getpid(), "host": socket.gethostname()}
    path.write_text(json.dumps(record))
    assert "still running" in one_error_line(runner.invoke(app, ["eval", ccs]))
    assert not (root / ccs / "eval").exists()


def _schemas(path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return {
        c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].data)
        for c in summary.channels.values()
    }


def test_appending_keeps_every_schema(runs):
    root, ccs, _ = runs
    log = root / ccs / "log.mcap"
    before = _schemas(log)
    eval_json(ccs, "--episodes", "1")
    eval_json(ccs, "--policy", "final", "--episodes", "1")
    after = _schemas(log)
    assert {t: s for t, s in after.items() if t != TOPIC_EVAL} == before
    assert after[TOPIC_EVAL][0] == "EvalRecord"
    assert [m.data["policy"] for m in read_log(log, [TOPIC_EVAL])][-1] == "final"
    assert not list((root / ccs).glob("log.mcap.append"))
