"""Faults leave every run recoverable: a full disk at each file kind, kills, many readers.

A full disk is simulated in a subprocess by ``fault_inject.py``: the n-th file
opened for writing whose path holds a pattern fails with ENOSPC once it has
taken a given number of bytes. Each case checks what a failure must give (one
line on stderr, exit 1, the run marked failed, no temporary file, the last
checkpoint intact) and that ``v2f train --resume`` then completes the run.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from v2f_cli.learn.records import TOPIC_CCS, TOPIC_EVAL, TOPIC_IORM
from v2f_cli.learn.trainer_state import load_trainer_checkpoint
from v2f_cli.registry.mcap_log import read_log

HERE = Path(__file__).parent
# warm_share 0.5: the 16-iteration runs below keep three phase segments (AOLS records
# to lose and redo) where today's default 0.65 would leave one
SETTINGS = {"num_envs": 4, "num_steps": 64, "steps": 2048, "checkpoint_every": 1, "warm_share": 0.5}
ENV = dict(os.environ, PYTHONPATH=str(HERE.parent), COLUMNS="200")


def v2f(*args: str, fault: tuple[str, int, int] | None = None, timeout: float = 300):
    if fault is None:
        cmd = [sys.executable, "-m", "v2f_cli", *args]
    else:
        cmd = [sys.executable, str(HERE / "fault_inject.py"), *map(str, fault), *args]
    return subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=timeout)


def train_command(env: str, cfg: Path, runs: Path) -> list[str]:
    return [sys.executable, "-m", "v2f_cli", "train", env, "--config", str(cfg),
            "--runs-dir", str(runs)]  # fmt: skip


def start_until(cmd: list[str], prefix: str) -> subprocess.Popen:
    """Start ``cmd`` and read its output up to the first line starting with ``prefix``."""
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith(prefix):
            break
    return proc


def settings_file(tmp_path: Path, **changes) -> Path:
    path = tmp_path / "settings.json"
    path.write_text(json.dumps(SETTINGS | changes))
    return path


def only_run(runs: Path) -> Path:
    (run,) = [p for p in runs.iterdir() if (p / "run.json").is_file()]
    return run


def leftovers(run: Path) -> list[str]:
    """Temporary files a failed write must not leave."""
    names = [p.relative_to(run).as_posix() for p in run.rglob("*") if p.is_file()]
    return [n for n in names if n.endswith((".tmp", ".resume", ".append"))]


def one_failure_line(result, what: str) -> str:
    assert result.returncode == 1, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert line.startswith("error: cannot write") and what in line, line
    assert "No space left on device" in line and "free some space" in line
    return line


def assert_complete(run: Path) -> dict:
    """A finished run: readable log, CCS summary, every snapshot it names, a selection."""
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "finished", record["error"]
    summary = record["summary"]
    assert summary["selected"] and summary["ccs"]
    for name in [m["snapshot"] for m in summary["ccs"]] + [summary["selected"]]:
        assert (run / "policies" / f"{name}.pt").is_file(), name
    messages = list(read_log(run / "log.mcap"))
    assert any(m.topic == TOPIC_CCS for m in messages)
    return record


@pytest.mark.slow
@pytest.mark.parametrize(
    ("pattern", "nth", "room", "what"),
    [
        ("log.mcap", 1, 4000, "log.mcap"),
        ("last.pt", 3, 0, "checkpoints/last.pt"),
        ("last.pt", 1, 0, "checkpoints/last.pt"),
        ("policies", 2, 0, "policies/"),
        ("run.json", 4, 0, "run.json"),
    ],
    ids=["log", "checkpoint", "first-checkpoint", "snapshot", "run.json"],
)
def test_a_full_disk_fails_the_run_in_one_line_and_resume_completes_it(
    tmp_path, pattern, nth, room, what
):
    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path)
    failed = v2f("train", "toy", "--config", str(cfg), "--runs-dir", str(runs),
                 fault=(pattern, nth, room))  # fmt: skip
    line = one_failure_line(failed, what)
    run = only_run(runs)
    assert f"v2f train --resume {run}" in line
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "failed" and record["error"] in line
    assert leftovers(run) == []
    if not (run / "checkpoints" / "last.pt").is_file():
        assert "no checkpoint was written yet, so it starts over" in line
    else:
        assert "the last good checkpoint is kept" in line
        _, state = load_trainer_checkpoint(run / "checkpoints" / "last.pt")  # the last good one
        # run.json holds the totals of the last checkpoint it could be written after
        assert state.iteration >= record["totals"]["iterations"] > 0
        if pattern != "run.json":
            assert state.iteration == record["totals"]["iterations"]
    resumed = v2f("train", "--resume", str(run))
    assert resumed.returncode == 0, resumed.stderr
    assert_complete(run)


@pytest.mark.slow
def test_an_io_error_names_the_file_and_says_to_check_the_disk(tmp_path):
    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path)
    cmd = [sys.executable, str(HERE / "fault_inject.py"), "policies", "2", "0",
           *train_command("toy", cfg, runs)[3:]]  # fmt: skip
    failed = subprocess.run(
        cmd, env=ENV | {"V2F_FAULT_ERRNO": "EIO"}, capture_output=True, text=True, timeout=300
    )
    assert failed.returncode == 1, failed.stderr
    (line,) = failed.stderr.strip().splitlines()
    assert "policies/" in line and "Input/output error" in line and "check the disk" in line
    run = only_run(runs)
    assert leftovers(run) == [] and json.loads((run / "run.json").read_text())["status"] == "failed"


@pytest.mark.slow
def test_a_file_size_limit_fails_in_one_line_and_resume_completes(tmp_path):
    """EFBIG from RLIMIT_FSIZE, a real limit of the OS: Ant's checkpoint is ~190 kB."""
    import resource

    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path, **KILL_RUNS["ant"])
    cmd = train_command("ant", cfg, runs)

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (150_000, 150_000))

    failed = subprocess.run(
        cmd, env=ENV, capture_output=True, text=True, timeout=300, preexec_fn=limit
    )
    assert failed.returncode == 1, failed.stderr
    (line,) = failed.stderr.strip().splitlines()
    assert "cannot write" in line and "File too large" in line and "ulimit -f" in line
    run = only_run(runs)
    assert leftovers(run) == []
    assert json.loads((run / "run.json").read_text())["status"] == "failed"
    resumed = v2f("train", "--resume", str(run))
    assert resumed.returncode == 0, resumed.stderr
    assert_complete(run)


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() == 0, reason="root writes whatever the permissions say")
def test_a_permission_taken_away_while_running_fails_in_one_line(tmp_path):
    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path, steps=200_000)
    proc = start_until(train_command("toy", cfg, runs), "iter 2/")
    run = only_run(runs)
    (run / "checkpoints").chmod(0o500)
    try:
        _, err = proc.communicate(timeout=120)
    finally:
        (run / "checkpoints").chmod(0o700)
    assert proc.returncode == 1
    (line,) = err.strip().splitlines()
    assert "checkpoints/last.pt" in line and "Permission denied" in line
    assert json.loads((run / "run.json").read_text())["status"] == "failed"


def test_a_full_disk_at_the_first_write_says_so_in_one_line(tmp_path):
    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path)
    failed = v2f("train", "toy", "--config", str(cfg), "--runs-dir", str(runs),
                 fault=("run.json", 1, 0))  # fmt: skip
    one_failure_line(failed, "run.json")


@pytest.mark.slow
def test_a_full_disk_while_evaluating_keeps_the_cache_and_the_log_whole(tmp_path):
    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path)
    assert v2f("train", "toy", "--config", str(cfg), "--runs-dir", str(runs)).returncode == 0
    run = only_run(runs)
    before = [m for m in read_log(run / "log.mcap") if m.topic == TOPIC_EVAL]
    failed = v2f("eval", str(run), "--all", "--episodes", "2", fault=("/eval/", 2, 0))
    line = one_failure_line(failed, "/eval/")
    assert "run the command again" in line
    assert leftovers(run) == []
    stored = list((run / "eval").glob("*.json"))
    for path in stored:
        json.loads(path.read_text())  # every cache file parses
    after = [m for m in read_log(run / "log.mcap") if m.topic == TOPIC_EVAL]
    assert len(stored) == 1  # the first evaluation was stored, the second hit the full disk
    assert len(after) - len(before) == len(stored)  # logged: exactly what was stored
    again = v2f("eval", str(run), "--all", "--episodes", "2", "--format", "json")
    assert again.returncode == 0, again.stderr


@pytest.mark.slow
def test_progress_is_in_run_json_while_training(tmp_path):
    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path, steps=200_000)
    proc = start_until(train_command("toy", cfg, runs), "iter 4/")
    try:
        time.sleep(0.5)
        record = json.loads((only_run(runs) / "run.json").read_text())
        assert record["totals"]["iterations"] >= 3 and record["totals"]["steps"] >= 3 * 256
        assert record["totals"]["checkpoint_at"]
        listing = v2f("runs", "list", "--runs-dir", str(runs))
        assert " / 200,000" in listing.stdout
    finally:
        proc.kill()
        proc.communicate(timeout=60)


def messages(run: Path, topics: set[str]) -> list[tuple[str, str]]:
    """The run's training messages, without wall-clock fields (they differ run to run)."""
    out = []
    for m in read_log(run / "log.mcap"):
        if m.topic not in topics:
            continue
        data = dict(m.data)
        for key in ("steps_per_second", "wall_seconds"):
            data.pop(key, None)
        out.append((m.topic, json.dumps(data, sort_keys=True)))
    return out


def assert_same_training(cut: Path, whole: Path) -> None:
    """A killed and resumed run is complete and logged the uninterrupted run's training."""
    assert_complete(cut)
    topics = {"/train/update", TOPIC_IORM, TOPIC_CCS}
    assert messages(cut, topics) == messages(whole, topics)


KILL_RUNS = {  # 16 iterations each; the sync engine, so resumes are exact
    "toy": {"steps": 4096},
    "ant": {
        "engine": "sync",
        "num_envs": 2,
        "num_steps": 64,
        "steps": 2048,
        "select_episodes": 1,
        "value_episodes": 1,  # the untrained Ant stands 1000 steps per replay
    },  # fmt: skip
}


@pytest.mark.slow
@pytest.mark.parametrize("env", list(KILL_RUNS))
def test_killed_at_random_moments_and_resumed_it_ends_as_an_uninterrupted_run(tmp_path, env):
    """SIGKILL a little after random iterations (during the update, the checkpoint, the
    snapshot or the log writes that follow), and once after the last iteration (during
    the selection replays and run.json's summary), resuming each time."""
    cfg = settings_file(tmp_path, **KILL_RUNS[env])
    whole_runs, cut_runs = tmp_path / "whole", tmp_path / "cut"
    assert v2f("train", env, "--config", str(cfg), "--runs-dir", str(whole_runs)).returncode == 0
    whole = only_run(whole_runs)
    rng = random.Random(0)
    targets = [*sorted(rng.sample(range(2, 16), 3)), 16]
    cmd = train_command(env, cfg, cut_runs)
    for target in targets:
        proc = start_until(cmd, f"iter {target}/")
        time.sleep(rng.uniform(0.0, 0.3))  # into the update, checkpoint or log writes
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=60)
        cmd = [sys.executable, "-m", "v2f_cli", "train", "--resume", str(only_run(cut_runs))]
    cut = only_run(cut_runs)
    if json.loads((cut / "run.json").read_text())["status"] != "finished":
        finished = v2f("train", "--resume", str(cut))
        assert finished.returncode == 0, finished.stderr
    assert_same_training(cut, whole)


@pytest.mark.slow
@pytest.mark.parametrize("nth", [5, 16], ids=["mid-run", "last-iteration"])
def test_killed_just_after_a_checkpoint_the_resumed_log_misses_no_record(tmp_path, nth):
    """The checkpoint vouches for every record up to its step, so a kill right after it
    (the 5th, or the last iteration's) must find those records in the log already."""
    cfg = settings_file(tmp_path, steps=4096)  # 16 iterations, a checkpoint after each
    whole_runs, cut_runs = tmp_path / "whole", tmp_path / "cut"
    assert v2f("train", "toy", "--config", str(cfg), "--runs-dir", str(whole_runs)).returncode == 0
    cmd = [sys.executable, str(HERE / "kill_inject.py"), str(nth)]
    killed = subprocess.run(
        [*cmd, *train_command("toy", cfg, cut_runs)[3:]], env=ENV, capture_output=True, timeout=300
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    cut = only_run(cut_runs)
    assert load_trainer_checkpoint(cut / "checkpoints" / "last.pt")[1].iteration == nth
    finished = v2f("train", "--resume", str(cut))
    assert finished.returncode == 0, finished.stderr
    assert_same_training(cut, only_run(whole_runs))


@pytest.mark.slow
def test_four_concurrent_evaluations_lose_no_record(tmp_path):
    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path)
    assert v2f("train", "toy", "--config", str(cfg), "--runs-dir", str(runs)).returncode == 0
    run = only_run(runs)
    before = sum(1 for m in read_log(run / "log.mcap") if m.topic == TOPIC_EVAL)
    with ThreadPoolExecutor(4) as pool:
        done = list(pool.map(
            lambda _: v2f("eval", str(run), "--all", "--episodes", "3", "--format", "json"),
            range(4),
        ))  # fmt: skip
    made = 0
    for result in done:
        assert result.returncode == 0, result.stderr
        made += sum(1 for r in json.loads(result.stdout)["results"] if not r["cached"])
    after = sum(1 for m in read_log(run / "log.mcap") if m.topic == TOPIC_EVAL)
    assert after - before == made >= 1
    for path in (run / "eval").glob("*.json"):
        json.loads(path.read_text())
    assert leftovers(run) == []


@pytest.mark.slow
def test_two_resumes_at_once_one_wins_the_other_refuses_in_one_line(tmp_path):
    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path, steps=200_000)
    proc = start_until(train_command("toy", cfg, runs), "iter 2/")
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    run = only_run(runs)
    resume = [sys.executable, "-m", "v2f_cli", "train", "--resume", str(run)]
    first = start_until(resume, "iter ")  # the first resume holds the run
    try:
        second = v2f("train", "--resume", str(run))
        assert second.returncode == 2
        (line,) = second.stderr.strip().splitlines()
        assert line.startswith("error: ") and "another v2f process" in line
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    assert json.loads((run / "run.json").read_text())["status"] == "interrupted"


@pytest.mark.slow
def test_resume_removes_the_half_files_a_kill_left(tmp_path):
    runs = tmp_path / "runs"
    cfg = settings_file(tmp_path)
    proc = start_until(train_command("toy", cfg, runs), "iter 2/")
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    run = only_run(runs)
    for half in (run / "checkpoints" / ".last.pt.99999.tmp", run / ".run.json.99999.tmp"):
        half.write_bytes(b"half")  # what a writer killed mid-write leaves
    resumed = v2f("train", "--resume", str(run))
    assert resumed.returncode == 0, resumed.stderr
    assert leftovers(run) == []
    assert_complete(run)


def test_the_log_is_on_disk_before_each_checkpoint_and_not_fsynced_between(tmp_path, monkeypatch):
    """A checkpoint is fsynced; the log must be too, just before it, or an OS crash
    could leave the disk with a checkpoint ahead of the log. Other iterations only
    flush: an fsync each iteration would cost a disk wait each."""
    from learner_helpers import TINY, train

    real_fsync, synced = os.fsync, []

    def recording_fsync(fd: int) -> None:
        synced.append(Path(os.readlink(f"/proc/self/fd/{fd}")).name)
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", recording_fsync)
    settings = TINY | {"checkpoint_every": 3}  # 16 iterations
    folder, _, result = train(settings, tmp_path / "whole")
    assert result.status == "finished"
    log = folder.log_path.name
    saves = [i for i, name in enumerate(synced) if name.startswith(".last.pt.")]
    assert len(saves) == 16 // 3 + 1  # after iterations 3, 6, ..., 15 and the last
    assert all(synced[i - 1] == log for i in saves)
    assert synced.count(log) == len(saves)
    # a stop between checkpoints saves one too, after the log
    synced.clear()
    _, _, result = train(settings, tmp_path / "stopped", stop_after=4)
    assert result.status == "interrupted"
    saves = [i for i, name in enumerate(synced) if name.startswith(".last.pt.")]
    assert len(saves) == 2 and all(synced[i - 1] == log for i in saves)


def test_a_full_disk_in_this_process_fails_the_run_and_resume_completes_it(tmp_path, monkeypatch):
    """The fast tier's full disk (the subprocess cases above are slow): the second
    snapshot fails; the command says so in one line and exits 1, the run is marked
    failed with no half file, and ``--resume`` finishes it."""
    import builtins

    from fault_inject import install
    from learner_helpers import TINY
    from typer.testing import CliRunner

    from v2f_cli.cli import app

    runs = tmp_path / "runs"
    cfg = tmp_path / "settings.json"
    cfg.write_text(json.dumps({k: v for k, v in TINY.items() if k != "env"}))
    runner = CliRunner()
    train = ["train", "toy", "--config", str(cfg), "--runs-dir", str(runs)]
    with monkeypatch.context() as patch:
        patch.setattr(builtins, "open", builtins.open)  # put back when the context ends
        install("policies", 2, 0)
        failed = runner.invoke(app, train)
    assert failed.exit_code == 1, failed.output
    (line,) = failed.stderr.strip().splitlines()
    assert line.startswith("error: cannot write") and "policies/" in line
    assert "No space left on device" in line and "free some space" in line
    run = only_run(runs)
    assert f"v2f train --resume {run}" in line and leftovers(run) == []
    assert json.loads((run / "run.json").read_text())["status"] == "failed"
    resumed = runner.invoke(app, ["train", "--resume", str(run)])
    assert resumed.exit_code == 0, resumed.output
    assert_complete(run)
