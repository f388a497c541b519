"""The envpool-async engine: the same trajectories as the lockstep envpool engine for
the same policy, reproducible seeded rollouts whatever order the copies come back in,
and no stall when fewer copies than a batch are left in flight."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from v2f_cli.envs.presets import EnvPreset, get_preset
from v2f_cli.errors import UserError
from v2f_cli.learn.networks import ActorCritic
from v2f_cli.learn.normalize import ObsNormalizer
from v2f_cli.learn.rollout import RolloutCollector

pytest.importorskip("envpool", reason="the envpool engine needs the 'fast' extra")

from v2f_cli.envs.pooled import EnvPoolVectorEnv, PipelinedEnvPool  # noqa: E402

FIELDS = ("obs", "actions", "rewards", "terminated", "done", "values", "next_values", "logprobs")


def short_ant(limit: int) -> EnvPreset:
    """Ant with a short time limit, so a rollout holds truncations as well as falls."""
    preset = get_preset("ant")
    return preset.model_copy(update={"kwargs": preset.kwargs | {"max_episode_steps": limit}})


def sharp_policy(log_std: float) -> ActorCritic:
    """A policy whose large weights make the copies fall often (many resets), and whose
    noise is negligible at ``log_std = -30`` (the action is its mean, to float32)."""
    torch.manual_seed(1)
    model = ActorCritic(27, 8, 4)
    with torch.no_grad():
        model.actor_log_std.fill_(log_std)
        for layer in model.actor_mean:
            if isinstance(layer, torch.nn.Linear):
                layer.weight.mul_(100)
    return model


def frozen_normalizer() -> ObsNormalizer:
    norm = ObsNormalizer(27)
    norm.rms.update(np.random.default_rng(0).normal(size=(100, 27)))
    norm.freeze()
    return norm


def rollouts(env, model, norm, count: int, steps: int = 120, seed: int = 3):
    collector = RolloutCollector(env, norm, steps)
    collector.start(seed)
    out = []
    for _ in range(count):
        b = collector.collect(model, np.ones(4))
        out.append(
            {k: getattr(b, k).clone() for k in FIELDS}
            | {"episodes": [(e.env_index, e.length, e.scalar_return) for e in b.episodes]}
        )
    return out, collector


def assert_same(a: list[dict], b: list[dict]) -> None:
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        for key in FIELDS:
            assert torch.equal(x[key], y[key]), (i, key)
        assert x["episodes"] == y["episodes"], i


def test_same_policy_same_trajectories_as_the_lockstep_engine():
    """Copies come back in whatever order EnvPool's threads finish them; with the
    observation statistics frozen and no noise, every stored number still equals the
    lockstep engine's, through falls, time-limit truncations and their bootstraps."""
    preset = short_ant(50)
    model = sharp_policy(-30.0)
    lockstep, _ = rollouts(EnvPoolVectorEnv(preset, 8, 2), model, frozen_normalizer(), 3)
    piped, _ = rollouts(PipelinedEnvPool(preset, 8, 2), model, frozen_normalizer(), 3)
    assert_same(lockstep, piped)
    episodes = [e for r in piped for e in r["episodes"]]
    assert len({length for _, length, _ in episodes}) > 1  # falls and the time limit
    assert any(length == 50 for _, length, _ in episodes)
    assert any((r["done"] & ~r["terminated"]).any() for r in piped)  # truncations


def test_the_collector_steps_through_the_pipeline_the_engine_hands_out(monkeypatch):
    """The rollout learns how to step from the VectorEnv protocol: the pipelined
    engine hands out its pipeline, which the collector drives instead of ``step``;
    the lockstep engine hands out none."""
    preset = short_ant(50)
    assert EnvPoolVectorEnv(preset, 2, 1).pipeline() is None
    env = PipelinedEnvPool(preset, 4, 2)
    assert env.pipeline() is env
    received = []
    receive = env.receive

    def counted():
        received.append(1)
        return receive()

    def no_step(actions):
        raise AssertionError("the pipelined rollout stepped every copy together")

    collector = RolloutCollector(env, None, 10)
    collector.start(0)
    monkeypatch.setattr(env, "receive", counted)
    monkeypatch.setattr(env, "step", no_step)
    collector.collect(sharp_policy(0.0), np.ones(4))
    assert len(received) >= 10 * 4 // env.batch


@pytest.mark.parametrize("batch", [1, 3, 5, 7])
def test_the_batch_size_changes_no_number(batch):
    """How many copies a batch returns decides only when Python acts, never what it
    computes: noise per (step, copy), the statistics of the rollout's start and the
    actor on all rows make every batch size store the default's numbers."""
    preset = short_ant(40)
    runs = []
    for size in (None, batch):
        torch.manual_seed(7)
        norm = ObsNormalizer(27)
        env = PipelinedEnvPool(preset, 8, 2, batch=size)
        out, _ = rollouts(env, sharp_policy(0.0), norm, 2)
        runs.append((out, norm.rms.mean.copy()))
    assert env.batch == batch
    assert_same(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_a_batch_that_leaves_no_copy_in_flight_is_refused():
    with pytest.raises(ValueError, match="leaves none in flight"):
        PipelinedEnvPool(short_ant(40), 4, 2, batch=4)


def test_a_seed_fixes_a_noisy_rollout_with_running_statistics():
    """Noise is drawn per (step, copy) and the statistics move only between rollouts,
    so arrival order cannot change a seeded rollout."""
    preset = short_ant(40)
    runs = []
    for _ in range(2):
        torch.manual_seed(7)
        out, collector = rollouts(PipelinedEnvPool(preset, 6, 2), sharp_policy(0.0), None, 2)
        runs.append(out)
    assert_same(*runs)
    norms = []
    for _ in range(2):
        torch.manual_seed(7)
        norm = ObsNormalizer(27)
        out, collector = rollouts(PipelinedEnvPool(preset, 6, 2), sharp_policy(0.0), norm, 2)
        norms.append((out, norm.rms.mean.copy(), norm.rms.count))
    assert_same(norms[0][0], norms[1][0])
    np.testing.assert_array_equal(norms[0][1], norms[1][1])
    # every observation an action was taken at entered the statistics once
    assert norms[0][2] == 2 * 120 * 6


@pytest.mark.parametrize("num_envs", [2, 3, 5])
def test_odd_and_small_copy_counts_finish_their_rollouts(num_envs):
    """Near a rollout's end fewer copies than a batch are in flight; spare copies fill
    the batch, so the pool never waits for results that cannot come."""
    env = PipelinedEnvPool(short_ant(7), num_envs, 2)
    out, collector = rollouts(env, sharp_policy(0.0), ObsNormalizer(27), 2, steps=25)
    assert all(r["done"].any() for r in out)
    assert not env.busy() and env.in_flight == env._spare_busy.sum() < env.batch
    assert env.steps == 50


def test_step_matches_the_lockstep_engine_for_the_same_actions():
    preset = short_ant(5)
    a, b = EnvPoolVectorEnv(preset, 4, 2), PipelinedEnvPool(preset, 4, 2)
    np.testing.assert_array_equal(a.reset(seed=0), b.reset(seed=0))
    rng = np.random.default_rng(0)
    for _ in range(12):
        action = rng.uniform(-1, 1, (4, 8)).astype(np.float32)
        x, y = a.step(action), b.step(action)
        for key in ("obs", "rewards", "scalar_rewards", "terminated", "truncated", "final_obs"):
            np.testing.assert_array_equal(getattr(x, key), getattr(y, key), err_msg=key)
        assert [(e.env_index, e.length) for e in x.episodes] == [
            (e.env_index, e.length) for e in y.episodes
        ]


def test_one_copy_is_refused_in_one_line():
    from v2f_cli.envs.engine import resolve_engine

    with pytest.raises(UserError, match="needs --num-envs 2 or more"):
        resolve_engine("envpool-async", get_preset("ant"), num_envs=1)
    assert resolve_engine("envpool-async", get_preset("ant"), num_envs=2) == "envpool-async"


@pytest.mark.slow
def test_a_pipelined_run_is_reproducible_and_records_its_engine(tmp_path):
    from learner_helpers import log_without_timing, train

    tiny = {
        "env": "ant",
        "steps": 384,  # 6 iterations: a warm start, 4 phases and a refinement
        "num_envs": 4,
        "num_steps": 16,
        "segments_per_phase": 1,
        "checkpoint_every": 1,
        "engine": "envpool-async",
        "ppo": {"num_minibatches": 2, "epochs": 1},
        "value_episodes": 1,  # an untrained Ant stands 1000 steps per replay
        "select_episodes": 1,
    }
    a, trainer, result = train(tiny, tmp_path / "a")
    assert result.status == "finished"
    assert a.load().config["engine"] == "envpool-async"
    assert type(trainer.env).__name__ == "PipelinedEnvPool"
    b, _, _ = train(tiny, tmp_path / "b")
    assert log_without_timing(a.log_path) == log_without_timing(b.log_path)
