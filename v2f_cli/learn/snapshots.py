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
from v2f_cli.learn.networks import ActorCritic
from v2f_cli.learn.normalize import ObsNormalizer
from v2f_cli.registry.checkpoints import load_checkpoint, save_checkpoint


@dataclass
class Policy:
    """A replayable policy: deterministic actions from raw observations."""

    model: ActorCritic
    obs_norm: ObsNormalizer | None
    meta: dict

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        x = obs.astype(np.float32)
        if self.obs_norm is not None:
            x = self.obs_norm.normalize(x, update=False)
        return self.model.act(torch.from_numpy(x), deterministic=True).numpy()


def save_snapshot(
    path: Path, model: ActorCritic, obs_norm: ObsNormalizer | None, meta: dict
) -> None:
    full = dict(meta)
    full["obs_norm"] = None if obs_norm is None else obs_norm.state_dict()
    full["network"] = {
        "obs_dim": model.obs_dim,
        "act_dim": model.act_dim,
        "n_objectives": model.n_objectives,
        "critic": model.critic_kind,
        "hidden": list(meta["hidden"]),
    }
    save_checkpoint(path, {"model": model.state_dict()}, full)


def load_snapshot(path: Path) -> Policy:
    tensors, meta = load_checkpoint(path)
    net = meta["network"]
    model = ActorCritic(
        net["obs_dim"], net["act_dim"], net["n_objectives"], net["hidden"], net["critic"]
    )
    try:
        model.load_state_dict(tensors["model"])
    except (KeyError, RuntimeError) as err:
        raise UserError(f"snapshot {path} does not match its network: {err}") from None
    model.eval()
    obs_norm = None
    if meta.get("obs_norm") is not None:
        obs_norm = ObsNormalizer(net["obs_dim"])
        obs_norm.load_state_dict(meta["obs_norm"])
        obs_norm.freeze()
    return Policy(model, obs_norm, meta)
