"""Evaluations of a run's stored policies, cached in the run folder and logged to ``/eval``.

One evaluation is (policy, episodes, seed): a snapshot in ``policies/`` replayed
for ``episodes`` deterministic episodes from ``seed`` (see
:mod:`v2f_cli.learn.evaluate`). Its result is kept as
``runs/<id>/eval/<policy>-n<episodes>-s<seed>.json`` (written atomically) with
every episode's returns, so tables can pool episodes and a second request does
no simulation at all. The cache file also holds the SHA-256 of the snapshot it
replayed: a snapshot that changed since (a resumed run rewrites ``final``) makes
the entry stale and it is evaluated again.

``policy`` in the cache key is always the snapshot's own name (``seg007``,
``final``), never ``selected``: `v2f eval`, `v2f explain` and `v2f compare`
share one cache.

Each new evaluation also lands in the run log as an
:class:`~v2f_cli.learn.records.EvalRecord` on ``/eval``.
"""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ValidationError

from v2f_cli.envs.presets import EnvPreset, get_preset
from v2f_cli.errors import UserError
from v2f_cli.learn.evaluate import run_episodes
from v2f_cli.learn.records import TOPIC_EVAL, EvalRecord
from v2f_cli.learn.snapshots import load_snapshot
from v2f_cli.registry.mcap_log import append_to_log
from v2f_cli.registry.run_record import RunRecord, now_iso
from v2f_cli.registry.runs import RunFolder, shown_status
from v2f_cli.report.progress import episode_progress

EVAL_DIR = "eval"
SNAPSHOT_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


class EvalResult(BaseModel):
    """One cached evaluation: every episode, and the statistics printed from them.

    ``std`` is the population standard deviation over the episodes (ddof 0).
    """

    run: str
    env: str
    policy: str
    episodes: int
    seed: int
    objectives: list[str]
    shorts: list[str]
    returns: list[list[float]]
    scalar_returns: list[float]
    lengths: list[int]
    mean: list[float]
    std: list[float]
    scalar_mean: float
    scalar_std: float
    length_mean: float
    length_std: float
    snapshot_sha256: str
    run_step: int
    created: str


@dataclass(frozen=True)
class Evaluated:
    """An evaluation and where it came from."""

    result: EvalResult
    path: Path
    cached: bool  # True: read from the cache, no simulation


# ---------------------------------------------------------------- which policy


def check_evaluable(record: RunRecord) -> None:
    """A run still being trained is not evaluated: its snapshots are still changing."""
    if shown_status(record) == "running":
        raise UserError(
            f"run {record.id} is still running (pid {record.pid} on {record.host}); "
            "evaluate it once it has finished"
        )


def available_policies(folder: RunFolder) -> list[str]:
    if not folder.policies.is_dir():
        return []
    return sorted(p.stem for p in folder.policies.glob("*.pt"))


def resolve_policy(folder: RunFolder, record: RunRecord, spec: str) -> str:
    """``selected`` (the run's reported policy), ``final`` or a snapshot name -> its name."""
    if spec == "selected":
        name = record.summary.get("selected")
        if not name:
            raise UserError(
                f"run {record.id} has no selected policy (status {record.status}); "
                "give --policy with one of its snapshots: "
                + (", ".join(available_policies(folder)) or "it has none")
            )
    else:
        name = spec
    if not SNAPSHOT_NAME.match(name) or not (folder.policies / f"{name}.pt").is_file():
        known = ", ".join(available_policies(folder)) or "none"
        raise UserError(
            f"run {record.id} has no snapshot '{name}'; choose selected, or one of: {known}"
        )
    return name


def ccs_snapshots(record: RunRecord) -> list[str]:
    """The snapshot ids of the run's final CCS, in the order run.json lists them."""
    return [m["snapshot"] for m in record.summary.get("ccs") or []]


# ---------------------------------------------------------------- the cache


def cache_path(folder: RunFolder, policy: str, episodes: int, seed: int) -> Path:
    return folder.path / EVAL_DIR / f"{policy}-n{episodes}-s{seed}.json"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_cached(folder: RunFolder, policy: str, episodes: int, seed: int) -> EvalResult | None:
    """The cached evaluation, or None if there is none, it is unreadable or stale."""
    path = cache_path(folder, policy, episodes, seed)
    if not path.is_file():
        return None
    try:
        result = EvalResult.model_validate_json(path.read_text())
    except (ValidationError, OSError, ValueError):
        return None
    if (result.policy, result.episodes, result.seed) != (policy, episodes, seed):
        return None
    if result.snapshot_sha256 != _sha256(folder.policies / f"{policy}.pt"):
        return None
    return result


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def summarize(
    record: RunRecord, preset: EnvPreset, policy: str, seed: int, sha: str, episodes: list
) -> EvalResult:
    returns = np.asarray([e.returns for e in episodes], dtype=float)
    scalars = np.asarray([e.scalar_return for e in episodes], dtype=float)
    lengths = np.asarray([e.length for e in episodes], dtype=float)
    return EvalResult(
        run=record.id,
        env=record.env,
        policy=policy,
        episodes=len(episodes),
        seed=seed,
        objectives=preset.objective_names,
        shorts=preset.vocabulary.shorts,
        returns=returns.tolist(),
        scalar_returns=scalars.tolist(),
        lengths=[e.length for e in episodes],
        mean=returns.mean(axis=0).tolist(),
        std=returns.std(axis=0).tolist(),
        scalar_mean=float(scalars.mean()),
        scalar_std=float(scalars.std()),
        length_mean=float(lengths.mean()),
        length_std=float(lengths.std()),
        snapshot_sha256=sha,
        run_step=record.totals.steps,
        created=now_iso(),
    )


def eval_record(result: EvalResult) -> EvalRecord:
    return EvalRecord(
        step=result.run_step,
        policy=result.policy,
        episodes=result.episodes,
        seed=result.seed,
        mean=result.mean,
        std=result.std,
        scalar_mean=result.scalar_mean,
        scalar_std=result.scalar_std,
        length_mean=result.length_mean,
    )


# ---------------------------------------------------------------- evaluating


def evaluate_policies(
    folder: RunFolder,
    record: RunRecord,
    policies: list[str],
    episodes: int,
    seed: int,
    *,
    progress: bool = True,
) -> dict[str, Evaluated]:
    """Each policy's evaluation: from the cache where it is, else simulated (with a
    progress bar over the episodes still to play), cached and logged to ``/eval``."""
    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}")
    check_evaluable(record)
    out: dict[str, Evaluated] = {}
    missing: list[str] = []
    for name in dict.fromkeys(policies):
        cached = load_cached(folder, name, episodes, seed)
        if cached is not None:
            out[name] = Evaluated(cached, cache_path(folder, name, episodes, seed), True)
        else:
            missing.append(name)
    if not missing:
        return {name: out[name] for name in policies}
    preset = get_preset(record.env)
    fresh: list[EvalResult] = []
    bar = episode_progress() if progress else None
    try:
        if bar is not None:
            bar.start()
            task = bar.add_task(f"evaluating {record.id}", total=len(missing) * episodes)
        for name in missing:
            snapshot = folder.policies / f"{name}.pt"
            sha = _sha256(snapshot)
            policy = load_snapshot(snapshot)
            if bar is not None:
                bar.update(task, description=f"evaluating {name}")
            step = (lambda _e: bar.advance(task)) if bar is not None else None
            played = run_episodes(preset, policy, episodes, seed, on_episode=step)
            result = summarize(record, preset, name, seed, sha, played)
            path = cache_path(folder, name, episodes, seed)
            _write_atomic(path, result.model_dump_json(indent=1) + "\n")
            out[name] = Evaluated(result, path, False)
            fresh.append(result)
    finally:
        if bar is not None:
            bar.stop()
        if fresh and folder.log_path.exists():
            append_to_log(folder.log_path, [(TOPIC_EVAL, eval_record(r)) for r in fresh])
    return {name: out[name] for name in policies}
