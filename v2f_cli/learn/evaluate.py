"""Replay a stored policy: deterministic episodes with undiscounted returns per objective.

The policy acts on raw observations through the normalisation statistics saved
with it (:class:`~v2f_cli.learn.snapshots.Policy`), takes the mean action (no
sampling) clipped to the action space, and plays one copy of the run's
environment. Episode ``k`` starts from ``env.reset(seed=seed + k)``, so the same
(policy, episodes, seed) always replays the same episodes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.vector import make_single_env, reward_vector
from v2f_cli.learn.snapshots import Policy


@dataclass(frozen=True)
class EpisodeResult:
    returns: list[float]  # undiscounted per-objective return, raw units
    scalar_return: float  # the env's own scalar reward, summed
    length: int
    terminated: bool


def run_episodes(
    preset: EnvPreset,
    policy: Policy,
    episodes: int,
    seed: int,
    on_episode: Callable[[EpisodeResult], None] | None = None,
) -> list[EpisodeResult]:
    """Play ``episodes`` deterministic episodes; episode k is seeded with ``seed + k``."""
    env = make_single_env(preset)
    low, high = env.action_space.low, env.action_space.high
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one small MLP per step: threads only add overhead
    results: list[EpisodeResult] = []
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=seed + k)
            env.action_space.seed(seed + k)
            returns = np.zeros(preset.n_objectives)
            scalar, length = 0.0, 0
            while True:
                action = policy.act(np.ravel(obs)[None, :])[0]
                action = np.clip(action, low, high).reshape(env.action_space.shape)
                obs, reward, terminated, truncated, info = env.step(action)
                returns += reward_vector(preset, reward, info)
                scalar += float(np.sum(reward))
                length += 1
                if terminated or truncated:
                    break
            result = EpisodeResult(returns.tolist(), scalar, length, bool(terminated))
            results.append(result)
            if on_episode is not None:
                on_episode(result)
    finally:
        torch.set_num_threads(threads)
        env.close()
    return results
