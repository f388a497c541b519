"""The ``sync`` engine: the copies stepped in a loop in this process, with reward vectors.

Gymnasium 1.x vector envs reset a finished copy on the *next* step, which puts
a dummy transition (reward 0) into the rollout. This stepper resets a finished
copy in the *same* step instead (the :class:`~v2f_cli.envs.interface.VectorEnv`
contract).

It steps each copy's ``env.unwrapped`` and keeps the time limit itself, as the
envpool engine does: ``gym.make``'s wrappers (TimeLimit, OrderEnforcing, the
passive checker) change no number, and a copy restored from a checkpoint then
needs no wrapper's private flags set to be stepped without a reset.

A plain loop over copies: measured on Ant-v5, gymnasium's SyncVectorEnv is a
loop too and AsyncVectorEnv was slower on two cores.
"""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import numpy as np

from v2f_cli.envs.interface import EpisodeTracker, StepPipeline, StepResult
from v2f_cli.envs.pixels import CHANNELS, FRAME_SIZE, first_stack, next_stack, render_frame
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.single import make_single_env, reward_vector
from v2f_cli.envs.toy import ToyTradeoffEnv


class VectorRewardEnv:
    """N copies of one preset, reset in the same step as they finish."""

    def __init__(self, preset: EnvPreset, num_envs: int, pixels: bool = False):
        self.preset = preset
        self.num_envs = num_envs
        self._wrapped = [make_single_env(preset, pixels) for _ in range(num_envs)]
        self._envs = [env.unwrapped for env in self._wrapped]
        spec = self._wrapped[0].spec
        self.time_limit = None if spec is None else spec.max_episode_steps
        # Box spaces: the actor is a diagonal Gaussian on flat observations.
        self.single_observation_space = cast(gym.spaces.Box, self._wrapped[0].observation_space)
        self.single_action_space = cast(gym.spaces.Box, self._wrapped[0].action_space)
        self.n_objectives = preset.n_objectives
        self._obs = np.zeros((num_envs, self.obs_dim), dtype=np.float32)
        self.tracker = EpisodeTracker(num_envs, self.n_objectives)

    def observe(self, i: int, obs: np.ndarray, new_episode: bool) -> np.ndarray:
        """Copy i's observation as the policy sees it (here: the state, flattened)."""
        return np.ravel(obs)

    @property
    def obs_dim(self) -> int:
        return int(np.prod(self.single_observation_space.shape))

    @property
    def observations(self) -> np.ndarray:
        return self._obs.copy()

    def reset(self, seed: int | None = None) -> np.ndarray:
        for i, env in enumerate(self._envs):
            obs, _ = env.reset(seed=None if seed is None else seed + i)
            self._obs[i] = self.observe(i, obs, new_episode=True)
        self.tracker.clear()
        return self._obs.copy()

    def step(self, actions: np.ndarray) -> StepResult:
        n = self.num_envs
        rewards = np.zeros((n, self.n_objectives))
        scalar = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = self.tracker.truncated(self.time_limit)
        final_obs = np.empty_like(self._obs)
        for i, env in enumerate(self._envs):
            obs, r, term, trunc, info = env.step(actions[i])
            rewards[i] = reward_vector(self.preset, r, info)
            scalar[i] = float(np.sum(np.asarray(r)))  # MO-Gymnasium's reward is the vector
            terminated[i] = bool(term)
            truncated[i] |= bool(trunc)
            final_obs[i] = self.observe(i, obs, new_episode=False)
            if terminated[i] or truncated[i]:
                obs, _ = env.reset()
                self._obs[i] = self.observe(i, obs, new_episode=True)
            else:
                self._obs[i] = final_obs[i]
        episodes = self.tracker.record(rewards, scalar, terminated, truncated)
        return StepResult(
            self._obs.copy(), rewards, scalar, terminated, truncated, final_obs, episodes
        )

    def pipeline(self) -> StepPipeline | None:
        return None  # every copy steps in this process's loop: nothing to overlap

    # --- state for exact resume -------------------------------------------------

    def get_state(self) -> dict:
        """Everything needed to continue stepping exactly where we are (JSON-able)."""
        return {
            "obs": self._obs.tolist(),
            **self.tracker.get_state(),
            "envs": [_single_env_state(env) for env in self._envs],
        }

    def set_state(self, state: dict) -> None:
        self._obs[:] = np.asarray(state["obs"], dtype=np.float32)
        self.tracker.set_state(state)
        for env, s in zip(self._envs, state["envs"], strict=True):
            _set_single_env_state(env, s)

    def close(self) -> None:
        for env in self._wrapped:
            env.close()


def _single_env_state(base: Any) -> dict:
    """Simulator and RNG state of one (unwrapped) copy: MuJoCo or the toy task."""
    state: dict = {"rng": base.np_random.bit_generator.state}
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


def _set_single_env_state(base: Any, state: dict) -> None:
    # The time limit's count is the tracker's episode length (restored with it).
    base.np_random.bit_generator.state = state["rng"]
    if "toy" in state:
        base.set_state(state["toy"])
    elif "mujoco" in state:
        import mujoco

        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        mujoco.mj_setState(base.model, base.data, np.asarray(state["mujoco"]), spec)
        base.data.xpos[:] = np.asarray(state["xpos"])
        base.data.xipos[:] = np.asarray(state["xipos"])


class PixelVectorEnv(VectorRewardEnv):
    """The sync engine on rendered frames: each copy's observation is its last
    ``frame_stack`` 84x84 RGB frames from the tracking camera, channel-first and
    flattened (values 0..255; the learner scales them to [0, 1]). The frames in
    ``observations`` are the frame stacks' state, so a checkpoint restores them."""

    def __init__(self, preset: EnvPreset, num_envs: int, frame_stack: int):
        self.frame_stack = frame_stack
        super().__init__(preset, num_envs, pixels=True)
        self.single_observation_space = gym.spaces.Box(
            0, 255, (frame_stack * CHANNELS, FRAME_SIZE, FRAME_SIZE), np.uint8
        )
        self._obs = np.zeros((num_envs, self.obs_dim), dtype=np.float32)

    def observe(self, i: int, obs: np.ndarray, new_episode: bool) -> np.ndarray:
        frame = render_frame(self._envs[i])
        if new_episode:
            return first_stack(frame, self.frame_stack)
        return next_stack(self._obs[i], frame, self.frame_stack)
