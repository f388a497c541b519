"""The learner end to end on the toy task (and a short Ant run): it learns, it is
deterministic, it resumes exactly, and it records everything."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from learner_helpers import TINY, TOY_SOLVING, log_without_timing, train

from v2f_cli.envs.toy import toy_optimal_value
from v2f_cli.learn import records as rec
from v2f_cli.learn.session import StopFlag, reopen_run, run_training
from v2f_cli.learn.snapshots import load_snapshot
from v2f_cli.registry.mcap_log import read_log


def max_utility_loss(values: np.ndarray, n_objectives: int, horizon: int) -> float:
    """How far S falls short of the closed-form front, over many weights."""
    ws = np.random.default_rng(0).dirichlet(np.ones(n_objectives), 2000)
    ws = np.vstack([ws, np.eye(n_objectives)])
    return max(toy_optimal_value(w, n_objectives, horizon) - (values @ w).max() for w in ws)


@pytest.mark.slow
def test_ppo_ccs_recovers_the_toy_ccs(isolated_runs_dir):
    folder, trainer, result = train(TOY_SOLVING, isolated_runs_dir)
    assert result.status == "finished"
    record = folder.load()
    values = np.array([m.raw for m in record.summary.ccs])
    # Stated tolerance: within 10% of the front's spread (20.48) at every weight.
    loss = max_utility_loss(values, 2, 8)
    assert loss < 2.0, loss
    # The untrained policy is far from it, so the test can fail.
    first = [m.data["returns"] for m in read_log(folder.log_path, [rec.TOPIC_EPISODE])][:32]
    assert max_utility_loss(np.array(first), 2, 8) > 2 * loss + 2.0
    assert len(values) >= 3
    # every CCS member is a replayable snapshot
    for m in record.summary.ccs:
        assert (folder.policies / f"{m.snapshot}.pt").is_file()
    assert record.summary.selected in record.summary.ccs_snapshots


def test_single_objective_ppo_improves_its_objective(isolated_runs_dir):
    settings = TOY_SOLVING | {"algo": "ppo", "objective": "target1", "steps": 8192}
    folder, _, _ = train(settings, isolated_runs_dir)
    returns = np.array([m.data["returns"] for m in read_log(folder.log_path, ["/train/episode"])])
    first, last = returns[:64, 0].mean(), returns[-64:, 0].mean()
    assert last > first + 5.0, (first, last)
    assert folder.load().summary.selected == "final"


def test_same_seed_gives_identical_logs(tmp_path):
    a, _, _ = train(TINY, tmp_path / "a")
    b, _, _ = train(TINY, tmp_path / "b")
    log_a, log_b = log_without_timing(a.log_path), log_without_timing(b.log_path)
    assert len(log_a) > 50
    assert log_a == log_b
    c, _, _ = train(TINY | {"seed": 1}, tmp_path / "c")
    assert log_without_timing(c.log_path) != log_a


def test_resume_continues_exactly(tmp_path):
    whole, _, _ = train(TINY, tmp_path / "whole")
    cut, _, result = train(TINY, tmp_path / "cut", stop_after=5)
    assert result.status == "interrupted"
    assert cut.load().status == "interrupted"
    trainer = reopen_run(cut)
    assert trainer.iteration == 5
    result = run_training(cut, trainer, None, StopFlag(), resumed=True)
    assert result.status == "finished" and cut.load().status == "finished"
    assert log_without_timing(cut.log_path) == log_without_timing(whole.log_path)
    final_a = load_snapshot(whole.policies / "final.pt").model.state_dict()
    final_b = load_snapshot(cut.policies / "final.pt").model.state_dict()
    assert all(torch.equal(final_a[k], final_b[k]) for k in final_a)


@pytest.mark.slow
def test_short_ant_run_writes_every_topic(isolated_runs_dir):
    settings = {"env": "ant", "steps": 6144, "num_envs": 2, "num_steps": 512, "value_episodes": 1}
    settings |= {"segments_per_phase": 1, "ppo": {"epochs": 1, "num_minibatches": 2}}
    folder, _, result = train(settings, isolated_runs_dir)
    assert result.status == "finished"
    topics = {m.topic for m in read_log(folder.log_path)}
    assert {rec.TOPIC_UPDATE, rec.TOPIC_EPISODE, rec.TOPIC_IORM, rec.TOPIC_CCS} <= topics
    for m in read_log(folder.log_path, [rec.TOPIC_IORM]):
        W = np.array(m.data["W"])
        assert W.shape == (4, 4)
        assert np.all(W >= -1e-12) and np.allclose(W.sum(axis=1), 1.0)
        # row i lies in objective i's region: w_ii is its largest entry
        assert np.all(W.argmax(axis=1) == np.arange(4)) or np.allclose(
            W.max(axis=1), W[np.arange(4), np.arange(4)]
        )
    update = next(read_log(folder.log_path, [rec.TOPIC_UPDATE])).data
    assert len(update["explained_variance"]) == 4 and update["steps_per_second"] > 0
    record = folder.load()
    assert record.objective_scales is not None and len(record.objective_scales) == 4
    assert record.config["ppo"]["clip"] == 0.2 and record.totals.steps == 6144


def test_divergence_marks_the_run_failed_and_keeps_the_checkpoint(isolated_runs_dir, monkeypatch):
    from v2f_cli.learn import trainer as trainer_module
    from v2f_cli.learn.ppo import NonFiniteError
    from v2f_cli.learn.session import TrainingFailed

    real = trainer_module.ppo_update
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 4:
            raise NonFiniteError("policy_loss", "injected")
        return real(*args, **kwargs)

    monkeypatch.setattr(trainer_module, "ppo_update", flaky)
    with pytest.raises(TrainingFailed, match="policy_loss is not finite"):
        train(TINY, isolated_runs_dir)
    (folder_path,) = list(isolated_runs_dir.iterdir())
    from v2f_cli.learn.trainer_state import load_trainer_checkpoint
    from v2f_cli.registry.runs import RunFolder

    folder = RunFolder(folder_path)
    record = folder.load()
    assert record.status == "failed" and "not finite" in record.error
    _, state = load_trainer_checkpoint(folder.last_checkpoint)
    assert state.iteration == 3


def test_truncated_steps_bootstrap_from_the_true_final_observation():
    from v2f_cli.envs.presets import EnvPreset, get_preset
    from v2f_cli.envs.vector import VectorRewardEnv
    from v2f_cli.learn.networks import ActorCritic
    from v2f_cli.learn.normalize import ObsNormalizer
    from v2f_cli.learn.rollout import RolloutCollector

    base = get_preset("hopper")
    preset = EnvPreset.model_validate(base.model_dump() | {"kwargs": {"max_episode_steps": 7}})
    env = VectorRewardEnv(preset, 2)
    torch.manual_seed(0)
    model = ActorCritic(env.obs_dim, 3, 3)
    collector = RolloutCollector(env, ObsNormalizer(env.obs_dim), 20)
    collector.start(0)
    finals = []
    original_step = env.step

    def spy(actions):
        res = original_step(actions)
        finals.append(res)
        return res

    env.step = spy
    roll = collector.collect(model, np.ones(3))
    truncated = [(t, i) for t, r in enumerate(finals) for i in np.flatnonzero(r.truncated)]
    assert truncated
    for t, i in truncated:
        assert roll.done[t, i] and not roll.terminated[t, i]
        # next_values there is V(final obs), not V(reset obs) = values[t + 1]
        assert not torch.allclose(roll.next_values[t, i], roll.values[t + 1, i])
    not_done = ~roll.done[:-1]
    assert torch.equal(roll.next_values[:-1][not_done], roll.values[1:][not_done])


def test_rollout_stores_the_policys_own_logprobs_and_values():
    """The batched after-the-fact pass gives what a per-step evaluation would."""
    from v2f_cli.envs.presets import get_preset
    from v2f_cli.envs.vector import VectorRewardEnv
    from v2f_cli.learn.networks import ActorCritic
    from v2f_cli.learn.normalize import ObsNormalizer
    from v2f_cli.learn.rollout import RolloutCollector

    env = VectorRewardEnv(get_preset("toy"), 3)
    torch.manual_seed(1)
    act_dim = env.single_action_space.shape[0]
    model = ActorCritic(env.obs_dim, act_dim, 2, critic="separate")
    collector = RolloutCollector(env, ObsNormalizer(env.obs_dim), 16)
    collector.start(0)
    roll = collector.collect(model, np.ones(2))
    with torch.no_grad():
        for t in range(16):
            logprob, _, value = model.evaluate(roll.obs[t], roll.actions[t])
            assert torch.allclose(roll.logprobs[t], logprob, atol=1e-6)
            assert torch.allclose(roll.values[t], value, atol=1e-6)
    assert roll.logprobs.abs().sum() > 0 and roll.values.abs().sum() > 0


def test_selection_replays_each_member_on_held_out_seeds(isolated_runs_dir):
    from v2f_cli.envs.presets import get_preset
    from v2f_cli.learn.episodes import run_episodes
    from v2f_cli.learn.selection import SELECTION_SEED

    folder, _, _ = train(TINY | {"select_episodes": 3}, isolated_runs_dir)
    summary = folder.load().summary
    members = summary.ccs
    assert summary.selected_by == "eval" and len(members) >= 2
    best = max(members, key=lambda m: m.utility_selection)
    assert summary.selected == best.snapshot
    for m in members:
        policy = load_snapshot(folder.policies / f"{m.snapshot}.pt")
        replay = run_episodes(get_preset("toy"), policy, 3, SELECTION_SEED)
        returns = np.mean([r.returns for r in replay], axis=0)
        assert returns.tolist() == pytest.approx(m.selection_returns)
        assert m.utility == m.utility_selection == pytest.approx(returns.sum())
        assert m.utility_training == pytest.approx(sum(m.raw))
    folder, _, _ = train(TINY | {"select_by": "training"}, isolated_runs_dir / "t")
    summary = folder.load().summary
    best = max(summary.ccs, key=lambda m: m.utility_training)
    assert summary.selected == best.snapshot and best.utility_selection is None
