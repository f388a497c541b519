"""Which network a run trains, as a plain dict that snapshots store and eval rebuilds.

Two kinds: ``mlp`` (:class:`~v2f_cli.learn.networks.ActorCritic`, state vectors)
and ``cnn`` (:class:`~v2f_cli.learn.cnn.PixelActorCritic`, the paper's Table II
on rendered frames).
"""

from __future__ import annotations

from typing import Any

from v2f_cli.config import TrainConfig
from v2f_cli.learn.cnn import PixelActorCritic
from v2f_cli.learn.networks import ActorCritic

Network = ActorCritic | PixelActorCritic


def network_spec(cfg: TrainConfig, obs_dim: int, act_dim: int, n_objectives: int) -> dict:
    """The network ``cfg`` asks for, for observations of ``obs_dim`` numbers."""
    if cfg.obs == "pixels":
        from v2f_cli.envs.pixels import CHANNELS, FRAME_SIZE

        return {
            "kind": "cnn",
            "obs": "pixels",
            "frame_stack": cfg.frame_stack,
            "in_channels": CHANNELS * cfg.frame_stack,
            "size": FRAME_SIZE,
            "obs_dim": obs_dim,
            "act_dim": act_dim,
            "n_objectives": n_objectives,
            "hidden": list(cfg.pixel_hidden),
            "activation": cfg.pixel_activation,
        }
    return {
        "kind": "mlp",
        "obs": "state",
        "obs_dim": obs_dim,
        "act_dim": act_dim,
        "n_objectives": n_objectives,
        "critic": cfg.critic,
        "hidden": list(cfg.hidden),
    }


def build_network(spec: dict[str, Any], log_std_init: float = 0.0) -> Network:
    """A freshly initialised network of ``spec``, its actor's log std at ``log_std_init``
    (a snapshot's weights, log std included, are loaded afterwards)."""
    if spec["kind"] == "cnn":
        return PixelActorCritic(
            spec["in_channels"],
            spec["size"],
            spec["act_dim"],
            spec["n_objectives"],
            spec["hidden"],
            spec["activation"],
            log_std_init=log_std_init,
        )
    return ActorCritic(
        spec["obs_dim"],
        spec["act_dim"],
        spec["n_objectives"],
        spec["hidden"],
        spec["critic"],
        log_std_init=log_std_init,
    )
