"""Run a sweep's trials as Ray tasks, each one ordinary `v2f train` process.

On one machine ``ray.init`` starts a local cluster by itself; ``--address`` (or
``RAY_ADDRESS``) joins one started with ``ray start``. Each task asks Ray for
the CPUs its trial keeps busy (:func:`~v2f_cli.sweep.spec.trial_cpus`), so
trials never oversubscribe the cores, and ``max_concurrent`` caps how many are
in flight. A task runs ``python -m v2f_cli train`` (or ``train --resume RUN``)
with the sweep's runs dir and writes its output to
``sweeps/<id>/<trial>.log``, which is where the driver reads the run id and
the progress from: that works the same on a shared filesystem.

Why a subprocess per trial rather than the trainer inside the Ray worker: a
trial is then exactly what `v2f train` does (its signals, its one-line
failures, its resume), and a trial that crashes cannot take a worker down.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from v2f_cli.errors import UserError
from v2f_cli.sweep.record import SweepRecord, TrialRecord, TrialStatus, save_record, sweeps_dir
from v2f_cli.sweep.spec import SweepSpec, Trial, trial_cpus

PROGRESS = re.compile(r"^iter (\d+)/(\d+) .* step (\d+) sps (\d+) returns (\[[^\]]*\]|-)")


@dataclass
class TrialView:
    """What the progress table shows of one trial."""

    record: TrialRecord
    steps: int | None = None
    sps: int | None = None
    env_return: float | None = None


def trial_log(runs_dir: Path, sweep_id: str, trial: TrialRecord) -> Path:
    return sweeps_dir(runs_dir) / sweep_id / f"{trial.key}.log"


def read_trial_log(path: Path, view: TrialView) -> None:
    """The run id, the last progress line and the last error line of a trial's output."""
    if not path.is_file():
        return
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("run ") and len(line.split()) > 1:
            view.record.run = line.split()[1]
        elif line.startswith("error: "):
            view.record.error = line[len("error: ") :]
        m = PROGRESS.match(line)
        if m:
            view.steps, view.sps = int(m.group(3)), int(m.group(4))
            if m.group(5) != "-":
                view.env_return = sum(float(x) for x in m.group(5).strip("[]").split(","))


def crash_line(path: Path) -> str | None:
    """Why a trial that printed no ``error:`` line failed: the last line of its output
    (a traceback's exception), and where the rest is."""
    if not path.is_file():
        return None
    lines = [line.strip() for line in path.read_text(errors="replace").splitlines()]
    last = next((line for line in reversed(lines) if line), None)
    return None if last is None else f"crashed: {last} (the whole output: {path})"


# ---------------------------------------------------------------- the Ray side


def run_trial(cmd: list[str], log: str) -> int:
    """One trial, in a Ray worker: `v2f train` with its output in ``log``. A cancel (the
    driver's Ctrl-C) reaches here as KeyboardInterrupt: the trial is asked to stop as
    Ctrl-C asks it (a checkpoint, status interrupted), so it can be resumed."""
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as out:
        proc = subprocess.Popen(
            cmd, stdout=out, stderr=subprocess.STDOUT, preexec_fn=unblock_stop_signals
        )
        try:
            return proc.wait()
        except KeyboardInterrupt:
            proc.send_signal(signal.SIGTERM)  # `v2f train` stops on SIGTERM as on Ctrl-C
            return proc.wait(timeout=600)


def unblock_stop_signals() -> None:
    """Ray's workers block SIGINT, and a child inherits the mask: unblock it, so a trial
    stops on Ctrl-C and SIGTERM as any `v2f train` does."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def probe_runs_dir(path: str) -> tuple[str, str | None]:
    """In a Ray worker: write and remove a file in the runs dir; (node, problem or None)."""
    node = socket.gethostname()
    probe = Path(path) / f".sweep-probe-{node}-{os.getpid()}"
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
        probe.write_text("ok")
        probe.unlink()
    except OSError as err:
        return node, err.strerror or str(err)
    return node, None


def connect(address: str | None, num_cpus: int | None) -> float:
    """Join ``address`` (or $RAY_ADDRESS), else start a local cluster; the cluster's CPUs."""
    import ray

    if ray.is_initialized():
        return float(ray.cluster_resources().get("CPU", 1))
    address = address or os.environ.get("RAY_ADDRESS") or None
    quiet = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if address is not None and address != "auto":
        reachable(address)  # ray.init retries an address nobody serves for minutes
    try:
        if address is None:
            # "local": a cluster of our own. Without it ray.init joins the last cluster
            # that `ray start` recorded in /tmp/ray, and retries for minutes if it is gone.
            ray.init(address="local", num_cpus=num_cpus, **quiet)  # type: ignore[arg-type]
        else:
            ray.init(address=address, **quiet)  # type: ignore[arg-type]
    except (ConnectionError, RuntimeError, ValueError) as err:
        where = address or "a local cluster"
        raise UserError(
            f"cannot start or join Ray at {where}: {str(err).splitlines()[0]}"
        ) from None
    return float(ray.cluster_resources().get("CPU", 1))


def reachable(address: str) -> None:
    """A one-line error at once when nothing listens at ``address`` (host:port)."""
    host, _, port = address.rpartition(":")
    host = host.removeprefix("ray://") or "127.0.0.1"
    try:
        with socket.create_connection((host, int(port)), timeout=5):
            pass
    except (OSError, ValueError) as err:
        cause = getattr(err, "strerror", None) or str(err)
        raise UserError(
            f"cannot start or join Ray at {address}: {cause}; start it with 'ray start --head' "
            "or leave --address out for a local cluster"
        ) from None


def check_storage(runs_dir: Path) -> None:
    """Every node of the cluster must be able to write the runs dir (on a cluster, a
    path every node shares); the first one that cannot fails the sweep in one line."""
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    probe = ray.remote(num_cpus=0)(probe_runs_dir)
    refs = [
        probe.options(
            scheduling_strategy=NodeAffinitySchedulingStrategy(node["NodeID"], soft=False)
        ).remote(str(runs_dir.resolve()))
        for node in ray.nodes()
        if node.get("Alive")
    ]
    for node, problem in ray.get(refs):
        if problem is not None:
            raise UserError(
                f"a Ray worker on {node} cannot write the runs dir {runs_dir.resolve()}: "
                f"{problem}; on a cluster give --runs-dir a path every node shares"
            )


# ---------------------------------------------------------------- the driver


def trial_command(
    trial: Trial, record: TrialRecord, runs_dir: Path, config_file: Path
) -> list[str]:
    """`v2f train` for a new trial, `v2f train --resume` for one with a stopped run."""
    base = [sys.executable, "-m", "v2f_cli", "train"]
    runs = ["--runs-dir", str(runs_dir.resolve())]
    if record.run is not None and (runs_dir / record.run / "run.json").is_file():
        return [*base, "--resume", str((runs_dir / record.run).resolve())]
    return [*base, trial.env, "--config", str(config_file.resolve()), *runs]


def _run_json(runs_dir: Path, run: str | None) -> dict | None:
    """A trial's run.json as data (None: no run folder yet)."""
    import json

    path = runs_dir / run / "run.json" if run else None
    if path is None or not path.is_file():
        return None
    return json.loads(path.read_text())


def run_status(runs_dir: Path, run: str | None) -> str | None:
    """The status run.json gives a trial's run (None: no run folder)."""
    data = _run_json(runs_dir, run)
    return None if data is None else str(data.get("status"))


def run_pid(runs_dir: Path, run: str | None) -> int | None:
    """The pid of a trial's `v2f train`, where it trains on this machine."""
    data = _run_json(runs_dir, run)
    if data is None or data.get("status") != "running" or data.get("host") != socket.gethostname():
        return None
    return int(data["pid"]) if data.get("pid") else None


def run_host(runs_dir: Path, run: str | None) -> str | None:
    """The host a trial's run trains on (None: no run.json yet)."""
    data = _run_json(runs_dir, run)
    return None if data is None else data.get("host")


def to_do(record: SweepRecord, runs_dir: Path) -> list[TrialRecord]:
    """The trials still to run: those whose run has not finished in the registry (a
    trial whose run finished after its sweep stopped counts as finished)."""
    out = []
    for t in record.trials:
        if run_status(runs_dir, t.run) == "finished":
            t.status, t.error = "finished", None
            continue
        out.append(t)
    return out


def stop_trials(in_flight: dict, runs_dir: Path, sweep_id: str, views: dict) -> None:
    """Ctrl-C: ask every trial in flight to stop as `v2f train` does on Ctrl-C (a
    checkpoint, then status interrupted), and wait until they have.

    A trial on this machine gets SIGTERM straight from here (`v2f train` takes it
    as Ctrl-C): Ray's workers run in their own process groups, so the terminal's
    Ctrl-C does not reach them. One on another node is cancelled through Ray, and
    its task passes SIGTERM on.
    """
    import ray

    local: list[TrialRecord] = []
    starting = dict(in_flight)
    deadline = time.time() + 120  # a trial that has begun writes its run.json within this
    while starting and time.time() < deadline:
        for ref, (t, _) in list(starting.items()):
            log = trial_log(runs_dir, sweep_id, t)
            read_trial_log(log, views[t.key])
            pid = run_pid(runs_dir, t.run)
            if pid is not None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGTERM)
                local.append(t)
            elif not log.is_file() or ray.wait([ref], timeout=0)[0]:
                ray.cancel(ref)  # still queued (or done): Ray drops it
            elif run_host(runs_dir, t.run) not in (None, socket.gethostname()):
                ray.cancel(ref)  # on another node: its task passes SIGTERM on
            else:
                continue  # started here, no run.json yet: look again
            del starting[ref]
        time.sleep(0.2)
    for ref in starting:
        ray.cancel(ref)
    deadline = time.time() + 600
    while time.time() < deadline and any(run_pid(runs_dir, t.run) for t in local):
        time.sleep(0.5)
    for ref, (t, started) in in_flight.items():
        if t not in local:
            with contextlib.suppress(Exception):  # a cancelled task raises on get
                ray.get(ref, timeout=60)
        read_trial_log(trial_log(runs_dir, sweep_id, t), views[t.key])
        done = run_status(runs_dir, t.run) == "finished"
        t.status = "finished" if done else "interrupted"
        t.wall_seconds = round(time.time() - started, 1)


def run_sweep(
    spec: SweepSpec,
    record: SweepRecord,
    runs_dir: Path,
    max_concurrent: int | None,
    on_update: Callable[[list[TrialView], str | None], None],
) -> SweepRecord:
    """Run every trial not finished yet; the record says how each ended. Ctrl-C cancels
    the trials in flight, which stop as `v2f train` does on Ctrl-C."""
    import json

    import ray

    trials = {t.key: t for t in spec.trials()}
    views = {t.key: TrialView(t) for t in record.trials}
    cluster_cpus = float(ray.cluster_resources().get("CPU", 1))
    task = ray.remote(run_trial)
    waiting = to_do(record, runs_dir)
    in_flight: dict[object, tuple[TrialRecord, float]] = {}
    limit = max_concurrent or len(waiting) or 1
    folder = sweeps_dir(runs_dir) / record.id

    def launch(t: TrialRecord) -> None:
        trial = trials[t.key]
        config = trial.config()
        cfg_file = folder / f"{t.key}.json"
        folder.mkdir(parents=True, exist_ok=True)
        cfg_file.write_text(json.dumps({k: v for k, v in trial.settings.items() if k != "env"}))
        cmd = trial_command(trial, t, runs_dir, cfg_file)
        cpus = min(float(trial_cpus(config)), cluster_cpus)  # a 2-core trial on 1 core runs
        ref = task.options(num_cpus=cpus).remote(cmd, str(trial_log(runs_dir, record.id, t)))
        t.status, t.error = "running", None
        in_flight[ref] = (t, time.time())
        how = "resume submitted" if "--resume" in cmd else "submitted"
        on_update(list(views.values()), f"{t.key}: {how} ({cpus:g} CPU)")

    try:
        while waiting or in_flight:
            while waiting and len(in_flight) < limit:
                launch(waiting.pop(0))
            save_record(runs_dir, record)
            ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=1.0)
            for v in views.values():
                if v.record.status == "running":
                    read_trial_log(trial_log(runs_dir, record.id, v.record), v)
            for ref in ready:
                t, started = in_flight.pop(ref)
                try:
                    rc = ray.get(ref)
                except Exception as err:  # the worker died: the trial is resumable
                    rc, t.error = 1, f"the Ray task failed: {str(err).splitlines()[0]}"
                read_trial_log(trial_log(runs_dir, record.id, t), views[t.key])
                t.wall_seconds = round(time.time() - started, 1)
                t.status = finished_status(rc, run_status(runs_dir, t.run))
                if t.status == "finished":
                    t.error = None
                elif t.status == "failed" and not t.error:
                    t.error = crash_line(trial_log(runs_dir, record.id, t))
                why = f" ({t.error})" if t.error else ""
                on_update(list(views.values()), f"{t.key}: {t.status}{why}")
            on_update(list(views.values()), None)
    except KeyboardInterrupt:
        stop_trials(in_flight, runs_dir, record.id, views)
        save_record(runs_dir, record)
        raise
    save_record(runs_dir, record)
    return record


def finished_status(returncode: int, run_status: str | None) -> TrialStatus:
    if returncode == 0 and run_status == "finished":
        return "finished"
    if returncode == 130 or run_status == "interrupted":
        return "interrupted"
    return "failed"
