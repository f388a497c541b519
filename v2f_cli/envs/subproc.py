"""Step the N copies in W worker processes, with VectorRewardEnv's exact semantics.

The copies are split into W contiguous shards; worker k owns copies lo_k..hi_k-1
and steps them exactly as :class:`~v2f_cli.envs.vector.VectorRewardEnv` would
(same-step reset, copy i seeded with seed + i), so a seeded run gives bit-identical
transitions on either engine, and checkpoints are interchangeable between them.

Per step the data never goes through a pipe: actions, observations, rewards and
flags live in one shared-memory block that both sides view as numpy arrays. The
pipe only carries a two-byte "step" command and a one-byte "done" reply per
worker. Episode bookkeeping (returns, lengths) stays in the parent.

Workers leave the parent in control: they ignore SIGINT and sit in their own
process group (a terminal's Ctrl-C or a group-wide SIGTERM reaches only the
parent, whose handlers ask the loop to stop after the iteration), they exit on
``close()``, and they exit by themselves within about a second if the parent dies.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import pickle
import signal
import traceback
import weakref
from dataclasses import dataclass

import numpy as np

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.vector import (
    EpisodeTracker,
    StepResult,
    _set_single_env_state,
    _single_env_state,
    make_single_env,
    reward_vector,
)

#: How often an idle worker checks that its parent still lives (seconds).
PARENT_POLL_S = 0.5
#: How long close() waits for a worker to exit before killing it (seconds).
CLOSE_TIMEOUT_S = 5.0
#: Every action dtype fits in this many bytes per element (float64, int64).
_ACTION_ITEMSIZE = 8

_STEP = b"s"
_OK = b"k"
_ERR = b"e"


@dataclass(frozen=True)
class _Layout:
    """Where each array sits in the shared block (byte offsets, 64-byte aligned)."""

    num_envs: int
    obs_dim: int
    act_shape: tuple[int, ...]
    n_objectives: int
    offsets: dict[str, int]
    nbytes: int

    @staticmethod
    def build(num_envs: int, obs_dim: int, act_shape: tuple[int, ...], n_obj: int) -> _Layout:
        n, act = num_envs, int(np.prod(act_shape, dtype=np.int64))
        sizes = {
            "actions": n * act * _ACTION_ITEMSIZE,
            "obs": n * obs_dim * 4,
            "final_obs": n * obs_dim * 4,
            "rewards": n * n_obj * 8,
            "scalar": n * 8,
            "terminated": n,
            "truncated": n,
        }
        offsets, at = {}, 0
        for name, size in sizes.items():
            offsets[name] = at
            at += -(-max(size, 1) // 64) * 64
        return _Layout(n, obs_dim, tuple(act_shape), n_obj, offsets, at)

    def views(self, buf) -> dict[str, np.ndarray]:
        """Numpy views of the block (the action view is re-typed per step)."""
        n, d, i = self.num_envs, self.obs_dim, self.n_objectives

        def view(name, dtype, shape):
            count = int(np.prod(shape, dtype=np.int64))
            return np.frombuffer(buf, dtype, count, self.offsets[name]).reshape(shape)

        return {
            "obs": view("obs", np.float32, (n, d)),
            "final_obs": view("final_obs", np.float32, (n, d)),
            "rewards": view("rewards", np.float64, (n, i)),
            "scalar": view("scalar", np.float64, (n,)),
            "terminated": view("terminated", np.bool_, (n,)),
            "truncated": view("truncated", np.bool_, (n,)),
        }

    def action_view(self, buf, dtype: np.dtype) -> np.ndarray:
        shape = (self.num_envs, *self.act_shape)
        count = int(np.prod(shape, dtype=np.int64))
        return np.frombuffer(buf, dtype, count, self.offsets["actions"]).reshape(shape)


def split_shards(num_envs: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous [lo, hi) ranges of copies, near-equal, larger first; none empty."""
    workers = max(1, min(workers, num_envs))
    base, extra = divmod(num_envs, workers)
    shards, lo = [], 0
    for k in range(workers):
        hi = lo + base + (k < extra)
        shards.append((lo, hi))
        lo = hi
    return shards


class ShardedVectorEnv:
    """N copies of one preset in W worker processes; the interface of VectorRewardEnv."""

    def __init__(
        self,
        preset: EnvPreset,
        num_envs: int,
        workers: int = 2,
        context: str = "fork",
    ):
        self.preset = preset
        self.num_envs = num_envs
        self.n_objectives = preset.n_objectives
        # One local copy tells the spaces (and sizes the shared block); then it goes.
        probe = make_single_env(preset)
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        probe.close()
        obs_dim = int(np.prod(self.single_observation_space.shape))
        act_shape = tuple(self.single_action_space.shape or ())
        self._layout = _Layout.build(num_envs, obs_dim, act_shape, self.n_objectives)
        ctx = mp.get_context(context)
        self._buf = ctx.RawArray("b", self._layout.nbytes)
        self._views = self._layout.views(self._buf)
        self._obs = self._views["obs"]  # the current observation, shared with the workers
        self.tracker = EpisodeTracker(num_envs, self.n_objectives)
        self.shards = split_shards(num_envs, workers)
        self._conns = []
        self._procs = []
        self._closed = False
        try:
            for lo, hi in self.shards:
                parent_end, child_end = ctx.Pipe(duplex=True)
                proc = ctx.Process(
                    target=_worker,
                    args=(child_end, parent_end, preset, lo, hi, self._buf, self._layout),
                    name=f"v2f-env-{lo}-{hi}",
                    daemon=True,
                )
                proc.start()
                child_end.close()
                self._conns.append(parent_end)
                self._procs.append(proc)
            self._gather()
        except BaseException:
            self.close()
            raise
        self._finalizer = weakref.finalize(self, _shutdown, self._conns, self._procs)

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self._procs]

    # --- the VectorRewardEnv interface ----------------------------------------------

    def reset(self, seed: int | None = None) -> np.ndarray:
        for conn, (lo, _) in zip(self._conns, self.shards, strict=True):
            self._send(conn, ("reset", None if seed is None else seed + lo))
        self._gather()
        self.tracker.clear()
        return self._obs.copy()

    def step(self, actions: np.ndarray) -> StepResult:
        actions = np.asarray(actions)
        if actions.dtype.itemsize > _ACTION_ITEMSIZE or actions.dtype.kind not in "fiub":
            raise TypeError(f"actions of dtype {actions.dtype} cannot be shared")
        # The workers see the actions in the caller's dtype: Ant's control cost is
        # computed in it, so a cast would change the rewards.
        self._layout.action_view(self._buf, actions.dtype)[:] = actions
        command = _STEP + actions.dtype.char.encode()
        self._check_open()
        for conn in self._conns:
            conn.send_bytes(command)
        self._gather()
        v = self._views
        rewards = v["rewards"].copy()
        scalar = v["scalar"].copy()
        terminated = v["terminated"].copy()
        truncated = v["truncated"].copy()
        episodes = self.tracker.record(rewards, scalar, terminated, truncated)
        return StepResult(
            self._obs.copy(),
            rewards,
            scalar,
            terminated,
            truncated,
            v["final_obs"].copy(),
            episodes,
        )

    def get_state(self) -> dict:
        """The same dict as VectorRewardEnv.get_state (either engine can resume it)."""
        for conn in self._conns:
            self._send(conn, ("get_state", None))
        envs = [s for shard in self._gather() for s in shard]
        return {
            "obs": self._obs.tolist(),
            **self.tracker.get_state(),
            "envs": envs,
        }

    def set_state(self, state: dict) -> None:
        if len(state["envs"]) != self.num_envs:
            raise ValueError(f"state holds {len(state['envs'])} copies, not {self.num_envs}")
        self._obs[:] = np.asarray(state["obs"], dtype=np.float32)
        self.tracker.set_state(state)
        for conn, (lo, hi) in zip(self._conns, self.shards, strict=True):
            self._send(conn, ("set_state", state["envs"][lo:hi]))
        self._gather()

    def close(self) -> None:
        """Stop the workers (idempotent); a worker that does not exit in time is killed."""
        if self._closed:
            return
        self._closed = True
        finalizer = getattr(self, "_finalizer", None)
        if finalizer is not None:
            finalizer()
        else:
            _shutdown(self._conns, self._procs)

    def __enter__(self) -> ShardedVectorEnv:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- the pipe ----------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the environment workers are closed")

    def _send(self, conn, message: tuple) -> None:
        self._check_open()
        conn.send_bytes(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL))

    def _gather(self) -> list:
        """Every worker's reply to the last command; the first failure is raised after
        all replies are read, so the pipes stay in step for the next command."""
        results, errors = [], []
        for conn in self._conns:
            try:
                reply = conn.recv_bytes()
            except (EOFError, OSError):
                errors.append("an environment worker died")
                results.append(None)
                continue
            if reply[:1] == _OK:
                results.append(pickle.loads(reply[1:]) if len(reply) > 1 else None)
            else:
                errors.append(f"an environment worker failed:\n{reply[1:].decode()}")
                results.append(None)
        if errors:
            raise RuntimeError(errors[0])
        return results


def _shutdown(conns, procs) -> None:
    for conn in conns:
        with contextlib.suppress(OSError, ValueError):  # already gone
            conn.send_bytes(pickle.dumps(("close", None)))
    for proc in procs:
        proc.join(CLOSE_TIMEOUT_S)
        if proc.is_alive():
            proc.kill()
            proc.join()
    for conn in conns:
        conn.close()


# --- the worker ------------------------------------------------------------------------


def _worker(conn, parent_end, preset: EnvPreset, lo: int, hi: int, buf, layout: _Layout):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.setpgrp()  # out of the terminal's process group: signals go to the parent only
    parent_end.close()
    parent = os.getppid()
    try:
        envs = [make_single_env(preset) for _ in range(hi - lo)]
        shard = _Shard(envs, preset, lo, hi, buf, layout)
    except BaseException:
        conn.send_bytes(_ERR + traceback.format_exc().encode())
        return
    conn.send_bytes(_OK)
    try:
        while True:
            if not conn.poll(PARENT_POLL_S):
                if os.getppid() != parent:
                    break  # the parent died without closing us
                continue
            try:
                message = conn.recv_bytes()
            except (EOFError, OSError):
                break
            try:
                if message[:1] == _STEP:
                    shard.step(np.dtype(message[1:].decode()))
                    conn.send_bytes(_OK)
                    continue
                command, arg = pickle.loads(message)
                if command == "close":
                    break
                result = getattr(shard, command)(arg)
                conn.send_bytes(_OK if result is None else _OK + pickle.dumps(result))
            except Exception:
                conn.send_bytes(_ERR + traceback.format_exc().encode())
    finally:
        for env in envs:
            env.close()
        conn.close()


class _Shard:
    """Copies lo..hi-1, stepped as VectorRewardEnv steps them, into the shared block."""

    def __init__(self, envs, preset: EnvPreset, lo: int, hi: int, buf, layout: _Layout):
        self.envs, self.preset, self.lo, self.hi = envs, preset, lo, hi
        self.buf, self.layout = buf, layout
        self.v = {name: a[lo:hi] for name, a in layout.views(buf).items()}
        self.mo = preset.source == "mo-gymnasium"

    def reset(self, seed: int | None) -> None:
        for j, env in enumerate(self.envs):
            obs, _ = env.reset(seed=None if seed is None else seed + j)
            self.v["obs"][j] = np.ravel(obs)

    def step(self, dtype: np.dtype) -> None:
        # A private copy, as the sync engine hands each env its own row of a fresh array.
        actions = self.layout.action_view(self.buf, dtype)[self.lo : self.hi].copy()
        v = self.v
        for j, env in enumerate(self.envs):
            obs, r, term, trunc, info = env.step(actions[j])
            v["rewards"][j] = reward_vector(self.preset, r, info)
            v["scalar"][j] = float(np.sum(r)) if self.mo else float(r)
            v["terminated"][j], v["truncated"][j] = bool(term), bool(trunc)
            v["final_obs"][j] = np.ravel(obs)
            if term or trunc:
                obs, _ = env.reset()
            v["obs"][j] = np.ravel(obs)

    def get_state(self, _) -> list[dict]:
        return [_single_env_state(env) for env in self.envs]

    def set_state(self, states: list[dict]) -> None:
        for env, s in zip(self.envs, states, strict=True):
            _set_single_env_state(env, s)
