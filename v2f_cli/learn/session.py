"""One `v2f train` session: make or reopen the run, drive the trainer, keep the status true.

The run's status in run.json always says what happened: ``finished``,
``failed`` (with the message; the last good checkpoint stays), or
``interrupted`` (Ctrl-C / SIGTERM: a checkpoint is saved first; in a replay, at
once: :mod:`v2f_cli.learn.stop`). A file that
cannot be written (a full disk, an I/O error) fails the run with one message
that names the file, the cause and the fix; ``v2f train --resume`` continues it
once the cause is gone.
"""

from __future__ import annotations

import contextlib
import os
import signal
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from v2f_cli.config import TrainConfig
from v2f_cli.envs.engine import resolve_engine
from v2f_cli.envs.preference import preference_weights
from v2f_cli.envs.presets import EnvPreset, get_preset
from v2f_cli.envs.single import time_limit
from v2f_cli.errors import StorageError, UserError
from v2f_cli.learn.device import resolve_device
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.ppo import NonFiniteError
from v2f_cli.learn.records import TOPIC_EVAL
from v2f_cli.learn.replay_plan import fit_replays
from v2f_cli.learn.stop import StopFlag
from v2f_cli.learn.trainer import Progress, Trainer, TrainResult
from v2f_cli.registry.mcap_log import RunLogWriter, replace_log
from v2f_cli.registry.run_record import RunSummary, Status
from v2f_cli.registry.runs import RunFolder, create_run, shown_status
from v2f_cli.registry.storage import remove_quietly


@contextmanager
def stop_signals(flag: StopFlag):
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        for s in previous:
            signal.signal(s, flag.handle)
        yield flag
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def validate_for_preset(cfg: TrainConfig) -> EnvPreset:
    """Checks that need the env (names of objectives), before any folder is made."""
    preset = get_preset(cfg.env)
    method_of(cfg.algo).validate(cfg, preset)
    if cfg.objective_scales is not None and len(cfg.objective_scales) != preset.n_objectives:
        raise UserError(f"objective_scales needs {preset.n_objectives} numbers for {cfg.env}")
    if cfg.objective_scales is not None and min(cfg.objective_scales) <= 0:
        raise UserError("objective_scales must all be positive")
    _check_action_space(preset)
    preference_weights(preset, cfg.prefer)
    resolve_engine(cfg.engine, preset, cfg.obs, cfg.num_envs)
    resolve_device(cfg.device)
    if cfg.obs == "pixels":
        from v2f_cli.envs.render_probe import require_rendering

        require_rendering(preset)
    return preset


def _check_action_space(preset) -> None:
    """The actor is a diagonal Gaussian: continuous (Box) actions only."""
    import gymnasium as gym

    from v2f_cli.envs.single import make_single_env

    with warnings.catch_warnings():  # construction warnings are not the user's concern here
        warnings.simplefilter("ignore")
        env = make_single_env(preset)
    space = env.action_space
    env.close()
    if not isinstance(space, gym.spaces.Box):
        raise UserError(
            f"{preset.name} has a {type(space).__name__} action space; v2f's actor needs "
            "continuous (Box) actions"
        )


def start_run(cfg: TrainConfig, runs_dir: Path) -> tuple[RunFolder, Trainer]:
    preset = validate_for_preset(cfg)
    # The record names the engine and device that ran, not "auto": a resume uses them.
    cfg = cfg.model_copy(
        update={
            "engine": resolve_engine(cfg.engine, preset, cfg.obs, cfg.num_envs),
            "device": resolve_device(cfg.device),
        }
    )
    method = method_of(cfg.algo)
    if method.has_ccs:  # PPO_CCS replays; at its defaults, a bounded share of the budget
        cfg = fit_replays(cfg, method.schedule(cfg, preset).segments, time_limit(preset))
    folder, _ = create_run(
        runs_dir,
        {
            "env": cfg.env,
            "algo": cfg.algo,
            "label": method_of(cfg.algo).label(cfg, preset),
            "seed": cfg.seed,
            "config": cfg.model_dump(mode="json"),
            "objectives": preset.objective_names,
        },
    )
    return folder, Trainer(cfg, preset, folder)


def reopen_run(folder: RunFolder) -> Trainer:
    """The trainer of a stopped run, restored from its checkpoint. A run that stopped
    before its first checkpoint (a failed first write) starts over in its own folder:
    its snapshots and log so far are removed, since the new start redoes them."""
    record = folder.load()
    status = shown_status(record)
    if record.status == "finished":
        raise UserError(f"run {record.id} already finished; nothing to resume")
    if status == "running":
        raise UserError(f"run {record.id} is still running (pid {record.pid})")
    restart = not folder.last_checkpoint.is_file()
    for leftover in folder.path.rglob(".*.tmp"):  # a killed writer's half file
        remove_quietly(leftover)
    try:
        cfg = TrainConfig.model_validate(record.config)
    except Exception as err:
        raise UserError(f"run {record.id} has a config this v2f cannot read: {err}") from None
    trainer = Trainer(cfg, get_preset(cfg.env), folder)
    if restart:
        for stale in [*folder.policies.glob("*.pt"), folder.log_path]:
            stale.unlink(missing_ok=True)
        return trainer
    try:
        trainer.restore()
    except UserError:
        trainer.close()
        raise
    except ValueError as err:
        trainer.close()
        raise UserError(f"run {record.id} cannot be resumed from its checkpoint: {err}") from None
    return trainer


def _keep_log_until(folder: RunFolder, step: int) -> RunLogWriter:
    """Reopen the log for a resumed run: keep every record up to the checkpoint's step
    (later ones are redone) and every evaluation, then continue writing in the same file."""
    old = folder.log_path

    def keep(writer: RunLogWriter) -> None:
        if old.exists():
            writer.copy_from(old, keep=lambda topic, s: s <= step or topic == TOPIC_EVAL)

    return replace_log(old, old.with_suffix(".mcap.resume"), keep, close=False)


def storage_failure(err: StorageError, folder: RunFolder) -> str:
    """The one line a failed write gives: the file, the cause, the fix, how to go on."""
    kept = (
        "the last good checkpoint is kept"
        if folder.last_checkpoint.is_file()
        else "no checkpoint was written yet, so it starts over"
    )
    return f"{err}; {err.fix}, then continue with: v2f train --resume {folder.path} ({kept})"


def run_training(
    folder: RunFolder,
    trainer: Trainer,
    on_progress: Callable[[Progress], None] | None,
    stop: StopFlag,
    resumed: bool = False,
) -> TrainResult:
    """Train to the end or to a stop; the run record tells the outcome either way."""
    try:
        folder.update(status="running", error=None, pid=os.getpid())
        log = _keep_log_until(folder, trainer.step) if resumed else RunLogWriter(folder.log_path)
    except StorageError as err:
        trainer.close()
        message = storage_failure(err, folder)
        _record(folder, trainer, "failed", message, quiet=True)
        raise TrainingFailed(message) from None
    try:
        with stop_signals(stop):
            result = trainer.run(log, on_progress, stop)
        _close_and_record(folder, log, trainer, result.status, None, result.summary)
        return result
    except StorageError as err:
        message = storage_failure(err, folder)
        _close_and_record(folder, log, trainer, "failed", message, quiet=True)
        raise TrainingFailed(message) from None
    except NonFiniteError as err:
        message = f"training diverged: {err} is not finite (last good checkpoint kept)"
        _close_and_record(folder, log, trainer, "failed", message, quiet=True)
        raise TrainingFailed(message) from None
    except KeyboardInterrupt:
        try:
            _close_and_record(folder, log, trainer, "interrupted", None)
        except StorageError as err:
            message = storage_failure(err, folder)
            _close_and_record(folder, log, trainer, "failed", message, quiet=True)
            raise TrainingFailed(message) from None
        return TrainResult("interrupted")
    except BaseException as err:
        message = f"{type(err).__name__}: {err}"
        _close_and_record(folder, log, trainer, "failed", message, quiet=True)
        raise


class TrainingFailed(Exception):
    pass


def _close_and_record(
    folder: RunFolder,
    log: RunLogWriter,
    trainer: Trainer,
    status: Status,
    error: str | None,
    summary: RunSummary | None = None,
    *,
    quiet: bool = False,
) -> None:
    """Close the envs and the log and write the outcome to run.json. ``quiet`` (the run
    failed already): a write that fails too is let go, so the first cause is reported."""
    trainer.close()
    try:
        log.close()
    except StorageError:
        if not quiet:
            raise
    _record(folder, trainer, status, error, summary, quiet=quiet)


def _record(
    folder: RunFolder,
    trainer: Trainer,
    status: Status,
    error: str | None,
    summary: RunSummary | None = None,
    *,
    quiet: bool = False,
) -> None:
    """The outcome into run.json. ``quiet``: if run.json cannot be written (or read)
    either, it keeps its last good state."""
    if quiet:
        with contextlib.suppress(StorageError, UserError):
            _record(folder, trainer, status, error, summary)
        return
    record = folder.load()
    record.status = status
    record.error = error
    if status != "failed":  # a failed run goes on from its last checkpoint's totals
        record.totals = trainer.totals(record.totals.checkpoint_at)
    if trainer.scales is not None:
        record.objective_scales = [float(x) for x in trainer.scales]
    if summary is not None:
        record.summary = summary
    folder.save(record)
