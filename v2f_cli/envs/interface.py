"""The one interface every stepping engine implements, and the data it hands back.

The learner, the rollout collector and the checkpoints see an engine only
through :class:`VectorEnv`; nothing outside an engine reads its private state.
Every engine resets a finished copy in the *same* step (the learner gets the
real last transition, the true final observation and the next episode's first
observation, never a dummy) and keeps termination and truncation apart, as
Gymnasium's TimeLimit gives them. An engine that can step each copy as soon as
its last step is back hands out a :class:`StepPipeline`, which the rollout
drives instead of ``step``; the rollout never asks which engine it has.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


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


@dataclass
class Arrivals:
    """What one batch of a :class:`StepPipeline` brought back.

    A stepped copy's fields follow :class:`StepResult` (``obs`` is its next
    observation; no reset has happened yet). A copy whose reset was asked for
    by :meth:`StepPipeline.send_resets` comes back in ``reset_ids`` with its
    new episode's first observation.
    """

    step_ids: np.ndarray  # (K,) copies whose step came back
    obs: np.ndarray  # (K, D) their next observations (the true last one where done)
    rewards: np.ndarray  # (K, I)
    scalar_rewards: np.ndarray  # (K,)
    terminated: np.ndarray  # (K,) bool
    truncated: np.ndarray  # (K,) bool, by v2f's time limit
    episodes: list[Episode]
    reset_ids: np.ndarray  # (R,) copies whose reset came back
    reset_obs: np.ndarray  # (R, D)


class StepPipeline(Protocol):
    """Copies stepped one by one, each as soon as its last step is back: a rollout
    sends a copy its next action on its arrival instead of waiting for all N.

    The copies drift apart in time, so the caller keeps each copy's own step count,
    and resets a copy that finished (``send_resets``) before stepping it again.
    """

    def send_steps(self, ids: np.ndarray, actions: np.ndarray) -> None:
        """Step copies ``ids`` (none of which has an operation in flight)."""
        ...

    def send_resets(self, ids: np.ndarray) -> None:
        """Start a new episode in copies ``ids`` (none with an operation in flight)."""
        ...

    def busy(self) -> bool:
        """Whether any copy has an operation in flight."""
        ...

    def receive(self) -> Arrivals:
        """Wait for the next batch of finished operations."""
        ...

    def finish_rollout(self, num_steps: int) -> None:
        """After a rollout of ``num_steps`` per copy, every copy idle."""
        ...


class VectorEnv(Protocol):
    """N copies of one preset stepped together, with reward vectors."""

    num_envs: int
    n_objectives: int
    #: The action space of one copy (a Box: the actor is a diagonal Gaussian).
    single_action_space: Any

    @property
    def obs_dim(self) -> int:
        """Length of one copy's (flat) observation."""
        ...

    @property
    def observations(self) -> np.ndarray:
        """The current observation of every copy, (N, obs_dim), a copy."""
        ...

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start every copy afresh (copy i seeded with seed + i); the observations."""
        ...

    def step(self, actions: np.ndarray) -> StepResult: ...

    def pipeline(self) -> StepPipeline | None:
        """The engine's stepping of copies as each comes back, which a rollout uses
        instead of ``step``; None: the engine steps every copy together."""
        ...

    def get_state(self) -> dict:
        """What a checkpoint needs to continue stepping (JSON-able)."""
        ...

    def set_state(self, state: dict) -> None: ...

    def close(self) -> None: ...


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

    def truncated(self, time_limit: int | None) -> np.ndarray:
        """Which copies reach ``time_limit`` with the step being taken now (TimeLimit's rule)."""
        if time_limit is None:
            return np.zeros(len(self.length), dtype=bool)
        return self.length + 1 >= time_limit

    def record(
        self,
        rewards: np.ndarray,
        scalar: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        ids: np.ndarray | None = None,
    ) -> list[Episode]:
        """Add one step of every copy, or of the copies ``ids`` (the arrays' rows, in
        that order); the episodes that ended in it, with their totals."""
        rows = slice(None) if ids is None else np.asarray(ids)
        self.returns[rows] += rewards
        self.scalar[rows] += scalar
        self.length[rows] += 1
        episodes = []
        for k in np.flatnonzero(terminated | truncated):
            i = int(k if ids is None else ids[k])
            episodes.append(
                Episode(
                    i,
                    self.returns[i].copy(),
                    float(self.scalar[i]),
                    int(self.length[i]),
                    bool(terminated[k]),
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
