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

import contextlib
import importlib.util
import os
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from v2f_cli.envs.interface import Arrivals, Episode, EpisodeTracker, StepPipeline, StepResult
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


@dataclass
class Batch:
    """One batch back from EnvPool: the copies' ids and their step's results."""

    env_id: np.ndarray  # (K,) int
    obs: np.ndarray  # (K, ...) as EnvPool gives it
    reward: np.ndarray  # (K,) float64, the env's scalar reward
    terminated: np.ndarray  # (K,) bool
    components: np.ndarray  # (K, I) float64, the preset's info keys in order


class RawPool:
    """EnvPool's C++ ``_send``/``_recv``/``_reset``, without the Python its wrappers run
    at every call.

    ``send`` and ``recv`` rebuild a config dict and a pytree per call, about a tenth
    of the main thread's work in a pipelined rollout. Here the positions of the keys
    in EnvPool's flat lists are read once; the arrays are the ones the wrappers would
    return (termination is ``done & ~trunc``, as its Gymnasium wrapper computes it).
    These are private names, used only with the EnvPool release v2f checks against
    (ENVPOOL_MUJOCO).
    """

    def __init__(self, pool, info_keys: list[str]):
        if pool.config.get("max_num_players", 1) != 1:
            raise ValueError("v2f steps single-agent EnvPool tasks only")
        self.pool = pool
        keys = list(pool._state_keys)
        self._env_id, self._done, self._trunc = (
            keys.index(k) for k in ("info:env_id", "done", "trunc")
        )
        self._reward, self._obs = keys.index("reward"), keys.index("obs")
        self._info = [keys.index(f"info:{k}") for k in info_keys]
        self._action_keys = list(pool._action_keys)
        self._action_dtype = pool.action_space.dtype

    def send(self, actions: np.ndarray, ids: np.ndarray) -> None:
        ids = np.asarray(ids, np.int32)
        parts = {
            "env_id": ids,
            "players.env_id": ids,  # one player per copy
            "action": np.ascontiguousarray(actions, dtype=self._action_dtype),
        }
        self.pool._send([parts[k] for k in self._action_keys])

    def reset(self, ids: np.ndarray) -> None:
        self.pool._reset(np.asarray(ids, np.int32))

    def recv(self) -> Batch:
        state = self.pool._recv()
        env_id = np.asarray(state[self._env_id])
        # Column by column into one array: np.stack's checks cost more than the copies.
        components = np.empty((len(env_id), len(self._info)))
        for col, key in enumerate(self._info):
            components[:, col] = state[key]
        return Batch(
            env_id=env_id,
            obs=state[self._obs],
            reward=np.asarray(state[self._reward], np.float64),
            terminated=np.asarray(state[self._done] & ~state[self._trunc], bool),
            components=components,
        )

    def close(self) -> None:
        self.pool = None  # EnvPool's threads end with the pool


def _thread_ids() -> set[int]:
    try:
        return {int(t) for t in os.listdir("/proc/self/task")}
    except OSError:  # not Linux
        return set()


def _yield_to_python(threads: set[int]) -> None:
    """Put EnvPool's worker threads under SCHED_BATCH (Linux): a worker woken by a
    send then no longer preempts the Python thread that sent it, which has the next
    batch's actions to compute. On two cores the main thread lost about 0.8 s of
    each 16k-step rollout to such preemptions (wall time in ``_send`` against 0.15 s
    of its CPU time). Best effort: where the policy cannot be set, nothing changes."""
    if not hasattr(os, "sched_setscheduler"):
        return
    for tid in threads:
        with contextlib.suppress(OSError):  # a thread gone, or a system that refuses
            os.sched_setscheduler(tid, os.SCHED_BATCH, os.sched_param(0))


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
        self.info_keys = self.spec.info_keys or preset.info_keys
        if len(self.info_keys) != len(preset.info_keys):
            raise ValueError(f"preset {preset.name!r}: envpool.info_keys must match info_keys")
        self._pool = self._make(self._seed)
        space = self._pool.pool.observation_space
        self._flat_dim = int(np.prod(space.shape))  # EnvPool's observation, flattened
        self._obs_dim = self.spec.obs_dim or self._flat_dim
        self.single_observation_space = gym.spaces.Box(
            space.low.reshape(-1)[: self._obs_dim].astype(np.float32),
            space.high.reshape(-1)[: self._obs_dim].astype(np.float32),
            dtype=np.float32,
        )
        self.single_action_space = self._pool.pool.action_space
        self._obs = np.zeros((num_envs, self._obs_dim), dtype=np.float32)
        self._ids = np.arange(num_envs)
        self._needs_reset = True

    @property
    def obs_dim(self) -> int:
        return self._obs_dim

    @property
    def observations(self) -> np.ndarray:
        return self._obs.copy()

    def _pool_shape(self) -> tuple[int, int]:
        """(copies in the pool, copies per batch): batch_size == num_envs, so every step
        returns every copy, in id order."""
        return self.num_envs, self.num_envs

    def _make(self, seed: int) -> RawPool:
        import envpool

        kwargs = dict(self.spec.kwargs)
        # The time limit is ours (see step): EnvPool reports a copy that fails on its
        # last allowed step as truncated only, where Gymnasium says terminated too.
        kwargs["max_episode_steps"] = NO_TIME_LIMIT
        envs, batch = self._pool_shape()
        before = _thread_ids()
        pool = envpool.make(
            self.spec.task_id,
            env_type="gymnasium",
            num_envs=envs,
            batch_size=batch,
            num_threads=self.threads,
            seed=seed % 2**31,  # EnvPool takes int32 seeds (copy i gets seed + i)
            **kwargs,
        )
        _yield_to_python(_thread_ids() - before)
        return RawPool(pool, self.info_keys)

    def _keep(self, obs: np.ndarray) -> np.ndarray:
        # Not reshape(-1): a batch may hold none of our copies.
        return obs.reshape(obs.shape[0], self._flat_dim)[:, : self._obs_dim]

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start every copy afresh; with a seed, copy i is seeded with seed + i."""
        if seed is not None and (seed != self._seed or not self._needs_reset):
            # EnvPool takes its seeds when it is built; building one costs ~10 ms.
            self._rebuild(seed)
        self._start_episodes()
        self._needs_reset = False
        self.tracker.clear()
        return self._obs.copy()

    def _rebuild(self, seed: int) -> None:
        self._pool = self._make(seed)
        self._seed = seed
        self.steps = 0

    def _start_episodes(self) -> None:
        self._pool.reset(self._ids)
        first = self._pool.recv()
        self._obs[first.env_id] = self._keep(first.obs)

    def step(self, actions: np.ndarray) -> StepResult:
        if self._needs_reset:
            raise RuntimeError("reset() the EnvPoolVectorEnv before stepping it")
        self._pool.send(actions, self._ids)
        got = self._pool.recv()
        if not np.array_equal(got.env_id, self._ids):
            raise RuntimeError("EnvPool returned the copies out of order")
        rewards, scalar, terminated = got.components, got.reward, got.terminated
        # Gymnasium's TimeLimit: truncated at the limit, whether or not it also terminated.
        truncated = self.tracker.truncated(self.time_limit)
        final_obs = self._keep(got.obs).astype(np.float32, copy=True)
        self._obs[:] = final_obs
        done = np.flatnonzero(terminated | truncated)
        if len(done):
            self._pool.reset(done)
            first = self._pool.recv()
            self._obs[first.env_id] = self._keep(first.obs)
        self.steps += 1
        episodes = self.tracker.record(rewards, scalar, terminated, truncated)
        return StepResult(
            self._obs.copy(), rewards, scalar, terminated, truncated, final_obs, episodes
        )

    def pipeline(self) -> StepPipeline | None:
        return None  # each step waits for all copies: PipelinedEnvPool overlaps them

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
        self._pool.close()


def pipeline_batch(num_envs: int, threads: int) -> int:
    """How many copies each of the pipelined engine's batches returns: all but one per
    EnvPool thread, so that every thread has a copy to step while Python acts for the
    batch. Fewer, larger batches cost Python less per step: on Ant with 8 copies and 2
    threads a rollout ran 8,346 steps/s with batches of 6 against 8,068 with 4 (half,
    the first rule) and 7,612 with 3 (``python -m bench.bench_pipeline_batch``). The
    batch size changes no number a rollout stores (tests/test_envs_pipelined.py)."""
    return max(1, num_envs - max(1, min(threads, num_envs)))


class PipelinedEnvPool(EnvPoolVectorEnv):
    """The envpool engine in EnvPool's async mode, its own
    :class:`~v2f_cli.envs.interface.StepPipeline`: Python chooses a batch of the
    copies' actions while the C++ threads step the others.

    Each ``receive`` returns the first ``batch`` (:func:`pipeline_batch`: N minus one
    copy per thread) operations to finish, whichever copies they belong to, so
    copies drift apart in time; the caller keeps each copy's own step count.
    EnvPool's ``recv`` blocks until ``batch`` results are in, so fewer than
    ``batch`` operations in flight would block for ever (near a rollout's end, when
    finished copies wait for the next policy).
    ``batch - 1`` spare copies, outside the learner's, take a cheap reset whenever
    fewer than ``batch`` operations are in flight; their results are dropped
    whenever they come back (one may still be in flight when a rollout ends). At
    least one learner operation is in flight whenever ``receive`` is called, so an
    idle spare is always there. Copy i of the learner is still seeded with seed + i,
    so its episodes are the ones the sync envpool engine gives it.
    """

    def __init__(
        self, preset: EnvPreset, num_envs: int, threads: int = 2, batch: int | None = None
    ):
        if num_envs < 2:
            raise ValueError("the pipelined envpool engine needs at least 2 copies")
        self.batch = pipeline_batch(num_envs, threads) if batch is None else batch
        if not 1 <= self.batch < num_envs:
            raise ValueError(f"a batch of {self.batch} copies of {num_envs} leaves none in flight")
        self.spares = np.arange(num_envs, num_envs + self.batch - 1, dtype=np.int32)
        self.in_flight = 0
        self._op = np.zeros(num_envs, np.int8)  # 0 idle, 1 step pending, 2 reset pending
        # (_op != 0).sum(), kept as a count: busy() is asked at every arrival
        self._pending = 0
        self._spare_busy = np.zeros(len(self.spares), bool)
        super().__init__(preset, num_envs, threads)

    def _pool_shape(self) -> tuple[int, int]:
        return self.num_envs + len(self.spares), self.batch

    # --- the pipeline --------------------------------------------------------------

    def pipeline(self) -> StepPipeline | None:
        return self

    def send_steps(self, ids: np.ndarray, actions: np.ndarray) -> None:
        if self._op[ids].any():
            raise RuntimeError("a copy was sent a step while it still had one in flight")
        self._pool.send(actions, ids)
        self._op[ids] = 1
        self.in_flight += len(ids)
        self._pending += len(ids)

    def send_resets(self, ids: np.ndarray) -> None:
        if len(ids) == 0:
            return
        if self._op[ids].any():
            raise RuntimeError("a copy was reset while it still had a step in flight")
        self._pool.reset(ids)
        self._op[ids] = 2
        self.in_flight += len(ids)
        self._pending += len(ids)

    def busy(self) -> bool:
        """Whether any learner copy has an operation in flight."""
        return self._pending > 0

    def receive(self) -> Arrivals:
        """Wait for the next batch of finished operations."""
        if not self.busy():
            raise RuntimeError("receive() with nothing of the learner's in flight")
        if self.in_flight < self.batch:
            idle = np.flatnonzero(~self._spare_busy)[: self.batch - self.in_flight]
            self._pool.reset(self.spares[idle])
            self._spare_busy[idle] = True
            self.in_flight += len(idle)
        got = self._pool.recv()
        ids = got.env_id
        self.in_flight -= len(ids)
        obs = self._keep(got.obs)
        rewards, scalar, terminated = got.components, got.reward, got.terminated
        if ids.max() >= self.num_envs:  # a spare's result: drop it
            mine = ids < self.num_envs
            self._spare_busy[ids[~mine] - self.num_envs] = False
            ids, obs, rewards = ids[mine], obs[mine], rewards[mine]
            scalar, terminated = scalar[mine], terminated[mine]
        kind = self._op[ids]
        self._op[ids] = 0
        self._pending -= len(ids)
        reset = kind == 2
        if reset.any():
            stepped = ~reset
            r_ids, r_obs = ids[reset], obs[reset]
            ids, obs, rewards = ids[stepped], obs[stepped], rewards[stepped]
            scalar, terminated = scalar[stepped], terminated[stepped]
        else:
            r_ids, r_obs = ids[:0], obs[:0]
        truncated = self.tracker.truncated(self.time_limit)[ids]
        episodes = self.tracker.record(rewards, scalar, terminated, truncated, ids=ids)
        obs = obs.astype(np.float32)
        r_obs = r_obs.astype(np.float32)
        self._obs[ids] = obs
        self._obs[r_ids] = r_obs
        return Arrivals(ids, obs, rewards, scalar, terminated, truncated, episodes, r_ids, r_obs)

    def finish_rollout(self, num_steps: int) -> None:
        """After a pipelined rollout of ``num_steps`` per copy (every copy is idle)."""
        if self.busy():
            raise RuntimeError("a rollout ended with a learner copy still in flight")
        self.steps += num_steps

    # --- the VectorEnv interface, on the same pool -----------------------------------

    def _rebuild(self, seed: int) -> None:
        super()._rebuild(seed)
        self._op[:] = 0  # whatever was in flight went with the old pool
        self._pending = 0
        self._spare_busy[:] = False
        self.in_flight = 0

    def _start_episodes(self) -> None:
        self.settle()
        self.send_resets(self._ids)
        self.settle()

    def settle(self) -> None:
        """Wait until no learner copy is in flight (their results kept)."""
        while self.busy():
            self.receive()

    def step(self, actions: np.ndarray) -> StepResult:
        """All copies one step, resets in the same step: :class:`EnvPoolVectorEnv`'s
        result from the pipelined pool."""
        if self._needs_reset:
            raise RuntimeError("reset() the PipelinedEnvPool before stepping it")
        n = self.num_envs
        self.send_steps(self._ids, actions)
        rewards = np.zeros((n, self.n_objectives))
        scalar, final_obs = np.zeros(n), np.zeros((n, self._obs_dim), np.float32)
        terminated, truncated = np.zeros(n, bool), np.zeros(n, bool)
        episodes: list[Episode] = []
        while self.busy():
            got = self.receive()
            ids = got.step_ids
            rewards[ids], scalar[ids], final_obs[ids] = got.rewards, got.scalar_rewards, got.obs
            terminated[ids], truncated[ids] = got.terminated, got.truncated
            episodes.extend(got.episodes)
            self.send_resets(ids[got.terminated | got.truncated])
        self.steps += 1
        episodes.sort(key=lambda e: e.env_index)
        return StepResult(
            self._obs.copy(), rewards, scalar, terminated, truncated, final_obs, episodes
        )
