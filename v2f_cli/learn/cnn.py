"""The paper's pixel network (Table II): a shared CNN torso, a Gaussian policy head and
one value head per objective.

Table II: two convolutions of 4x4 kernels, 32 channels and stride 2, then FC8 (the
8 action means of Ant) and FC4 (the 4 objective values). On an 84x84 input the
torso gives 32 x 19 x 19 = 11,552 features. What the table leaves open, and v2f's
choice (docs/METHOD.md):

- activations: ReLU after each convolution and each optional hidden layer
  (``pixel_activation = "tanh"`` in a config file for tanh);
- no hidden layer before the heads unless ``pixel_hidden`` names some;
- the policy's log std is a state-independent parameter, as in the state network;
- the torso is shared by the actor and the critics, so both losses train it; for
  ``grad_clip = "separate"`` it counts as the actor's.

It has :class:`~v2f_cli.learn.networks.ActorCritic`'s interface, so the rollout,
the PPO update and the snapshots use either unchanged. Observations arrive
flattened, already scaled to [0, 1] (:class:`~v2f_cli.learn.normalize.PixelScaling`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from v2f_cli.learn.networks import POLICY_HEAD_GAIN, VALUE_HEAD_GAIN, GaussianActor

KERNEL, STRIDE, CHANNELS = 4, 2, 32
HIDDEN_GAIN = math.sqrt(2.0)
ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "tanh": nn.Tanh}
#: Rows per forward pass when no gradient is needed (the rollout's batched pass over
#: T x N frames): a 16,384-frame pass would need GBs for the first layer's output.
NO_GRAD_CHUNK = 1024


def conv_size(size: int) -> int:
    """Side of a feature map after one 4x4, stride-2 convolution without padding."""
    return (size - KERNEL) // STRIDE + 1


def _init(layer: nn.Conv2d | nn.Linear, gain: float) -> nn.Module:
    nn.init.orthogonal_(layer.weight, gain)
    if layer.bias is not None:
        nn.init.zeros_(layer.bias)
    return layer


class PixelActorCritic(GaussianActor):
    """Table II's network for ``in_channels`` x ``size`` x ``size`` frames."""

    critic_kind = "cnn"

    def __init__(
        self,
        in_channels: int,
        size: int,
        act_dim: int,
        n_objectives: int,
        hidden: Sequence[int] = (),
        activation: str = "relu",
        log_std_init: float = 0.0,
    ):
        super().__init__()
        if conv_size(conv_size(size)) < 1:
            raise ValueError(f"frames of {size}x{size} are too small for two 4x4 convolutions")
        self.in_channels, self.size = in_channels, size
        self.obs_dim = in_channels * size * size
        self.act_dim, self.n_objectives = act_dim, n_objectives
        self.hidden = list(hidden)
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {activation!r}")
        self.activation = activation
        act = ACTIVATIONS[activation]
        layers: list[nn.Module] = [
            _init(nn.Conv2d(in_channels, CHANNELS, KERNEL, STRIDE), HIDDEN_GAIN),
            act(),
            _init(nn.Conv2d(CHANNELS, CHANNELS, KERNEL, STRIDE), HIDDEN_GAIN),
            act(),
            nn.Flatten(),
        ]
        width = CHANNELS * conv_size(conv_size(size)) ** 2
        for h in hidden:
            layers += [_init(nn.Linear(width, h), HIDDEN_GAIN), act()]
            width = h
        self.torso = nn.Sequential(*layers)
        self.features = width
        self.policy_head = _init(nn.Linear(width, act_dim), POLICY_HEAD_GAIN)
        self.value_head = _init(nn.Linear(width, n_objectives), VALUE_HEAD_GAIN)
        self.actor_log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        """Torso features of flattened frames (B, C*H*W) -> (B, F), in chunks without grad."""
        frames = obs.reshape(-1, self.in_channels, self.size, self.size)
        if torch.is_grad_enabled() or len(frames) <= NO_GRAD_CHUNK:
            return self.torso(frames)
        return torch.cat([self.torso(c) for c in frames.split(NO_GRAD_CHUNK)])

    def actor_parameters(self) -> list[nn.Parameter]:
        """The torso, the policy head and the log std (the torso is shared)."""
        return [*self.torso.parameters(), *self.policy_head.parameters(), self.actor_log_std]

    def critic_parameters(self) -> list[nn.Parameter]:
        """The value heads."""
        return list(self.value_head.parameters())

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.value_head(self.encode(obs))

    def action_mean(self, obs: torch.Tensor) -> torch.Tensor:
        return self.policy_head(self.encode(obs))

    def evaluate(
        self, obs: torch.Tensor, actions: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(logprob, entropy, values) with one torso pass for the policy and the values."""
        features = self.encode(obs)
        d = self.gaussian(self.policy_head(features))
        return d.log_prob(actions).sum(-1), d.entropy().sum(-1), self.value_head(features)
