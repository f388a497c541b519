"""Actor and per-objective critics for state-vector observations.

One Gaussian actor and I critics, one per objective (DESIGN.md, "Networks").
The critics come in two shapes, chosen by ``critic=``:

- ``"separate"``: I independent MLPs. Their weights are stacked into
  (I, in, out) tensors and run with one batched matmul per layer, so I
  critics cost about one wide layer rather than I Python calls. No
  parameter is shared: critic i's loss moves only critic i.
- ``"heads"``: one MLP trunk with I linear heads. Cheaper, but the
  objectives compete for the trunk's features.

Initialisation follows the usual PPO recipe: orthogonal weights with gain
sqrt(2) in tanh hidden layers, zero biases, gain 0.01 on the actor's mean
head (the first policy is close to a zero-mean Gaussian, so early updates
are not dominated by an arbitrary initial mean) and gain 1 on value heads.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Literal

import torch
from torch import nn
from torch.distributions import Normal
from torch.nn import functional as F

HIDDEN_GAIN = math.sqrt(2.0)
POLICY_HEAD_GAIN = 0.01
VALUE_HEAD_GAIN = 1.0
LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))  # as torch.distributions.Normal has it

CriticKind = Literal["heads", "separate"]


def _linear(n_in: int, n_out: int, gain: float) -> nn.Linear:
    layer = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(layer.weight, gain)
    nn.init.zeros_(layer.bias)
    return layer


def _mlp(n_in: int, hidden: Sequence[int], n_out: int, out_gain: float) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [_linear(n_in, width, HIDDEN_GAIN), nn.Tanh()]
        n_in = width
    layers.append(_linear(n_in, n_out, out_gain))
    return nn.Sequential(*layers)


class BatchedMLPs(nn.Module):
    """``n`` independent tanh MLPs with scalar outputs, evaluated in one pass.

    Layer k holds a weight of shape (n, in_k, out_k) and a bias (n, 1, out_k);
    ``forward`` maps (..., in) to (..., n), column j being MLP j's output.
    """

    def __init__(self, n: int, n_in: int, hidden: Sequence[int]):
        super().__init__()
        sizes = [n_in, *hidden, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
            gain = VALUE_HEAD_GAIN if k == len(sizes) - 2 else HIDDEN_GAIN
            w = torch.empty(n, a, b)
            for j in range(n):
                # Each member gets its own orthogonal matrix, as nn.Linear would.
                nn.init.orthogonal_(w[j], gain)
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(torch.zeros(n, 1, b)))
        self.n = n

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead = x.shape[:-1]
        h = x.reshape(1, -1, x.shape[-1]).expand(self.n, -1, -1)  # a view, no copy
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            if k < last:
                h = torch.tanh(h)
        return h.squeeze(-1).transpose(0, 1).reshape(*lead, self.n)


class GaussianActor(nn.Module):
    """The policy both networks share: a diagonal Gaussian around ``action_mean(obs)``
    with a state-independent log std. Subclasses give ``action_mean``, ``value`` and
    the ``actor_log_std`` parameter."""

    actor_log_std: nn.Parameter

    def action_mean(self, obs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def mean_function(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """``action_mean`` for a rollout's many small calls, which need no gradients
        (see :meth:`ActorCritic.mean_function`)."""
        return self.action_mean

    def gaussian(self, mean: torch.Tensor) -> Normal:
        return Normal(mean, self.actor_log_std.exp().expand_as(mean))

    def dist(self, obs: torch.Tensor) -> Normal:
        """The policy at each observation, a Normal with batch shape (B, A)."""
        return self.gaussian(self.action_mean(obs))

    def act(self, obs: torch.Tensor, deterministic: bool = False) -> torch.Tensor:
        """Actions (B, A): the mean if ``deterministic``, else a sample."""
        mean = self.action_mean(obs)
        if deterministic:
            return mean
        # The draw Normal(mean, std).sample() makes, without building (and
        # validating) a distribution object at every rollout step.
        return torch.normal(mean.detach(), self.actor_log_std.detach().exp().expand_as(mean))

    def evaluate(
        self, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """For the update: (logprob (B,), entropy (B,), value (B, I)) of given actions.

        Normal's log_prob and entropy, written out: the same operations in the same
        order (so the same numbers and gradients), without building and validating a
        distribution at every minibatch."""
        mean = self.action_mean(obs)
        scale = self.actor_log_std.exp().expand_as(mean)
        logp = -((actions - mean) ** 2) / (2 * scale**2) - scale.log() - LOG_SQRT_2PI
        entropy = 0.5 + 0.5 * math.log(2 * math.pi) + torch.log(scale)
        return logp.sum(-1), entropy.sum(-1), self.value(obs)


class ActorCritic(GaussianActor):
    """Diagonal Gaussian actor with a state-independent log std, and I critics.

    Args:
        obs_dim: length of the (normalised) observation vector.
        act_dim: number of continuous action dimensions.
        n_objectives: I, the number of critics.
        hidden: hidden layer widths, shared by actor and critics.
        critic: ``"separate"`` (I MLPs, batched) or ``"heads"`` (one trunk, I heads).
        log_std_init: initial log standard deviation of every action dimension.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        n_objectives: int,
        hidden: Sequence[int] = (64, 64),
        critic: CriticKind = "heads",
        log_std_init: float = 0.0,
    ):
        super().__init__()
        if min(obs_dim, act_dim, n_objectives) < 1:
            raise ValueError(
                "obs_dim, act_dim and n_objectives must be positive, got "
                f"{obs_dim}, {act_dim}, {n_objectives}"
            )
        if critic not in ("heads", "separate"):
            raise ValueError(f"critic must be 'heads' or 'separate', got {critic!r}")
        self.obs_dim, self.act_dim, self.n_objectives = obs_dim, act_dim, n_objectives
        self.critic_kind: CriticKind = critic
        self.actor_mean = _mlp(obs_dim, hidden, act_dim, POLICY_HEAD_GAIN)
        self.actor_log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))
        if critic == "heads":
            self.critic: nn.Module = _mlp(obs_dim, hidden, n_objectives, VALUE_HEAD_GAIN)
        else:
            self.critic = BatchedMLPs(n_objectives, obs_dim, hidden)

    def actor_parameters(self) -> list[nn.Parameter]:
        """The policy's parameters (mean network and log std)."""
        return [*self.actor_mean.parameters(), self.actor_log_std]

    def critic_parameters(self) -> list[nn.Parameter]:
        """The critics' parameters."""
        return list(self.critic.parameters())

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V_1..V_I of each observation: (B, D) -> (B, I)."""
        return self.critic(obs)

    def action_mean(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor_mean(obs)

    def mean_function(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """The actor's mean as the same linear and tanh kernels called directly (so the
        same numbers), without nn.Module's dispatch: a rollout calls it once per step
        on a few rows, where the dispatch cost about as much as the arithmetic (47
        against 27 us for 8 rows of Ant). The weights are views of the parameters,
        valid until the optimiser next steps."""
        linears = [m for m in self.actor_mean if isinstance(m, nn.Linear)]
        layers = [(m.weight.detach(), m.bias.detach()) for m in linears]
        last = len(layers) - 1

        def mean(obs: torch.Tensor) -> torch.Tensor:
            h = obs
            for k, (w, b) in enumerate(layers):
                h = F.linear(h, w, b)
                if k < last:
                    h = torch.tanh(h)
            return h

        return mean
