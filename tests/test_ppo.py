"""The PPO update on tiny synthetic batches."""

from __future__ import annotations

import copy
import math

import pydantic
import pytest
import torch

from v2f_cli.config import PPOConfig
from v2f_cli.learn.networks import ActorCritic
from v2f_cli.learn.ppo import (
    NonFiniteError,
    RolloutBatch,
    explained_variance,
    make_optimizer,
    ppo_update,
)

OBS, ACT, N_OBJ, B = 3, 2, 2, 64


def make_model(seed=0, critic="heads"):
    torch.manual_seed(seed)
    return ActorCritic(OBS, ACT, N_OBJ, hidden=(16, 16), critic=critic)


def make_batch(model, seed=0):
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(B, OBS, generator=g)
    with torch.no_grad():
        d = model.dist(obs)
        actions = d.mean + d.stddev * torch.randn(B, ACT, generator=g)
        logprobs = d.log_prob(actions).sum(-1)
        values = model.value(obs)
    advantages = torch.randn(B, N_OBJ, generator=g)
    returns = values + advantages
    return RolloutBatch(obs, actions, logprobs, advantages, returns, values)


def update(model, batch, weight, cfg=None, seed=0):
    cfg = cfg or PPOConfig(epochs=2, num_minibatches=4)
    opt = make_optimizer(model, cfg)
    return ppo_update(model, opt, batch, weight, cfg, torch.Generator().manual_seed(seed))


def actor_state(model):
    return [p.detach().clone() for p in model.actor_parameters()]


def e(i):
    return torch.eye(N_OBJ)[i]


def test_update_raises_logprob_of_positive_advantage_actions():
    model = make_model()
    batch = make_batch(model)
    adv = batch.advantages[:, 0]
    cfg = PPOConfig(epochs=4, num_minibatches=2, lr=1e-2, norm_adv=False)

    def surrogate_loss():
        with torch.no_grad():
            logp, _, _ = model.evaluate(batch.obs, batch.actions)
            ratio = (logp - batch.logprobs).exp()
            clipped = ratio.clamp(1 - cfg.clip, 1 + cfg.clip)
            return -torch.min(ratio * adv, clipped * adv).mean().item(), logp

    loss_before, logp_before = surrogate_loss()
    result = update(model, batch, e(0), cfg)
    stats = result.stats.model_dump()
    loss_after, logp_after = surrogate_loss()
    assert loss_after < loss_before
    change = logp_after - logp_before
    assert change[adv > 0].mean() > 0 > change[adv < 0].mean()
    for key in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"):
        assert isinstance(stats[key], float) and math.isfinite(stats[key])
    assert len(stats["value_loss_per_objective"]) == N_OBJ
    assert stats["value_loss"] == pytest.approx(sum(stats["value_loss_per_objective"]))
    assert stats["approx_kl"] >= 0 and 0 <= stats["clip_fraction"] <= 1
    assert result.minibatches == 8 and not result.early_stopped


def test_critics_move_towards_their_own_returns():
    model = make_model(critic="separate")
    batch = make_batch(model)
    # Each objective's returns a different smooth function of the observation.
    batch.returns = torch.stack([2.0 * batch.obs[:, 0], 1.0 - batch.obs[:, 1]], dim=1)
    cfg = PPOConfig(epochs=50, num_minibatches=2, lr=3e-3)

    def mse():
        with torch.no_grad():
            return ((model.value(batch.obs) - batch.returns) ** 2).mean(0)

    before = mse()
    update(model, batch, e(0), cfg)
    assert (mse() < 0.2 * before).all()


@pytest.mark.parametrize("critic", ["heads", "separate"])
def test_weight_e1_ignores_objective_two(critic):
    model_a = make_model(critic=critic)
    model_b = copy.deepcopy(model_a)
    batch_a = make_batch(model_a)
    batch_b = copy.deepcopy(batch_a)
    batch_b.advantages[:, 1] = 100.0 * torch.randn(B)
    update(model_a, batch_a, e(0))
    update(model_b, batch_b, e(0))
    for pa, pb in zip(actor_state(model_a), actor_state(model_b), strict=True):
        assert torch.equal(pa, pb)
    # The test can fail: under a mixed weight objective 2 does move the actor.
    model_c, model_d = make_model(critic=critic), make_model(critic=critic)
    w = torch.tensor([0.5, 0.5])
    update(model_c, batch_a, w)
    update(model_d, batch_b, w)
    assert not all(
        torch.equal(pc, pd)
        for pc, pd in zip(actor_state(model_c), actor_state(model_d), strict=True)
    )


def test_same_generator_seed_same_update():
    batch = make_batch(make_model())
    w = torch.tensor([0.3, 0.7])
    runs = []
    for seed in (5, 5, 6):
        model = make_model()
        stats = update(model, batch, w, seed=seed)
        runs.append(([p.detach().clone() for p in model.parameters()], stats))
    (p5, s5), (p5b, s5b), (p6, _) = runs
    assert all(torch.equal(a, b) for a, b in zip(p5, p5b, strict=True))
    assert s5 == s5b
    assert not all(torch.equal(a, b) for a, b in zip(p5, p6, strict=True))


@pytest.mark.parametrize("field", ["advantages", "returns", "logprobs"])
def test_non_finite_batch_raises_before_touching_the_model(field):
    model = make_model()
    batch = make_batch(model)
    getattr(batch, field)[3] = float("nan")
    before = [p.detach().clone() for p in model.parameters()]
    with pytest.raises(NonFiniteError, match=f"batch.{field}") as err:
        update(model, batch, e(0))
    assert err.value.what == f"batch.{field}"
    assert all(torch.equal(a, b) for a, b in zip(before, model.parameters(), strict=True))


def test_non_finite_parameter_is_caught_before_the_step():
    model = make_model()
    batch = make_batch(model)
    with torch.no_grad():
        model.actor_log_std[0] = float("inf")
    with pytest.raises(NonFiniteError, match="not finite"):
        update(model, batch, e(0))
    # No optimizer step ran: the critics were left as they were.
    fresh = make_model()
    for a, b in zip(model.critic_parameters(), fresh.critic_parameters(), strict=True):
        assert torch.equal(a, b)


def test_explained_variance():
    model = make_model()
    batch = make_batch(model)
    batch.values = batch.returns.clone()
    stats = update(model, batch, e(1)).stats
    assert stats.explained_variance == pytest.approx([1.0, 1.0])
    target = torch.tensor([[1.0, 2.0], [3.0, 2.0]])
    # Residuals [-2, 2] have variance 4 against the target's 1: EV = 1 - 4.
    # A constant prediction explains nothing (0); a constant target gives NaN.
    ev = explained_variance(torch.tensor([[3.0, 0.0], [1.0, 0.0]]), target)
    assert ev[0] == pytest.approx(-3.0) and math.isnan(ev[1])
    assert explained_variance(torch.full_like(target, 2.0), target)[0] == pytest.approx(0.0)


def test_target_kl_stops_early_and_options_run():
    model = make_model()
    batch = make_batch(model)
    cfg = PPOConfig(epochs=10, num_minibatches=4, lr=1e-2, target_kl=1e-6)
    result = update(model, batch, e(0), cfg)
    assert result.early_stopped and 1 <= result.minibatches < 40
    cfg = PPOConfig(
        epochs=2, num_minibatches=3, clip_vloss=True, grad_clip="separate", ent_coef=0.01
    )
    result = update(make_model(critic="separate"), batch, e(1), cfg)
    assert result.minibatches == 6 and math.isfinite(result.stats.value_loss)
    # More minibatches than samples: every sample still forms one.
    tiny = RolloutBatch(*(getattr(batch, f)[:3] for f in RolloutBatch.__dataclass_fields__))
    assert update(make_model(), tiny, e(0), PPOConfig(epochs=1)).minibatches == 3


def test_bad_weight_and_config():
    model = make_model()
    batch = make_batch(model)
    with pytest.raises(ValueError, match="simplex"):
        update(model, batch, torch.tensor([0.7, 0.7]))
    with pytest.raises(ValueError, match="weight"):
        update(model, batch, torch.ones(3) / 3)
    with pytest.raises(pydantic.ValidationError, match="clip"):
        PPOConfig(clip=-0.1)
    with pytest.raises(pydantic.ValidationError):
        PPOConfig(minibatch=3)
    cfg = PPOConfig()
    assert (cfg.clip, cfg.lr, cfg.epochs, cfg.num_minibatches) == (0.2, 3e-4, 10, 8)
    assert all(f.description for f in PPOConfig.model_fields.values())
