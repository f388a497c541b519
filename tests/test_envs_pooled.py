"""The envpool engine: Gymnasium's dynamics and rewards, same-step resets, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from v2f_cli.envs.presets import EnvPreset, all_presets, get_preset
from v2f_cli.envs.vector import VectorRewardEnv

pytest.importorskip("envpool", reason="the envpool engine needs the 'fast' extra")

from v2f_cli.envs.pooled import EnvPoolVectorEnv  # noqa: E402

POOLED = sorted(name for name, p in all_presets().items() if p.envpool is not None)


def noiseless(preset: EnvPreset, **extra) -> EnvPreset:
    """The preset with reset noise off in both simulators, so both start in one state."""
    data = preset.model_dump()
    data["kwargs"] = data["kwargs"] | {"reset_noise_scale": 0.0} | extra
    data["envpool"]["kwargs"] = data["envpool"]["kwargs"] | {"reset_noise_scale": 0.0}
    return EnvPreset.model_validate(data)


def test_ant_is_pooled():
    assert "ant" in POOLED


@pytest.mark.parametrize("name", POOLED)
def test_same_actions_give_gymnasiums_observations_and_reward_components(name):
    """Step for step against Gymnasium (the same MuJoCo version, so to float rounding).

    Random actions make these tasks chaotic: any difference in the model, the
    integrator or the order of the reward terms would grow to order one within
    a few dozen steps, so 300 matching steps pin the dynamics down.
    """
    preset = noiseless(get_preset(name))
    pooled, reference = EnvPoolVectorEnv(preset, 1, threads=1), VectorRewardEnv(preset, 1)
    np.testing.assert_allclose(pooled.reset(seed=0), reference.reset(seed=0), atol=1e-6)
    assert pooled.single_observation_space.shape == reference.single_observation_space.shape
    rng = np.random.default_rng(0)
    space = reference.single_action_space
    for _ in range(300):
        action = rng.uniform(space.low, space.high, size=(1, *space.shape)).astype(space.dtype)
        a, b = pooled.step(action), reference.step(action)
        np.testing.assert_allclose(a.final_obs, b.final_obs, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(a.rewards, b.rewards, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(a.scalar_rewards, b.scalar_rewards, rtol=1e-5, atol=1e-5)
        assert (a.terminated, a.truncated) == (b.terminated, b.truncated)
        if b.terminated[0] or b.truncated[0]:
            # after a done both restart from the same noiseless state
            np.testing.assert_allclose(a.obs, b.obs, atol=1e-6)


def test_finished_copies_reset_in_the_same_step_without_a_dummy_transition():
    preset = get_preset("ant").model_copy(
        update={"kwargs": {"include_cfrc_ext_in_observation": False, "max_episode_steps": 5}}
    )
    env = EnvPoolVectorEnv(preset, 3, threads=2)
    env.reset(seed=0)
    zero = np.zeros((3, 8), np.float32)
    lengths = []
    for t in range(12):
        res = env.step(zero)
        # survive reward is 1 on every real step: a dummy transition would give 0
        assert np.all(res.rewards[:, 2] == 1.0), t
        if res.truncated.any():
            assert res.truncated.all() and not res.terminated.any()
            assert not np.allclose(res.obs, res.final_obs)
        lengths += [e.length for e in res.episodes]
    assert lengths == [5] * 6


def test_failing_on_the_last_allowed_step_is_terminated_and_truncated_as_in_gymnasium():
    """A noiseless Humanoid with zero actions falls on step 40; let the limit be 40."""
    preset = noiseless(get_preset("humanoid"), max_episode_steps=40)
    pooled, reference = EnvPoolVectorEnv(preset, 1, threads=1), VectorRewardEnv(preset, 1)
    pooled.reset(seed=0), reference.reset(seed=0)
    zero = np.zeros((1, *reference.single_action_space.shape), np.float32)
    for _ in range(40):
        a, b = pooled.step(zero), reference.step(zero)
        assert (a.terminated, a.truncated) == (b.terminated, b.truncated)
    assert b.terminated[0] and b.truncated[0], "the case this test is about"
    assert [e.terminated for e in a.episodes] == [e.terminated for e in b.episodes] == [True]


def test_a_seed_fixes_every_transition_and_copies_differ():
    preset = get_preset("ant")

    def trace(seed):
        env = EnvPoolVectorEnv(preset, 4, threads=2)
        obs = [env.reset(seed=seed)]
        rng = np.random.default_rng(1)
        for _ in range(50):
            obs.append(env.step(rng.uniform(-1, 1, (4, 8)).astype(np.float32)).obs)
        return np.stack(obs)

    a, b, c = trace(3), trace(3), trace(4)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert not np.allclose(a[0, 0], a[0, 1])
    assert np.array_equal(trace(3 + 2**31)[0], a[0]), "seeds wrap into EnvPool's int32"


def test_resume_state_restarts_fresh_seeded_episodes():
    preset = get_preset("ant")
    env = EnvPoolVectorEnv(preset, 2)
    env.reset(seed=0)
    for _ in range(7):
        env.step(np.zeros((2, 8), np.float32))
    state = env.get_state()
    assert state == {"engine": "envpool", "seed": 0, "steps": 7}
    other = EnvPoolVectorEnv(preset, 2)
    other.set_state(state)
    again = EnvPoolVectorEnv(preset, 2)
    again.set_state(state)
    assert np.array_equal(other.observations, again.observations)
    assert other.get_state()["steps"] == 7
    with pytest.raises(ValueError, match="not from the envpool engine"):
        other.set_state({"obs": []})


# --- choosing the engine, and training through it ---------------------------------

ANT_TINY = {
    "env": "ant",
    "steps": 384,
    "num_envs": 4,
    "num_steps": 16,
    "segments_per_phase": 1,
    "checkpoint_every": 1,
    "ppo": {"num_minibatches": 2, "epochs": 1},
    "value_episodes": 1,  # an untrained Ant stands 1000 steps per replay
    "select_episodes": 1,
}


def test_auto_takes_envpool_async_where_a_preset_has_it_and_sync_elsewhere():
    from v2f_cli.envs.engine import resolve_engine
    from v2f_cli.errors import UserError

    assert resolve_engine("auto", get_preset("ant"), num_envs=8) == "envpool-async"
    assert resolve_engine("auto", get_preset("ant"), num_envs=2) == "envpool-async"
    # one copy cannot be split into batches: the lockstep pool
    assert resolve_engine("auto", get_preset("ant"), num_envs=1) == "envpool"
    assert resolve_engine("auto", get_preset("toy"), num_envs=8) == "sync"
    assert resolve_engine("auto", get_preset("toy")) == "sync"
    assert resolve_engine("sync", get_preset("ant")) == "sync"
    with pytest.raises(UserError, match="no EnvPool version"):
        resolve_engine("envpool", get_preset("toy"))


def test_without_envpool_auto_falls_back_and_envpool_says_how_to_install(monkeypatch):
    from v2f_cli.envs import pooled
    from v2f_cli.envs.engine import resolve_engine
    from v2f_cli.errors import UserError

    monkeypatch.setattr(pooled, "envpool_installed", lambda: False)
    assert resolve_engine("auto", get_preset("ant")) == "sync"
    with pytest.raises(UserError, match=r"pip install 'v2f\[fast\]'"):
        resolve_engine("envpool", get_preset("ant"))


def test_envpool_with_other_mujoco_bindings_is_refused_and_auto_avoids_it(monkeypatch):
    from v2f_cli.envs import pooled
    from v2f_cli.envs.engine import resolve_engine
    from v2f_cli.errors import UserError

    assert pooled.envpool_mismatch() is None, "the fast extra installs a checked pair"
    monkeypatch.setattr(pooled, "ENVPOOL_MUJOCO", {k: "9.9.9" for k in pooled.ENVPOOL_MUJOCO})
    assert resolve_engine("auto", get_preset("ant")) == "sync"
    with pytest.raises(UserError, match="dynamics would differ"):
        resolve_engine("envpool", get_preset("ant"))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("engine", "recorded", "env_class"),
    [("auto", "envpool-async", "PipelinedEnvPool"), ("envpool", "envpool", "EnvPoolVectorEnv")],
)
def test_a_pooled_run_is_reproducible_and_resumes_to_the_end(tmp_path, engine, recorded, env_class):
    from learner_helpers import log_without_timing, train

    from v2f_cli.learn.session import StopFlag, reopen_run, run_training

    cfg = ANT_TINY | {"engine": engine}
    a, trainer, result = train(cfg, tmp_path / "a")
    assert result.status == "finished"
    assert a.load().config["engine"] == recorded  # what auto took, not "auto"
    assert type(trainer.env).__name__ == env_class
    b, _, _ = train(cfg, tmp_path / "b")
    log_a = log_without_timing(a.log_path)
    assert log_a == log_without_timing(b.log_path)
    cut, _, result = train(cfg, tmp_path / "cut", stop_after=2)
    assert result.status == "interrupted"
    resumed = reopen_run(cut)
    assert resumed.iteration == 2
    assert run_training(cut, resumed, None, StopFlag(), resumed=True).status == "finished"
    steps = [d["step"] for topic, d in log_without_timing(cut.log_path) if topic == "/train/update"]
    assert steps == [d["step"] for topic, d in log_a if topic == "/train/update"]


def test_the_raw_pool_returns_what_envpools_own_wrappers_return():
    """RawPool skips EnvPool's per-call Python; the arrays must be the same ones."""
    import envpool

    from v2f_cli.envs.pooled import RawPool

    preset = get_preset("ant")
    keys = list(preset.envpool.info_keys or preset.info_keys)

    def make():
        kwargs = dict(preset.envpool.kwargs)
        return envpool.make(preset.envpool.task_id, env_type="gymnasium", num_envs=3,
                            batch_size=3, num_threads=1, seed=7, **kwargs)  # fmt: skip

    wrapped, raw = make(), RawPool(make(), keys)
    obs, info = wrapped.reset()
    raw.reset(np.arange(3))
    first = raw.recv()
    np.testing.assert_array_equal(first.obs, obs)
    np.testing.assert_array_equal(first.env_id, info["env_id"])
    rng = np.random.default_rng(0)
    for _ in range(50):
        action = rng.uniform(-1, 1, size=(3, 8))  # float64: RawPool casts as EnvPool does
        obs, reward, terminated, truncated, info = wrapped.step(action, np.arange(3))
        raw.send(action, np.arange(3))
        got = raw.recv()
        np.testing.assert_array_equal(got.obs, obs)
        np.testing.assert_array_equal(got.reward, reward)
        np.testing.assert_array_equal(got.terminated, terminated)
        np.testing.assert_array_equal(got.env_id, info["env_id"])
        expected = np.stack([np.asarray(info[k], np.float64) for k in keys], 1)
        np.testing.assert_array_equal(got.components, expected)


def test_envpools_workers_yield_to_the_python_thread():
    """Its worker threads run under SCHED_BATCH, so a step sent to them does not
    preempt the thread that sent it; that thread keeps its own policy."""
    import os

    if not hasattr(os, "sched_getscheduler"):
        pytest.skip("thread scheduling policies are Linux's")
    from v2f_cli.envs.pooled import _thread_ids

    before = _thread_ids()
    env = EnvPoolVectorEnv(get_preset("ant"), 2, threads=2)
    workers = _thread_ids() - before
    assert workers, "EnvPool started no threads of its own"
    assert {os.sched_getscheduler(t) for t in workers} == {os.SCHED_BATCH}
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
    env.reset(seed=1)  # a rebuilt pool's workers too
    assert all(os.sched_getscheduler(t) == os.SCHED_BATCH for t in _thread_ids() - before)
    env.close()
