"""Step the N copies in EnvPool's C++ thread pool, with VectorRewardEnv's semantics.

EnvPool (an optional dependency, the ``fast`` extra) runs MuJoCo tasks in
native threads, so both cores step copies while Python waits once per step
instead of once per copy. A preset opts in with an ``envpool`` block naming
EnvPool's task; the dynamics are the same as Gymnasium's when both link the
same MuJoCo version (the ``fast`` extra pins it, ``tests/test_envs_pooled.py``
checks it step by step).

Three things EnvPool does differently are undone here:

* It resets a finished copy on the *next* step (a dummy transition). We reset
  the finished copies by id in the same step, so the learner sees the real
  last transition, the true final observation and the next first observation.
* It says "truncated" and not "terminated" for a copy that fails on its last
  allowed step. v2f keeps the time limit itself (EnvPool's is set out of
  reach), so termination and truncation come out as Gymnasium's TimeLimit
  gives them.
* It keeps the contact forces in Ant's observation whenever the contact cost
  is in the reward; ``obs_dim`` keeps the leading entries (Gymnasium's layout
  puts the forces last), so the observation matches the preset's Gymnasium one.

What it cannot do is restore a simulator's state. A checkpoint records only
how many steps were taken; resuming restarts every copy from a fresh episode
seeded from that count (the sync engine resumes bit for bit).
"""

from __future__ import annotations

import importlib.util

import gymnasium as gym
import numpy as np

from v2f_cli.envs.interface import EpisodeTracker, StepResult
from v2f_cli.envs.presets import EnvPreset

INSTALL_HINT = "install the 'fast' extra: pip install 'v2f[fast]'"
#: Far beyond any preset's limit, so that EnvPool itself never truncates.
NO_TIME_LIMIT = 2**30


#: EnvPool releases and the MuJoCo each links; the dynamics equal Gymnasium's only
#: when the mujoco bindings are that version (checked for these pairs).
ENVPOOL_MUJOCO = {"1.2.5": "3.6.0"}


def envpool_installed() -> bool:
    return importlib.util.find_spec("envpool") is not None


def envpool_mismatch() -> str | None:
    """Why the installed EnvPool cannot stand in for Gymnasium here, or None if it can."""
    from importlib.metadata import version

    if not envpool_installed():
        return f"the envpool engine needs EnvPool; {INSTALL_HINT}"
    pool, bindings = version("envpool"), version("mujoco")
    wanted = ENVPOOL_MUJOCO.get(pool)
    if wanted is None:
        return f"EnvPool {pool} is not one v2f has checked against Gymnasium; {INSTALL_HINT}"
    if bindings != wanted:
        return (
            f"EnvPool {pool} simulates with MuJoCo {wanted} but the mujoco package is "
            f"{bindings}, so its dynamics would differ from Gymnasium's; {INSTALL_HINT}"
        )
    return None


class EnvPoolVectorEnv:
    """N copies of a preset in one EnvPool (a :class:`~v2f_cli.envs.interface.VectorEnv`)."""

    def __init__(self, preset: EnvPreset, num_envs: int, threads: int = 2):
        if preset.envpool is None:
            raise ValueError(f"preset {preset.name!r} has no envpool block")
        self.preset = preset
        self.spec = preset.envpool
        self.num_envs = num_envs
        self.threads = max(1, min(threads, num_envs))
        self.n_objectives = preset.n_objectives
        self.tracker = EpisodeTracker(num_envs, self.n_objectives)
        limit = preset.kwargs.get("max_episode_steps") or gym.spec(preset.gym_id).max_episode_steps
        if limit is None:
            raise ValueError(f"preset {preset.name!r}: its env has no time limit")
        self.time_limit = int(limit)
        self.steps = 0  # vector steps taken since the last seeded reset
        self._seed = 0
        self._pool = self._make(self._seed)
        space = self._pool.observation_space
        self.info_keys = self.spec.info_keys or preset.info_keys
        if len(self.info_keys) != len(preset.info_keys):
            raise ValueError(f"preset {preset.name!r}: envpool.info_keys must match info_keys")
        self._obs_dim = self.spec.obs_dim or int(np.prod(space.shape))
        self.single_observation_space = gym.spaces.Box(
            space.low.reshape(-1)[: self._obs_dim].astype(np.float32),
            space.high.reshape(-1)[: self._obs_dim].astype(np.float32),
            dtype=np.float32,
        )
        self.single_action_space = self._pool.action_space
        self._obs = np.zeros((num_envs, self._obs_dim), dtype=np.float32)
        self._ids = np.arange(num_envs)
        self._needs_reset = True

    @property
    def obs_dim(self) -> int:
        return self._obs_dim

    @property
    def observations(self) -> np.ndarray:
        return self._obs.copy()

    def _make(self, seed: int):
        import envpool

        kwargs = dict(self.spec.kwargs)
        # The time limit is ours (see step): EnvPool reports a copy that fails on its
        # last allowed step as truncated only, where Gymnasium says terminated too.
        kwargs["max_episode_steps"] = NO_TIME_LIMIT
        # batch_size == num_envs: every step returns every copy, in id order.
        return envpool.make(
            self.spec.task_id,
            env_type="gymnasium",
            num_envs=self.num_envs,
            batch_size=self.num_envs,
            num_threads=self.threads,
            seed=seed % 2**31,  # EnvPool takes int32 seeds (copy i gets seed + i)
            **kwargs,
        )

    def _keep(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(obs.shape[0], -1)[:, : self._obs_dim]

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start every copy afresh; with a seed, copy i is seeded with seed + i."""
        if seed is not None and (seed != self._seed or not self._needs_reset):
            # EnvPool takes its seeds when it is built; building one costs ~10 ms.
            self._pool = self._make(seed)
            self._seed = seed
            self.steps = 0
        obs, info = self._pool.reset()
        self._obs[info["env_id"]] = self._keep(obs)
        self._needs_reset = False
        self.tracker.clear()
        return self._obs.copy()

    def step(self, actions: np.ndarray) -> StepResult:
        if self._needs_reset:
            raise RuntimeError("reset() the EnvPoolVectorEnv before stepping it")
        obs, reward, terminated, _, info = self._pool.step(
            np.asarray(actions, dtype=self.single_action_space.dtype)
        )
        if not np.array_equal(info["env_id"], self._ids):
            raise RuntimeError("EnvPool returned the copies out of order")
        rewards = np.stack([np.asarray(info[k], np.float64) for k in self.info_keys], 1)
        scalar = np.asarray(reward, np.float64)
        terminated = np.asarray(terminated, bool)
        # Gymnasium's TimeLimit: truncated at the limit, whether or not it also terminated.
        truncated = self.tracker.truncated(self.time_limit)
        final_obs = self._keep(obs).astype(np.float32, copy=True)
        self._obs[:] = final_obs
        done = np.flatnonzero(terminated | truncated)
        if len(done):
            first, first_info = self._pool.reset(done.astype(np.int32))
            self._obs[first_info["env_id"]] = self._keep(first)
        self.steps += 1
        episodes = self.tracker.record(rewards, scalar, terminated, truncated)
        return StepResult(
            self._obs.copy(), rewards, scalar, terminated, truncated, final_obs, episodes
        )

    # --- checkpoints: a step count, not a simulator state ---------------------------

    def get_state(self) -> dict:
        return {"engine": "envpool", "seed": self._seed, "steps": self.steps}

    def set_state(self, state: dict) -> None:
        """Continue with fresh episodes, seeded from the recorded position."""
        if state.get("engine") != "envpool":
            raise ValueError("this checkpoint's env state is not from the envpool engine")
        self.reset(seed=int(state["seed"]) + int(state["steps"]) * self.num_envs)
        self.steps = int(state["steps"])

    def close(self) -> None:
        self._pool = None
