"""The subproc engine: the same transitions as the sync engine, exact resume, clean exits."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from learner_helpers import TINY, log_without_timing, train

from v2f_cli.envs.engine import make_vector_env
from v2f_cli.envs.presets import get_preset
from v2f_cli.envs.subproc import ShardedVectorEnv, split_shards
from v2f_cli.envs.vector import VectorRewardEnv
from v2f_cli.learn.session import StopFlag, reopen_run, run_training

FIELDS = ["obs", "rewards", "scalar_rewards", "terminated", "truncated", "final_obs"]


def policy_actions(env, rng: np.random.Generator) -> np.ndarray:
    """float32 actions, clipped to the box, as the rollout hands them to the env."""
    space = env.single_action_space
    a = rng.normal(0.0, 1.0, size=(env.num_envs, *space.shape)).astype(np.float32)
    return np.clip(a, space.low, space.high)


def episodes_of(res) -> list[tuple]:
    return [
        (e.env_index, e.returns.tolist(), e.scalar_return, e.length, e.terminated)
        for e in res.episodes
    ]


def assert_same_steps(a, b, steps: int, rng_seed: int = 0) -> int:
    """Step both with the same actions; every array equal bit for bit. Returns #episodes."""
    rng = np.random.default_rng(rng_seed)
    seen = 0
    for t in range(steps):
        actions = policy_actions(a, rng)
        ra, rb = a.step(actions), b.step(actions)
        for f in FIELDS:
            x, y = getattr(ra, f), getattr(rb, f)
            assert x.dtype == y.dtype and x.shape == y.shape, (t, f)
            assert np.array_equal(x, y), f"step {t}: {f} differs"
        assert episodes_of(ra) == episodes_of(rb), t
        seen += len(ra.episodes)
    return seen


def alive(pid: int) -> bool:
    """True while the process exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_shards_cover_every_copy_once():
    assert split_shards(8, 2) == [(0, 4), (4, 8)]
    assert split_shards(5, 3) == [(0, 2), (2, 4), (4, 5)]
    assert split_shards(2, 4) == [(0, 1), (1, 2)]


def test_toy_transitions_match_sync():
    preset = get_preset("toy")
    a, b = VectorRewardEnv(preset, 5), ShardedVectorEnv(preset, 5, workers=2)
    try:
        np.testing.assert_array_equal(a.reset(seed=7), b.reset(seed=7))
        assert a.single_action_space == b.single_action_space
        seen = assert_same_steps(a, b, 4 * preset.kwargs["horizon"])
        assert seen == 4 * 5
        assert a.get_state() == b.get_state()
    finally:
        b.close()


def test_ant_transitions_match_sync():
    preset = get_preset("ant")
    a, b = VectorRewardEnv(preset, 4), ShardedVectorEnv(preset, 4, workers=3)
    try:
        np.testing.assert_array_equal(a.reset(seed=3), b.reset(seed=3))
        seen = assert_same_steps(a, b, 200)
        assert seen > 0, "random Ant falls over within 200 steps: resets are exercised"
        assert a.get_state() == b.get_state()
    finally:
        b.close()


@pytest.mark.parametrize("name", ["toy", "ant"])
def test_state_round_trip_through_workers(name):
    preset = get_preset(name)
    src = ShardedVectorEnv(preset, 3, workers=2)
    dst = ShardedVectorEnv(preset, 3, workers=2)
    sync = VectorRewardEnv(preset, 3)
    try:
        src.reset(seed=11)
        rng = np.random.default_rng(1)
        for _ in range(37):
            src.step(policy_actions(src, rng))
        state = src.get_state()
        dst.set_state(state)  # fresh workers, never reset: as on resume
        sync.set_state(state)  # and the sync engine reads the same state
        np.testing.assert_array_equal(dst._obs, src._obs)
        assert_same_steps(src, dst, 60, rng_seed=2)
        sync.set_state(dst.get_state())
        assert_same_steps(dst, sync, 60, rng_seed=3)
    finally:
        src.close()
        dst.close()


def test_worker_error_is_raised_in_the_parent_and_the_env_survives():
    env = ShardedVectorEnv(get_preset("toy"), 2, workers=2)
    try:
        env.reset(seed=0)
        state = env.get_state()
        bad = state | {"envs": [{}, {}]}
        with pytest.raises(RuntimeError, match="worker failed"):
            env.set_state(bad)
        env.set_state(state)
        env.step(np.zeros((2, 2), dtype=np.float32))
    finally:
        env.close()


def test_close_leaves_no_process():
    env = make_vector_env(get_preset("toy"), 4, "subproc", 2)
    pids = env.pids
    assert len(pids) == 2 and all(alive(p) for p in pids)
    env.reset(seed=0)
    env.close()
    env.close()  # idempotent
    assert not any(alive(p) for p in pids)
    with pytest.raises(RuntimeError, match="closed"):
        env.step(np.zeros((4, 2), dtype=np.float32))


def test_workers_ignore_sigint_and_sit_outside_the_terminal_group():
    env = ShardedVectorEnv(get_preset("toy"), 2, workers=2)
    try:
        env.reset(seed=0)
        for pid in env.pids:
            assert os.getpgid(pid) != os.getpgrp()
            os.kill(pid, signal.SIGINT)
        time.sleep(0.2)
        assert all(alive(p) for p in env.pids)
        env.step(np.zeros((2, 2), dtype=np.float32))
    finally:
        env.close()


def test_workers_exit_when_the_parent_dies():
    script = textwrap.dedent(
        """
        import os, signal
        from v2f_cli.envs.presets import get_preset
        from v2f_cli.envs.subproc import ShardedVectorEnv
        env = ShardedVectorEnv(get_preset("toy"), 2, workers=2)
        env.reset(seed=0)
        print(" ".join(str(p) for p in env.pids), flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == -signal.SIGKILL, out.stderr
    pids = [int(p) for p in out.stdout.split()]
    assert len(pids) == 2
    deadline = time.monotonic() + 5.0
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(p) for p in pids)


def test_learner_is_deterministic_and_engine_independent(tmp_path):
    sub = TINY | {"engine": "subproc", "engine_workers": 2}
    a, trainer, result = train(sub, tmp_path / "a")
    assert result.status == "finished"
    assert not any(alive(p) for p in trainer.env.pids), "the run closes its workers"
    b, _, _ = train(sub, tmp_path / "b")
    s, _, _ = train(TINY, tmp_path / "sync")
    log_a = log_without_timing(a.log_path)
    assert len(log_a) > 50
    assert log_a == log_without_timing(b.log_path)
    assert log_a == log_without_timing(s.log_path)


def test_resume_through_the_subproc_engine_continues_exactly(tmp_path):
    sub = TINY | {"engine": "subproc", "engine_workers": 2}
    whole, _, _ = train(TINY, tmp_path / "whole")  # the sync engine, uninterrupted
    cut, _, result = train(sub, tmp_path / "cut", stop_after=3)
    assert result.status == "interrupted"
    trainer = reopen_run(cut)
    assert trainer.iteration == 3
    result = run_training(cut, trainer, None, StopFlag(), resumed=True)
    assert result.status == "finished"
    assert log_without_timing(cut.log_path) == log_without_timing(whole.log_path)
