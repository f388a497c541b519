"""One PPO-Clip update of the actor on scalarized advantages and of I critics.

The actor maximises the clipped surrogate on ``A @ w``, the per-objective GAE
advantages scalarized by the weight w the phase trains under (DESIGN.md,
schedule step 3). Critic i regresses on objective i's lambda-returns.

Loss per minibatch (SB3's convention, no 1/2 on the MSE):

    loss = policy_loss - ent_coef * entropy + vf_coef * sum_i mse_i

The value losses are summed over objectives, not averaged: then each critic
gets the gradient it would get as the only critic of a single-objective PPO
with the same ``vf_coef``, whatever I is (with ``critic="separate"`` the
critics share nothing, so the sum is I independent regressions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from v2f_cli.config import PPOConfig
from v2f_cli.learn.flat_adam import FlatAdam
from v2f_cli.learn.gae import scalarize
from v2f_cli.learn.model_spec import Network
from v2f_cli.learn.records import PPOStats


class NonFiniteError(Exception):
    """A loss, gradient or parameter became NaN or infinite during the update.

    ``what`` names it (for example ``"policy_loss"`` or
    ``"parameter actor_mean.0.weight"``).
    """

    def __init__(self, what: str, detail: str = ""):
        self.what = what
        super().__init__(f"{what} is not finite" + (f" ({detail})" if detail else ""))


@dataclass
class RolloutBatch:
    """A flattened rollout, B = T * N samples, all tensors on the model's device."""

    obs: torch.Tensor  # (B, D)
    actions: torch.Tensor  # (B, A)
    logprobs: torch.Tensor  # (B,) under the policy that collected the rollout
    advantages: torch.Tensor  # (B, I) per-objective GAE advantages
    returns: torch.Tensor  # (B, I) per-objective lambda-returns
    values: torch.Tensor  # (B, I) critic values at collection time

    def __len__(self) -> int:
        return self.obs.shape[0]


def explained_variance(pred: torch.Tensor, target: torch.Tensor) -> list[float]:
    """1 - Var[target - pred] / Var[target] per column of (B, I) tensors.

    1 is a perfect critic, 0 no better than a constant, negative worse. NaN
    where the target has no variance (nothing to explain).
    """
    var_t = target.var(dim=0, unbiased=False)
    var_r = (target - pred).var(dim=0, unbiased=False)
    return [
        float("nan") if vt.item() == 0 else 1.0 - (vr / vt).item()
        for vt, vr in zip(var_t, var_r, strict=True)
    ]


@dataclass(frozen=True)
class PPOUpdate:
    """An update's statistics, and how much of it ran."""

    stats: PPOStats
    minibatches: int  # optimizer steps applied
    early_stopped: bool  # stopped by target_kl


def _check_batch(batch: RolloutBatch, weight: torch.Tensor, n_objectives: int) -> None:
    b = len(batch)
    if b == 0:
        raise ValueError("batch is empty: a PPO update needs at least one sample")
    for name in ("obs", "actions", "logprobs", "advantages", "returns", "values"):
        x = getattr(batch, name)
        if x.shape[0] != b:
            raise ValueError(f"batch.{name} has {x.shape[0]} rows, batch.obs has {b}")
        if not torch.isfinite(x).all():
            raise NonFiniteError(f"batch.{name}")
    for name in ("advantages", "returns", "values"):
        shape = tuple(getattr(batch, name).shape)
        if shape != (b, n_objectives):
            raise ValueError(f"batch.{name} must be ({b}, {n_objectives}), got {shape}")
    if weight.shape != (n_objectives,):
        raise ValueError(f"weight must be ({n_objectives},), got {tuple(weight.shape)}")
    if (weight < 0).any() or not math.isclose(weight.sum().item(), 1.0, abs_tol=1e-5):
        raise ValueError(f"weight must lie on the simplex (w >= 0, sum 1), got {weight.tolist()}")


def _check_finite_params(model: torch.nn.Module) -> None:
    for name, p in model.named_parameters():
        if not torch.isfinite(p).all():
            raise NonFiniteError(f"parameter {name}")


def make_optimizer(model: Network, cfg: PPOConfig) -> torch.optim.Adam:
    """Adam over all of the model's parameters with ``cfg.lr`` and ``cfg.adam_eps``
    (torch's foreach Adam, stepped on flat buffers: :mod:`v2f_cli.learn.flat_adam`)."""
    return FlatAdam(model.parameters(), lr=cfg.lr, eps=cfg.adam_eps)


def ppo_update(
    model: Network,
    optimizer: torch.optim.Optimizer,
    batch: RolloutBatch,
    weight: torch.Tensor,
    cfg: PPOConfig,
    generator: torch.Generator,
) -> PPOUpdate:
    """Run ``cfg.epochs`` passes of minibatch PPO over ``batch`` under weight ``weight``.

    Minibatches are slices of one ``torch.randperm`` per epoch drawn from
    ``generator`` (a CPU generator), so the same seed gives the same update.

    Raises:
        NonFiniteError: the batch, a loss, the gradient norm or a parameter is
            NaN or infinite. Batch, loss and gradient are checked before the
            optimizer step, so the model is left as it was before that step.
        ValueError: shapes disagree or ``weight`` is not on the simplex.

    Returns:
        The :class:`~v2f_cli.learn.records.PPOStats` (means over the minibatches
        that were applied), how many were applied, and whether ``target_kl``
        stopped the update early.
    """
    n_obj = model.n_objectives
    weight = weight.to(device=batch.advantages.device, dtype=batch.advantages.dtype)
    _check_batch(batch, weight, n_obj)
    b = len(batch)
    # Scalarize once for the whole rollout; minibatches index into it.
    adv_w = scalarize(batch.advantages, weight)
    n_mb = min(cfg.num_minibatches, b)

    # policy loss, value loss, entropy, approx KL, clip fraction (summed on the device)
    sums = torch.zeros(5, device=batch.obs.device, dtype=torch.float64)
    vloss_sum = torch.zeros(n_obj, device=batch.obs.device, dtype=torch.float64)
    grad_norm_sum = 0.0
    applied = 0
    early_stopped = False

    columns = (batch.obs, batch.actions, batch.logprobs, adv_w, batch.returns, batch.values)
    bounds = [len(part) for part in torch.arange(b).tensor_split(n_mb)]  # minibatch sizes
    for _ in range(cfg.epochs):
        perm = torch.randperm(b, generator=generator).to(batch.obs.device)
        # One gather per column and epoch; each minibatch is then a slice (a view).
        shuffled = [column[perm] for column in columns]
        for obs, actions, old_logp, adv, ret, old_v in zip(
            *(column.split(bounds) for column in shuffled), strict=True
        ):
            new_logp, entropy, value = model.evaluate(obs, actions)
            log_ratio = new_logp - old_logp
            ratio = log_ratio.exp()

            with torch.no_grad():
                approx_kl = ((ratio - 1) - log_ratio).mean()
                clip_frac = ((ratio - 1).abs() > cfg.clip).float().mean()
            if cfg.target_kl is not None and approx_kl.item() > cfg.target_kl:
                early_stopped = True
                break

            if cfg.norm_adv:
                # Population std: a 1-sample minibatch gives 0, not NaN.
                adv = (adv - adv.mean()) / (adv.std(correction=0) + 1e-8)
            policy_loss = -torch.min(
                ratio * adv, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * adv
            ).mean()

            sq = (value - ret) ** 2
            if cfg.clip_vloss:
                v_clipped = old_v + (value - old_v).clamp(-cfg.clip, cfg.clip)
                sq = torch.max(sq, (v_clipped - ret) ** 2)
            v_loss_i = sq.mean(dim=0)  # (I,)
            value_loss = v_loss_i.sum()
            entropy_mean = entropy.mean()
            loss = policy_loss - cfg.ent_coef * entropy_mean + cfg.vf_coef * value_loss

            if not torch.isfinite(loss):
                # One check (one device sync) per minibatch; name the culprit only on failure.
                parts = {"policy_loss": policy_loss, "value_loss": value_loss}
                parts["entropy"] = entropy_mean
                bad = [k for k, x in parts.items() if not torch.isfinite(x)] or ["loss"]
                raise NonFiniteError(bad[0], f"minibatch {applied} of this update")

            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = _clip_gradients(model, cfg)
            if not math.isfinite(grad_norm):
                optimizer.zero_grad(set_to_none=True)
                raise NonFiniteError("gradient norm", f"minibatch {applied}")
            optimizer.step()

            applied += 1
            # Accumulate on the device; one transfer at the end.
            sums += torch.stack(
                [policy_loss, value_loss, entropy_mean, approx_kl, clip_frac]
            ).detach()
            vloss_sum += v_loss_i.detach()
            grad_norm_sum += grad_norm
        if early_stopped:
            break

    # One parameter check per update: a NaN parameter without a NaN loss or
    # gradient is rare (an Adam step overflow), and this names it.
    _check_finite_params(model)

    denom = max(applied, 1)
    policy_loss, value_loss, entropy, approx_kl, clip_fraction = (sums / denom).tolist()
    stats = PPOStats(
        policy_loss=policy_loss,
        value_loss=value_loss,
        entropy=entropy,
        approx_kl=approx_kl,
        clip_fraction=clip_fraction,
        value_loss_per_objective=(vloss_sum / denom).tolist(),
        grad_norm=grad_norm_sum / denom,
        explained_variance=explained_variance(batch.values, batch.returns),
    )
    return PPOUpdate(stats, applied, early_stopped)


def _clip_gradients(model: Network, cfg: PPOConfig) -> float:
    """Clip as configured and return the total gradient norm before clipping."""
    max_norm = math.inf if cfg.max_grad_norm is None else cfg.max_grad_norm
    if cfg.grad_clip == "joint":
        return torch.nn.utils.clip_grad_norm_(model.parameters(), max_norm).item()
    norms = [
        torch.nn.utils.clip_grad_norm_(params, max_norm).item()
        for params in (model.actor_parameters(), model.critic_parameters())
    ]
    return math.sqrt(sum(n * n for n in norms))
