"""Policy snapshots: everything ``v2f eval`` needs to replay a policy on its own.

A snapshot carries the network weights, the observation statistics it was
trained with, the objective scales, the weight it was trained under and what
was measured when it was taken (STYLE.md: state that eval needs travels with
the policy).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from v2f_cli.errors import UserError
from v2f_cli.learn.model_spec import Network, build_network
from v2f_cli.learn.normalize import ObsNormalizer, PixelScaling, normalizer_from_state
from v2f_cli.registry.checkpoints import load_checkpoint, save_checkpoint
from v2f_cli.registry.schema import SNAPSHOT

Normalizer = ObsNormalizer | PixelScaling


@dataclass
class Policy:
    """A replayable policy: deterministic actions from raw observations."""

    model: Network
    obs_norm: Normalizer | None
    meta: dict

    @property
    def pixels(self) -> bool:
        """It acts on rendered frames (``--obs pixels``), not on the state vector."""
        return self.meta["network"]["obs"] == "pixels"

    @property
    def frame_stack(self) -> int:
        return int(self.meta["network"].get("frame_stack", 1))

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        x = obs.astype(np.float32)
        if self.obs_norm is not None:
            x = self.obs_norm.normalize(x, update=False)
        return self.model.act(torch.from_numpy(x), deterministic=True).numpy()


def save_snapshot(
    path: Path, model: Network, obs_norm: Normalizer | None, meta: dict, network: dict
) -> None:
    """The weights (on the CPU, wherever they trained), the observation normalisation
    and ``network``, the spec :func:`~v2f_cli.learn.model_spec.build_network` rebuilds."""
    full = dict(meta)
    full["obs_norm"] = None if obs_norm is None else obs_norm.state_dict()
    full["network"] = network
    save_checkpoint(path, {"model": cpu_state(model)}, full, SNAPSHOT)


def cpu_state(model: Network) -> dict:
    """The model's weights as CPU tensors, wherever it trains, so they load anywhere."""
    return {k: v.detach().cpu() for k, v in model.state_dict().items()}


def load_snapshot(path: Path) -> Policy:
    tensors, meta = load_checkpoint(path, SNAPSHOT)
    net = meta["network"]
    model = build_network(net)
    try:
        model.load_state_dict(tensors["model"])
    except (KeyError, RuntimeError) as err:
        raise UserError(f"snapshot {path} does not match its network: {err}") from None
    model.eval()
    obs_norm = None
    if meta["obs_norm"] is not None:
        obs_norm = normalizer_from_state(meta["obs_norm"], net["obs_dim"])
        obs_norm.freeze()
    return Policy(model, obs_norm, meta)
