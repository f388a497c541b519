"""Replay a stored policy: deterministic episodes with undiscounted returns per objective.

The policy acts on raw observations through the normalisation statistics saved
with it (:class:`~v2f_cli.learn.snapshots.Policy`), takes the mean action (no
sampling) clipped to the action space, and plays one copy of the run's
environment. Episode ``k`` starts from ``env.reset(seed=seed + k)``, so the same
(policy, episodes, seed) always replays the same episodes.

The bottom of the replays: :mod:`v2f_cli.learn.replays` plays several policies
with it, and :mod:`v2f_cli.learn.evaluate` (the cache, the registry, the log)
builds on those; this module imports neither.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch

from v2f_cli.envs.behaviour import BehaviourMeter, EpisodeMotion
from v2f_cli.envs.pixels import first_stack, next_stack, render_frame
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.render_probe import require_rendering
from v2f_cli.envs.single import make_single_env, reward_vector
from v2f_cli.learn.snapshots import Policy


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

    def see(obs: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
        frame = render_frame(env)
        if previous is None:
            return first_stack(frame, frame_stack)
        return next_stack(previous, frame, frame_stack)

    return see
