"""Step several copies of an environment and hand back reward vectors.

Gymnasium 1.x vector envs reset a finished copy on the *next* step, which puts
a dummy transition (reward 0) into the rollout. This stepper resets a finished
copy in the *same* step instead: the learner gets the real last transition, the
true final observation (to bootstrap a truncated episode from) and the first
observation of the next episode, and never a dummy. Termination and truncation
stay distinct.

A plain loop over copies: measured on Ant-v5, gymnasium's SyncVectorEnv is a
loop too and AsyncVectorEnv was slower on two cores.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.toy import ToyTradeoffEnv


def make_single_env(preset: EnvPreset) -> gym.Env:
    if preset.source == "toy":
        return ToyTradeoffEnv(**preset.kwargs)
    if preset.source == "mo-gymnasium":
        import mo_gymnasium  # noqa: F401  (registers the MO ids)
    return gym.make(preset.gym_id, **preset.kwargs)


def reward_vector(preset: EnvPreset, reward, info: dict) -> np.ndarray:
    """The per-objective reward of one step, in the preset's objective order."""
    if preset.source == "toy":
        return np.asarray(info["reward_vector"], dtype=np.float64)
    if preset.source == "mo-gymnasium":
        return np.asarray(reward, dtype=np.float64)
    return np.array([float(info[k]) for k in preset.info_keys], dtype=np.float64)


@dataclass
class Episode:
    """One finished episode of one copy."""

    env_index: int
    returns: np.ndarray  # (I,) undiscounted per-objective return
    scalar_return: float  # the env's own scalar reward, summed
    length: int
    terminated: bool


@dataclass
class StepResult:
    obs: np.ndarray  # (N, D) next observation; the new episode's first one where done
    rewards: np.ndarray  # (N, I)
    scalar_rewards: np.ndarray  # (N,)
    terminated: np.ndarray  # (N,) bool
    truncated: np.ndarray  # (N,) bool
    final_obs: np.ndarray  # (N, D) the true last observation (== obs where not done)
    episodes: list[Episode] = field(default_factory=list)


class EpisodeTracker:
    """Running per-copy returns and lengths; hands back each episode as it ends."""

    def __init__(self, num_envs: int, n_objectives: int):
        self.returns = np.zeros((num_envs, n_objectives))
        self.scalar = np.zeros(num_envs)
        self.length = np.zeros(num_envs, dtype=np.int64)

    def clear(self) -> None:
        self.returns[:] = 0.0
        self.scalar[:] = 0.0
        self.length[:] = 0

    def record(
        self,
        rewards: np.ndarray,
        scalar: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
    ) -> list[Episode]:
        """Add one step of every copy; the episodes that ended in it, with their totals."""
        self.returns += rewards
        self.scalar += scalar
        self.length += 1
        episodes = []
        for i in np.flatnonzero(terminated | truncated):
            episodes.append(
                Episode(
                    int(i),
                    self.returns[i].copy(),
                    float(self.scalar[i]),
                    int(self.length[i]),
                    bool(terminated[i]),
                )
            )
            self.returns[i] = 0.0
            self.scalar[i] = 0.0
            self.length[i] = 0
        return episodes

    def get_state(self) -> dict:
        return {
            "ep_returns": self.returns.tolist(),
            "ep_scalar": self.scalar.tolist(),
            "ep_length": self.length.tolist(),
        }

    def set_state(self, state: dict) -> None:
        self.returns[:] = np.asarray(state["ep_returns"])
        self.scalar[:] = np.asarray(state["ep_scalar"])
        self.length[:] = np.asarray(state["ep_length"])


class VectorRewardEnv:
    """N copies of one preset, reset in the same step as they finish."""

    def __init__(self, preset: EnvPreset, num_envs: int):
        self.preset = preset
        self.num_envs = num_envs
        self.envs = [make_single_env(preset) for _ in range(num_envs)]
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.n_objectives = preset.n_objectives
        obs_dim = int(np.prod(self.single_observation_space.shape))
        self._obs = np.zeros((num_envs, obs_dim), dtype=np.float32)
        self.tracker = EpisodeTracker(num_envs, self.n_objectives)

    def reset(self, seed: int | None = None) -> np.ndarray:
        for i, env in enumerate(self.envs):
            obs, _ = env.reset(seed=None if seed is None else seed + i)
            self._obs[i] = np.ravel(obs)
        self.tracker.clear()
        return self._obs.copy()

    def step(self, actions: np.ndarray) -> StepResult:
        n = self.num_envs
        rewards = np.zeros((n, self.n_objectives))
        scalar = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        final_obs = np.empty_like(self._obs)
        for i, env in enumerate(self.envs):
            obs, r, term, trunc, info = env.step(actions[i])
            rewards[i] = reward_vector(self.preset, r, info)
            scalar[i] = float(np.sum(r)) if self.preset.source == "mo-gymnasium" else float(r)
            terminated[i], truncated[i] = bool(term), bool(trunc)
            final_obs[i] = np.ravel(obs)
            if term or trunc:
                obs, _ = env.reset()
            self._obs[i] = np.ravel(obs)
        episodes = self.tracker.record(rewards, scalar, terminated, truncated)
        return StepResult(
            self._obs.copy(), rewards, scalar, terminated, truncated, final_obs, episodes
        )

    # --- state for exact resume -------------------------------------------------

    def get_state(self) -> dict:
        """Everything needed to continue stepping exactly where we are (JSON-able)."""
        return {
            "obs": self._obs.tolist(),
            **self.tracker.get_state(),
            "envs": [_single_env_state(env) for env in self.envs],
        }

    def set_state(self, state: dict) -> None:
        self._obs[:] = np.asarray(state["obs"], dtype=np.float32)
        self.tracker.set_state(state)
        for env, s in zip(self.envs, state["envs"], strict=True):
            _set_single_env_state(env, s)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def _time_limit(env: gym.Env):
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            return env
        env = env.env
    return None


def _single_env_state(env: gym.Env) -> dict:
    """Simulator, RNG and time-limit state of one copy (MuJoCo or the toy task)."""
    base = env.unwrapped
    state: dict = {"rng": base.np_random.bit_generator.state}
    limit = _time_limit(env)
    if limit is not None:
        state["elapsed"] = limit._elapsed_steps
    if isinstance(base, ToyTradeoffEnv):
        state["toy"] = base.get_state()
    elif hasattr(base, "data") and hasattr(base, "model"):
        # The full integration state (incl. the solver's warm start), so that
        # stepping on continues bit for bit, not just from the same qpos/qvel.
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        buf = np.empty(mujoco.mj_stateSize(base.model, spec))
        mujoco.mj_getState(base.model, base.data, buf, spec)
        state["mujoco"] = buf.tolist()
        # env.step reads body positions *before* mj_step; after a step they still hold
        # the previous kinematics, so they are state too and are restored as they were.
        state["xpos"] = base.data.xpos.tolist()
        state["xipos"] = base.data.xipos.tolist()
    return state


def _set_single_env_state(env: gym.Env, state: dict) -> None:
    base = env.unwrapped
    base.np_random.bit_generator.state = state["rng"]
    # A restored copy is mid-episode and may never have been reset in this process:
    # OrderEnforcing must not demand a reset (it raised ResetNeeded on resuming any
    # gym.make env), and the passive checker's first-step check, which compares with
    # the reset's data, has nothing to compare with (the original run did it).
    wrapper = env
    while isinstance(wrapper, gym.Wrapper):
        if isinstance(wrapper, gym.wrappers.OrderEnforcing):
            wrapper._has_reset = True
        if isinstance(wrapper, gym.wrappers.PassiveEnvChecker):
            wrapper.checked_step = True
            wrapper.checked_data_reuse = True
        wrapper = wrapper.env
    limit = _time_limit(env)
    if limit is not None and "elapsed" in state:
        limit._elapsed_steps = state["elapsed"]
    if "toy" in state:
        base.set_state(state["toy"])
    elif "mujoco" in state:
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        mujoco.mj_setState(base.model, base.data, np.asarray(state["mujoco"]), spec)
        base.data.xpos[:] = np.asarray(state["xpos"])
        base.data.xipos[:] = np.asarray(state["xipos"])
