"""The eval cache: evaluations of a run's stored policies, kept in the run folder.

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

This module only stores and finds evaluations; playing the episodes, and
logging each new evaluation to ``/eval``, is :func:`v2f_cli.learn.evaluate.evaluate_policies`.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel, Field, ValidationError

from v2f_cli.envs.behaviour import EpisodeMotion
from v2f_cli.errors import UserError
from v2f_cli.registry.run_record import RunRecord
from v2f_cli.registry.runs import RunFolder, shown_status
from v2f_cli.registry.storage import write_atomic

EVAL_DIR = "eval"
SNAPSHOT_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


class EvalResult(BaseModel):
    """One cached evaluation: every episode, and the statistics printed from them.

    ``std`` is the population standard deviation over the episodes (ddof 0).
    ``terminated`` and ``motion`` say what the robot did in each episode (see
    :mod:`v2f_cli.envs.behaviour`); both are required, so an entry written before
    they were measured fails validation and is evaluated again.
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
    terminated: list[bool] = Field(description="Per episode: ended by termination.")
    time_limit: int | None = Field(
        description="The env's time limit; None: it has none, and termination is its end."
    )
    motion: list[EpisodeMotion] | None = Field(
        description="Per episode forward motion; None where the preset measures none."
    )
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
        name = record.summary.selected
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


# ---------------------------------------------------------------- the cache


def cache_path(folder: RunFolder, policy: str, episodes: int, seed: int) -> Path:
    return folder.path / EVAL_DIR / f"{policy}-n{episodes}-s{seed}.json"


def sha256_of(path: Path) -> str:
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
    if result.snapshot_sha256 != sha256_of(folder.policies / f"{policy}.pt"):
        return None
    return result


def store(folder: RunFolder, result: EvalResult) -> Path:
    """Write one evaluation into the cache (atomically) and return its file."""
    path = cache_path(folder, result.policy, result.episodes, result.seed)
    write_atomic(path, result.model_dump_json(indent=1) + "\n")
    return path
