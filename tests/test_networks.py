"""ActorCritic: shapes, the Gaussian it claims to be, and critic independence."""

from __future__ import annotations

import math

import pytest
import torch

from v2f_cli.learn.networks import ActorCritic


@pytest.mark.parametrize("critic", ["heads", "separate"])
def test_shapes(critic):
    torch.manual_seed(0)
    m = ActorCritic(5, 3, 4, hidden=(16, 8), critic=critic)
    obs = torch.randn(7, 5)
    assert m.value(obs).shape == (7, 4)
    assert m.act(obs).shape == (7, 3)
    torch.manual_seed(1)
    action = m.act(obs)
    torch.manual_seed(1)
    assert torch.equal(action, m.dist(obs).sample()), "act draws what the Normal would"
    assert not action.requires_grad
    lp, ent, v = m.evaluate(obs, action)
    assert (lp.shape, ent.shape, v.shape) == ((7,), (7,), (7, 4))
    torch.testing.assert_close(lp, m.dist(obs).log_prob(action).sum(-1))
    torch.testing.assert_close(v, m.value(obs))
    assert lp.requires_grad and v.requires_grad


def test_gaussian_logprob_entropy_and_deterministic_action():
    torch.manual_seed(0)
    log_std = -0.5
    m = ActorCritic(4, 2, 1, log_std_init=log_std)
    obs = torch.randn(6, 4)
    mean = m.act(obs, deterministic=True)
    torch.testing.assert_close(mean, m.dist(obs).mean)
    a = torch.randn(6, 2)
    lp, ent, _ = m.evaluate(obs, a)
    # Diagonal Gaussian, summed over the 2 action dimensions.
    std = math.exp(log_std)
    half_log_2pi = 0.5 * math.log(2 * math.pi)
    expected_lp = (-((a - mean) ** 2) / (2 * std**2) - log_std - half_log_2pi).sum(-1)
    torch.testing.assert_close(lp, expected_lp)
    torch.testing.assert_close(ent, torch.full((6,), 2 * (0.5 + half_log_2pi + log_std)))


def test_initial_policy_mean_is_small():
    # Gain 0.01 on the mean head: the first policy is close to N(0, std).
    torch.manual_seed(0)
    m = ActorCritic(10, 4, 2)
    assert m.act(torch.randn(100, 10), deterministic=True).abs().max().item() < 0.1


def test_separate_critics_share_nothing():
    torch.manual_seed(0)
    m = ActorCritic(5, 2, 3, critic="separate")
    m.value(torch.randn(8, 5))[:, 1].sum().backward()
    for w in m.critic.weights:
        assert w.grad[1].abs().sum() > 0
        assert w.grad[0].abs().sum() == 0 and w.grad[2].abs().sum() == 0
    assert all(p.grad is None for p in m.actor_parameters())


def test_separate_critics_match_plain_mlps():
    # The batched layers compute what I ordinary tanh MLPs would.
    torch.manual_seed(0)
    m = ActorCritic(5, 2, 3, hidden=(8, 8), critic="separate")
    x = torch.randn(4, 5)
    for j in range(3):
        h = x
        for k, (w, b) in enumerate(zip(m.critic.weights, m.critic.biases, strict=True)):
            h = h @ w[j] + b[j]
            if k < 2:
                h = torch.tanh(h)
        torch.testing.assert_close(m.value(x)[:, j], h[:, 0])


def test_parameter_groups_partition_the_model():
    for critic in ("heads", "separate"):
        m = ActorCritic(3, 2, 2, critic=critic)
        ids = {id(p) for p in m.actor_parameters()} | {id(p) for p in m.critic_parameters()}
        assert ids == {id(p) for p in m.parameters()}
        assert not {id(p) for p in m.actor_parameters()} & {id(p) for p in m.critic_parameters()}


def test_bad_arguments():
    with pytest.raises(ValueError, match="critic"):
        ActorCritic(3, 2, 2, critic="shared")
    with pytest.raises(ValueError, match="positive"):
        ActorCritic(3, 2, 0)


@pytest.mark.parametrize("hidden", [(64, 64), (16,), ()])
def test_the_rollouts_mean_function_is_action_mean_to_the_bit(hidden):
    torch.manual_seed(0)
    model = ActorCritic(11, 3, 2, hidden=hidden)
    obs = torch.randn(8, 11)
    with torch.no_grad():
        assert torch.equal(model.mean_function()(obs), model.action_mean(obs))


@pytest.mark.parametrize("log_std", [0.0, -1.0])
def test_config_log_std_init_reaches_the_actor_and_its_snapshots(tmp_path, log_std):
    from learner_helpers import TINY, train

    from v2f_cli.learn.model_spec import build_network, network_spec
    from v2f_cli.learn.snapshots import load_snapshot

    folder, trainer, _ = train(TINY | {"log_std_init": log_std, "steps": 256}, tmp_path)
    cfg = trainer.cfg
    fresh = build_network(network_spec(cfg, 2, 2, 2), cfg.log_std_init)
    assert torch.equal(fresh.actor_log_std, torch.full((2,), log_std))
    # Training moved the log std from where it started; the snapshot holds the moved one.
    trained = trainer.model.actor_log_std.detach()
    assert not torch.equal(trained, torch.full_like(trained, log_std))
    assert (trained - log_std).abs().max() < 0.1
    snapshot = load_snapshot(folder.policies / "final.pt")
    assert torch.equal(snapshot.model.actor_log_std.detach(), trained)
