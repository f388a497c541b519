"""Replay a stored policy: deterministic episodes with undiscounted returns per objective.

The policy acts on raw observations through the normalisation statistics saved
with it (:class:`~v2f_cli.learn.snapshots.Policy`), takes the mean action (no
sampling) clipped to the action space, and plays one copy of the run's
environment. Episode ``k`` starts from ``env.reset(seed=seed + k)``, so the same
(policy, episodes, seed) always replays the same episodes.

:func:`evaluate_policies` is what the commands call: each (policy, episodes,
seed) comes from the run's eval cache (:mod:`v2f_cli.registry.eval_cache`)
where it is there, else it is played, stored in the cache and logged to the
run's ``/eval`` topic as an :class:`~v2f_cli.learn.records.EvalRecord`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from v2f_cli.envs.behaviour import BehaviourMeter, EpisodeMotion
from v2f_cli.envs.presets import EnvPreset, get_preset
from v2f_cli.envs.vector import make_single_env, reward_vector, time_limit
from v2f_cli.errors import UserError
from v2f_cli.learn.records import TOPIC_EVAL, EvalRecord
from v2f_cli.learn.snapshots import Policy
from v2f_cli.registry import eval_cache
from v2f_cli.registry.eval_cache import EvalResult, Evaluated
from v2f_cli.registry.mcap_log import append_to_log
from v2f_cli.registry.run_record import RunRecord, now_iso
from v2f_cli.registry.runs import RunFolder

#: Called after every episode played: (policy name, episodes played, episodes to play).
OnEpisode = Callable[[str, int, int], None]


@dataclass(frozen=True)
class EpisodeResult:
    returns: list[float]  # undiscounted per-objective return, raw units
    scalar_return: float  # the env's own scalar reward, summed
    length: int
    terminated: bool  # ended before the time limit (the legged robots: fell)
    motion: EpisodeMotion | None  # None: the preset measures no forward motion


def run_episodes(
    preset: EnvPreset,
    policy: Policy,
    episodes: int,
    seed: int,
    on_episode: Callable[[EpisodeResult], None] | None = None,
) -> list[EpisodeResult]:
    """Play ``episodes`` deterministic episodes; episode k is seeded with ``seed + k``.
    A pixel policy sees the rendered frames it was trained on."""
    if policy.pixels:
        from v2f_cli.envs.pixels import require_rendering

        require_rendering(preset)
    env = make_single_env(preset, pixels=policy.pixels)
    see = _frames(env, policy.frame_stack) if policy.pixels else _state
    space = env.action_space
    if not isinstance(space, gym.spaces.Box):
        raise ValueError(f"{preset.name}: the actor needs a Box action space")
    low, high = space.low, space.high
    meter = BehaviourMeter(preset.behaviour, preset.name) if preset.behaviour else None
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one small MLP per step: threads only add overhead
    results: list[EpisodeResult] = []
    try:
        for k in range(episodes):
            obs, reset_info = env.reset(seed=seed + k)
            seen = see(obs, None)
            env.action_space.seed(seed + k)
            if meter is not None:
                meter.reset(reset_info)
            returns = np.zeros(preset.n_objectives)
            scalar, length = 0.0, 0
            while True:
                action = policy.act(seen[None, :])[0]
                action = np.clip(action, low, high).reshape(space.shape)
                obs, reward, terminated, truncated, info = env.step(action)
                seen = see(obs, seen)
                returns += reward_vector(preset, reward, info)
                if meter is not None:
                    meter.step(info)
                scalar += float(np.sum(np.asarray(reward)))
                length += 1
                if terminated or truncated:
                    break
            motion = meter.result() if meter is not None else None
            result = EpisodeResult(returns.tolist(), scalar, length, bool(terminated), motion)
            results.append(result)
            if on_episode is not None:
                on_episode(result)
    finally:
        torch.set_num_threads(threads)
        env.close()
    return results


See = Callable[[np.ndarray, np.ndarray | None], np.ndarray]


def _state(obs: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    return np.ravel(obs)


def _frames(env: gym.Env, frame_stack: int) -> See:
    """What a pixel policy sees after each reset (``previous`` None) and step."""
    from v2f_cli.envs.pixels import first_stack, next_stack, render_frame

    def see(obs: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
        frame = render_frame(env)
        if previous is None:
            return first_stack(frame, frame_stack)
        return next_stack(previous, frame, frame_stack)

    return see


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

    from v2f_cli.learn.replays import play_policies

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
