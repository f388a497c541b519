"""A tiny continuous-control task whose convex coverage set is known in closed form.

The agent picks a point ``a`` in the square [-1, 1]^2 at every step. Objective i
pays ``-|a - p_i|^2``, where the targets ``p_i`` sit on a circle of radius 0.8.
The objectives conflict: no single point is near every target.

For a weight ``w`` on the simplex the best action is the weighted centroid
``a*(w) = sum_i w_i p_i`` (set the gradient of ``sum_i w_i |a - p_i|^2`` to zero),
so the optimal scalarized return over ``horizon`` steps is

    V*(w) = -horizon * sum_i w_i |a*(w) - p_i|^2.

The time step is part of the observation and the episode terminates (a real end,
not a time limit) after ``horizon`` steps, so the task is Markov and a whole
learner run takes seconds.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

RADIUS = 0.8


def toy_targets(n_objectives: int) -> np.ndarray:
    """Targets p_i, evenly spaced on a circle; shape (I, 2)."""
    angles = np.pi / 2 + 2 * np.pi * np.arange(n_objectives) / n_objectives
    if n_objectives == 2:
        angles = np.array([0.0, np.pi])
    return RADIUS * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def toy_optimal_action(weight: np.ndarray, n_objectives: int) -> np.ndarray:
    return np.asarray(weight, dtype=float) @ toy_targets(n_objectives)


def toy_value_vector(action: np.ndarray, n_objectives: int, horizon: int) -> np.ndarray:
    """Undiscounted return vector of playing ``action`` at every step."""
    diff = np.asarray(action, dtype=float)[None, :] - toy_targets(n_objectives)
    return -horizon * np.sum(diff**2, axis=1)


def toy_optimal_value(weight: np.ndarray, n_objectives: int, horizon: int) -> float:
    """V*(w), the closed-form optimum of the scalarized return."""
    w = np.asarray(weight, dtype=float)
    return float(w @ toy_value_vector(toy_optimal_action(w, n_objectives), n_objectives, horizon))


class ToyTradeoffEnv(gym.Env):
    """Gymnasium env for the task above; the reward vector is in ``info['reward_vector']``."""

    metadata = {"render_modes": []}

    def __init__(self, n_objectives: int = 2, horizon: int = 8):
        if n_objectives < 2:
            raise ValueError("the toy task needs at least 2 objectives")
        self.n_objectives = n_objectives
        self.horizon = horizon
        self.targets = toy_targets(n_objectives)
        self.observation_space = gym.spaces.Box(-1.0, 2.0, shape=(2,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.t = 0

    def _obs(self) -> np.ndarray:
        return np.array([self.t / self.horizon, 1.0], dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        vec = -np.sum((a[None, :] - self.targets) ** 2, axis=1)
        self.t += 1
        terminated = self.t >= self.horizon
        return self._obs(), float(vec.sum()), terminated, False, {"reward_vector": vec}

    def get_state(self) -> dict:
        return {"t": self.t}

    def set_state(self, state: dict) -> None:
        self.t = int(state["t"])
