"""`v2f sweep`: trials as `v2f train` runs on a real local Ray cluster.

Every sweep runs as its own `v2f sweep` process (it starts, or joins, a cluster);
toy trials of 1024 steps keep each test to seconds of training.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.errors import UserError
from v2f_cli.sweep.spec import SweepSpec, parse_seeds, spec_from_flags

pytest.importorskip("ray")

HERE = Path(__file__).parent
# Ray's token authentication would need every process to share a token file; the
# clusters here are private to the test machine.
ENV = dict(os.environ, PYTHONPATH=str(HERE.parent), RAY_AUTH_MODE="disabled", COLUMNS="200")
TOY = """
envs = ["toy"]
seeds = "0-1"
steps = {steps}
[settings]
num_envs = 4
num_steps = 64
[[methods]]
label = "PPO_CCS"
algo = "ppo-ccs"
[[methods]]
label = "PPO (R1)"
algo = "ppo"
objective = "{objective}"
"""
runner = CliRunner()


def sweep_file(tmp_path: Path, steps: int = 1024, objective: str = "target1") -> Path:
    path = tmp_path / "toy4.toml"
    path.write_text(TOY.format(steps=steps, objective=objective))
    return path


def v2f(*args: str, timeout: float = 600):
    cmd = [sys.executable, "-m", "v2f_cli", *args]
    return subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=timeout)


def sweep_record(runs: Path) -> dict:
    (path,) = (runs / "sweeps").glob("*.json")
    return json.loads(path.read_text())


@pytest.mark.slow
def test_four_toy_trials_finish_and_compare_pools_them(tmp_path):
    runs = tmp_path / "runs"
    done = v2f("sweep", str(sweep_file(tmp_path)), "--runs-dir", str(runs), "--num-cpus", "2")
    assert done.returncode == 0, done.stderr
    record = sweep_record(runs)
    assert [t["status"] for t in record["trials"]] == ["finished"] * 4
    ids = {t["run"] for t in record["trials"]}
    for run in ids:
        assert json.loads((runs / run / "run.json").read_text())["status"] == "finished"
    pooled = v2f("compare", "--sweep", record["id"], "--runs-dir", str(runs),
                 "--episodes", "2", "--format", "json")  # fmt: skip
    assert pooled.returncode == 0, pooled.stderr
    columns = json.loads(pooled.stdout)["columns"]
    assert sorted(c["label"] for c in columns) == ["PPO (R1)", "PPO_CCS"]
    assert all(c["n_runs"] == 2 for c in columns)
    assert {r["run"] for c in columns for r in c["runs"]} == ids
    listing = v2f("sweep", "list", "--runs-dir", str(runs))
    assert record["id"] in listing.stdout and "4 finished" in listing.stdout
    shown = v2f("sweep", "show", record["id"][:6], "--runs-dir", str(runs), "--format", "json")
    assert json.loads(shown.stdout)["id"] == record["id"]
    again = v2f("sweep", str(sweep_file(tmp_path)), "--runs-dir", str(runs))
    assert again.returncode == 0 and {t["run"] for t in sweep_record(runs)["trials"]} == ids


@pytest.mark.slow
def test_a_trial_with_a_bad_setting_fails_alone(tmp_path):
    runs = tmp_path / "runs"
    done = v2f("sweep", str(sweep_file(tmp_path, objective="nowhere")), "--runs-dir", str(runs))
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1].startswith("error: 2 of 4 trials failed")
    trials = {t["key"]: t for t in sweep_record(runs)["trials"]}
    for key, t in trials.items():
        if "ppo-ccs" in key:
            assert t["status"] == "finished"
        else:
            assert t["status"] == "failed" and "unknown objective 'nowhere'" in t["error"]


def running_with_checkpoint(runs: Path) -> bool:
    """Whether a trial still running has saved its first checkpoint."""
    for record in runs.glob("*/run.json"):
        with contextlib.suppress(OSError, ValueError):  # a record being written
            running = json.loads(record.read_text()).get("status") == "running"
            if running and (record.parent / "checkpoints" / "last.pt").exists():
                return True
    return False


@pytest.mark.slow
def test_an_interrupted_sweep_run_again_does_not_redo_finished_trials(tmp_path):
    runs = tmp_path / "runs"
    path = sweep_file(tmp_path, steps=16384)
    cmd = [sys.executable, "-m", "v2f_cli", "sweep", str(path), "--runs-dir", str(runs),
           "--max-concurrent", "1", "--num-cpus", "2"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    for line in proc.stdout:
        if re.search(r": finished$", line.strip()):
            break  # one trial is done, the next has started
    # Interrupt once the next trial has written a checkpoint: a fixed wait let a fast
    # machine finish that trial too before the signal came.
    deadline = time.monotonic() + 120
    while not running_with_checkpoint(runs) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "run the same sweep again" in err
    first = {t["key"]: t for t in sweep_record(runs)["trials"]}
    finished = {k: t for k, t in first.items() if t["status"] == "finished"}
    assert len(finished) == 1 and "interrupted" in [t["status"] for t in first.values()]
    stamps = {k: (runs / t["run"] / "run.json").stat().st_mtime_ns for k, t in finished.items()}
    shutil.copy(path, tmp_path / "same.toml")  # the same sweep, whatever the file is called
    done = v2f("sweep", str(path), "--runs-dir", str(runs), "--num-cpus", "2", timeout=900)
    assert done.returncode == 0, done.stderr
    last = {t["key"]: t for t in sweep_record(runs)["trials"]}
    assert all(t["status"] == "finished" for t in last.values())
    for k, t in finished.items():
        assert last[k]["run"] == t["run"]  # not redone
        assert (runs / t["run"] / "run.json").stat().st_mtime_ns == stamps[k]
    resumed = [k for k, t in first.items() if t["status"] == "interrupted"]
    assert all(last[k]["run"] == first[k]["run"] for k in resumed)  # continued, same run


@contextlib.contextmanager
def ray_head(extra: list[str], prefix: list[str] | None = None) -> Iterator[str]:
    """A Ray head node for the test: its address. It runs in a process group of its
    own, which the exit ends, and keeps its address in its own temp folder: `ray stop`
    would end every Ray cluster on the machine, a user's running sweeps included, and
    /tmp/ray would then name a cluster that is gone."""
    with socket.socket() as probe:  # a free port for the head's GCS
        probe.bind(("", 0))
        port = str(probe.getsockname()[1])
    cmd = [str(Path(sys.executable).parent / "ray"), "start", "--head", "--block", "--port",
           port, "--num-cpus", "1", "--include-dashboard=false", "--disable-usage-stats",
           *extra]  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="v2f-ray-", ignore_cleanup_errors=True) as ray_tmp:
        head = subprocess.Popen(
            [*(prefix or []), *cmd],
            env=ENV | {"RAY_TMPDIR": ray_tmp},
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        lines: list[str] = []
        # Drain the output for as long as the head runs, so that it never blocks on it.
        threading.Thread(target=lambda: lines.extend(head.stdout or []), daemon=True).start()
        try:
            deadline = time.time() + 120
            while (m := re.search(r"ray start --address='([^']+)'", "".join(lines))) is None:
                if time.time() > deadline or head.poll() is not None:
                    last = "".join(lines).strip().splitlines()[-1:]
                    pytest.skip(f"cannot start a Ray head node here: {last}")
                time.sleep(0.2)
            yield m.group(1)
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(head.pid, signal.SIGTERM)
            try:
                head.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(head.pid, signal.SIGKILL)
                head.wait(timeout=60)


@pytest.mark.slow
def test_a_local_sweep_ignores_a_cluster_that_ray_start_recorded_and_is_gone(tmp_path):
    """Ray's default joins the address in <tmp>/ray/ray_current_cluster, and retries a
    dead one for minutes; a sweep without --address starts a cluster of its own."""
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        dead = f"127.0.0.1:{probe.getsockname()[1]}"
    cmd = [sys.executable, "-m", "v2f_cli", "sweep", "--env", "toy", "--method", "ppo:target1",
           "--steps", "512", "--runs-dir", str(tmp_path / "runs")]  # fmt: skip
    with tempfile.TemporaryDirectory(
        prefix="v2f-ray-", ignore_cleanup_errors=True
    ) as ray_tmp:  # short: socket paths
        (Path(ray_tmp) / "ray").mkdir()
        (Path(ray_tmp) / "ray" / "ray_current_cluster").write_text(dead)
        done = subprocess.run(cmd, env=ENV | {"RAY_TMPDIR": ray_tmp}, capture_output=True,
                              text=True, timeout=180)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert [t["status"] for t in sweep_record(tmp_path / "runs")["trials"]] == ["finished"]


@pytest.mark.slow
def test_address_runs_the_trials_on_that_cluster(tmp_path):
    with ray_head([]) as address:
        runs = tmp_path / "runs"
        done = v2f("sweep", "--env", "toy", "--method", "ppo:target1", "--seeds", "0-1",
                   "--steps", "512", "--address", address, "--runs-dir", str(runs))  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert [t["status"] for t in sweep_record(runs)["trials"]] == ["finished"] * 2
    down = v2f("sweep", "--env", "toy", "--method", "ppo:target1", "--address", address,
               "--runs-dir", str(tmp_path / "none"))  # fmt: skip
    assert down.returncode == 2
    (line,) = down.stderr.strip().splitlines()
    assert line.startswith(f"error: cannot start or join Ray at {address}")


@pytest.mark.slow
def test_a_worker_that_cannot_write_the_runs_dir_fails_the_sweep_in_one_line(tmp_path):
    """The head node (and so its workers) runs in a mount namespace where the runs dir
    is a read-only filesystem, as on a worker node that lacks the shared path."""
    if shutil.which("unshare") is None or os.geteuid() != 0:
        pytest.skip("needs unshare and root to give the workers another view of the disk")
    runs = tmp_path / "runs"
    runs.mkdir()
    script = f'mount -t tmpfs -o ro tmpfs {runs} && exec "$@"'
    unshared = ["unshare", "-m", "--propagation", "private", "sh", "-c", script, "sh"]
    with ray_head([], prefix=unshared) as address:
        done = v2f("sweep", "--env", "toy", "--method", "ppo:target1", "--address", address,
                   "--runs-dir", str(runs))  # fmt: skip
    assert done.returncode == 2
    (line,) = done.stderr.strip().splitlines()
    assert "cannot write the runs dir" in line and "Read-only file system" in line
    assert "a path every node shares" in line


# ---------------------------------------------------------------- the spec, no Ray


def test_seeds_and_flags_make_the_same_sweep_as_a_file(tmp_path):
    assert parse_seeds("0-2") == [0, 1, 2] and parse_seeds("0,3,5") == [0, 3, 5]
    assert parse_seeds(4) == [4] and parse_seeds([1, 2]) == [1, 2]
    with pytest.raises(ValueError):
        parse_seeds("2-0")
    spec = spec_from_flags(["ant"], ["ppo-ccs", "ppo:forward"], "0-2", 1000, None)
    assert [t.key for t in spec.trials()][:3] == [
        "ant.ppo-ccs.s0",
        "ant.ppo-ccs.s1",
        "ant.ppo-ccs.s2",
    ]
    assert {t.settings["steps"] for t in spec.trials()} == {1000}
    assert spec.id == SweepSpec.model_validate(spec.model_dump()).id  # stable across runs


def test_sweep_file_mistakes_are_one_line(tmp_path):
    def error(text: str) -> str:
        path = tmp_path / "bad.toml"
        path.write_text(text)
        result = runner.invoke(app, ["sweep", str(path), "--runs-dir", str(tmp_path / "r")])
        assert result.exit_code == 2, result.output
        (line,) = result.output.strip().splitlines()
        return line

    assert "methods" in error('envs = ["toy"]\n')
    assert "num_stepz" in error('envs = ["toy"]\n[[methods]]\nalgo = "ppo-ccs"\nnum_stepz = 3\n')
    assert "not valid TOML" in error("envs = [\n")
    assert "seeds" in error('envs = ["toy"]\nseeds = "x"\n[[methods]]\nalgo = "ppo-ccs"\n')
    result = runner.invoke(app, ["sweep"])
    assert result.exit_code == 2 and "--env and --method" in result.output
    with pytest.raises(UserError, match="share a label"):
        spec_from_flags(["toy"], ["ppo-ccs", "ppo-ccs"], "0", None, None)


#: Sweep files whose budget is not the evidence's 1M steps, and why.
OTHER_BUDGETS = {
    "make_run.toml": 400_000,  # `make run`'s training on three seeds
    "specialists_mo_200k.toml": 200_000,  # specialists sharing one PPO_CCS run's 1M steps
}


def test_the_benchmark_and_example_sweep_files_are_valid():
    """The sweep files the docs name (bench/sweeps/: today's evidence; examples/: for
    users) load, validate every trial, and train the budget the docs give."""
    from v2f_cli.sweep.spec import load_spec

    root = HERE.parent
    files = sorted((root / "bench" / "sweeps").glob("*.toml"))
    files += sorted((root / "examples").glob("*.toml"))
    assert files and set(OTHER_BUDGETS) <= {path.name for path in files}
    for path in files:
        spec = load_spec(path)
        steps = OTHER_BUDGETS.get(path.name, 1_000_000)
        assert spec.trials() and all(t.config().steps == steps for t in spec.trials()), path


def test_the_example_config_files_are_valid():
    from v2f_cli.config import build_config, load_config_file

    files = sorted((HERE.parent / "examples" / "configs").glob("*.toml"))
    assert files
    for path in files:
        build_config(load_config_file(path))


def test_a_trial_that_crashes_names_its_last_line_and_its_log(tmp_path):
    """A traceback prints no 'error:' line; the sweep still says what went wrong."""
    from v2f_cli.sweep.runner import crash_line

    log = tmp_path / "trial.log"
    traceback = ["Traceback (most recent call last):", '  File "x.py", line 1', ""]
    traceback[-1] = "NameError: name 'oops' is not defined"
    log.write_text("\n".join(["run 20261215-000000-toy-ppo-abcd", *traceback, "", ""]))
    why = "crashed: NameError: name 'oops' is not defined"
    assert crash_line(log) == f"{why} (the whole output: {log})"
    assert crash_line(tmp_path / "missing.log") is None
    log.write_text("\n\n")
    assert crash_line(log) is None


def test_seeds_and_steps_on_the_command_line_replace_a_files_own():
    """`v2f sweep FILE --seeds 0 --steps N`: a screen of the file's grid, a sweep of its own."""
    from v2f_cli.sweep.spec import load_spec, with_overrides

    spec = load_spec(HERE.parent / "examples" / "table1.toml")
    screen = with_overrides(spec, "0", 20000)
    assert (screen.seeds, screen.steps) == ([0], 20000) and spec.seeds == [0, 1, 2]
    assert len(screen.trials()) == len(spec.trials()) // 3 and screen.id != spec.id
    assert with_overrides(spec, None, None).id == spec.id
    with pytest.raises(UserError, match="seeds"):
        with_overrides(spec, "x", None)
