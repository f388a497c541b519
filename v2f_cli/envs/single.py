"""One copy of a preset's env, and what is read off its steps: the helpers that the
engines, the replays and the checks each need for a single env.

It imports no engine, so every one of those can use it without importing another.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from v2f_cli.envs.pixels import configure_rendering, render_kwargs
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.toy import ToyTradeoffEnv


def make_single_env(preset: EnvPreset, pixels: bool = False) -> gym.Env:
    """One copy of ``preset``; ``pixels``: a MuJoCo env that renders 84x84 frames from
    its tracking camera (see :mod:`v2f_cli.envs.pixels`)."""
    if preset.source == "toy":
        return ToyTradeoffEnv(**preset.kwargs)
    if preset.source == "mo-gymnasium":
        import mo_gymnasium  # noqa: F401  (registers the MO ids)
    kwargs = dict(preset.kwargs)
    if pixels:
        configure_rendering()
        kwargs |= render_kwargs()
    return gym.make(preset.gym_id, **kwargs)


def time_limit(preset: EnvPreset) -> int | None:
    """Steps after which the env truncates an episode; None: it has no time limit (the
    toy task ends by termination at its horizon, which is its natural end)."""
    if preset.source == "toy":
        return None
    if preset.source == "mo-gymnasium":
        import mo_gymnasium  # noqa: F401  (registers the MO ids)
    if "max_episode_steps" in preset.kwargs:
        return int(preset.kwargs["max_episode_steps"])
    return gym.spec(preset.gym_id).max_episode_steps


def reward_vector(preset: EnvPreset, reward, info: dict) -> np.ndarray:
    """The per-objective reward of one step, in the preset's objective order."""
    if preset.source == "toy":
        return np.asarray(info["reward_vector"], dtype=np.float64)
    if preset.source == "mo-gymnasium":
        return np.asarray(reward, dtype=np.float64)
    return np.array([float(info[k]) for k in preset.info_keys], dtype=np.float64)
