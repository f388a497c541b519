"""The evaluation service: a run's policies evaluated once per (policy, episodes, seed).

The top of three layers: :mod:`v2f_cli.learn.episodes` plays one policy's
episodes, :mod:`v2f_cli.learn.replays` plays several policies (in worker
processes where that pays), and this module adds the run's eval cache, registry
and log. Neither layer below imports one above it.

:func:`evaluate_policies` is what the commands call: each (policy, episodes,
seed) comes from the run's eval cache (:mod:`v2f_cli.registry.eval_cache`)
where it is there, else it is played, stored in the cache and logged to the
run's ``/eval`` topic as an :class:`~v2f_cli.learn.records.EvalRecord`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from v2f_cli.envs.presets import EnvPreset, get_preset
from v2f_cli.envs.single import time_limit
from v2f_cli.errors import UserError
from v2f_cli.learn.episodes import EpisodeResult
from v2f_cli.learn.records import TOPIC_EVAL, EvalRecord
from v2f_cli.learn.replays import play_policies
from v2f_cli.registry import eval_cache
from v2f_cli.registry.eval_cache import EvalResult, Evaluated
from v2f_cli.registry.mcap_log import append_to_log
from v2f_cli.registry.run_record import RunRecord, now_iso
from v2f_cli.registry.runs import RunFolder

#: Called after every episode played: (policy name, episodes played, episodes to play).
OnEpisode = Callable[[str, int, int], None]


def summarize(
    record: RunRecord,
    preset: EnvPreset,
    policy: str,
    seed: int,
    sha: str,
    episodes: list[EpisodeResult],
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
        terminated=[e.terminated for e in episodes],
        time_limit=time_limit(preset),
        motion=None if preset.behaviour is None else [e.motion for e in episodes if e.motion],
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


def evaluate_policies(
    folder: RunFolder,
    record: RunRecord,
    policies: list[str],
    episodes: int,
    seed: int,
    on_episode: OnEpisode | None = None,
) -> dict[str, Evaluated]:
    """Each policy's evaluation: from the cache where it is, else played (``on_episode``
    after every episode), stored in the cache and logged to ``/eval``."""
    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}")
    eval_cache.check_evaluable(record)
    out: dict[str, Evaluated] = {}
    missing: list[str] = []
    for name in dict.fromkeys(policies):
        cached = eval_cache.load_cached(folder, name, episodes, seed)
        if cached is not None:
            path = eval_cache.cache_path(folder, name, episodes, seed)
            out[name] = Evaluated(cached, path, True)
        else:
            missing.append(name)
    if not missing:
        return {name: out[name] for name in policies}
    preset = get_preset(record.env)
    fresh: list[EvalResult] = []
    total, played_so_far = len(missing) * episodes, 0

    def step(i: int, _episode: EpisodeResult) -> None:
        nonlocal played_so_far
        played_so_far += 1
        if on_episode is not None:
            on_episode(missing[i], played_so_far, total)

    def store(i: int, results: list[EpisodeResult]) -> None:
        # Each policy's evaluation is cached as soon as it is played: an interrupt
        # later on keeps it.
        name, snapshot = missing[i], snapshots[i]
        result = summarize(record, preset, name, seed, eval_cache.sha256_of(snapshot), results)
        out[name] = Evaluated(result, eval_cache.store(folder, result), False)
        fresh.append(result)

    snapshots = [folder.policies / f"{name}.pt" for name in missing]
    pixels = record.config["obs"] == "pixels"
    try:
        play_policies(preset, snapshots, episodes, seed, step, store, pixels=pixels)
    finally:
        if fresh and folder.log_path.exists():
            append_to_log(folder.log_path, [(TOPIC_EVAL, eval_record(r)) for r in fresh])
    return {name: out[name] for name in policies}
