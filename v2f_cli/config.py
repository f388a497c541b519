"""Every setting of `v2f train`, as pydantic models: the field descriptions are the docs.

A config file (TOML or JSON) is validated against :class:`TrainConfig`; an
unknown key is refused by name. The resolved config is stored whole in run.json.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

import tomllib
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from v2f_cli.errors import UserError


class PPOConfig(BaseModel):
    """Settings of the PPO update (and the GAE constants the rollout uses)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    clip: float = Field(0.2, gt=0, description="PPO clip range epsilon for the probability ratio.")
    lr: float = Field(3e-4, gt=0, description="Adam learning rate.")
    adam_eps: float = Field(
        1e-5, gt=0, description="Adam epsilon (1e-5 as in the PPO reference implementations)."
    )
    gamma: float = Field(0.99, ge=0, le=1, description="Discount factor for GAE and returns.")
    gae_lambda: float = Field(0.95, ge=0, le=1, description="GAE lambda.")
    epochs: int = Field(10, ge=1, description="Passes over the rollout per update.")
    num_minibatches: int = Field(
        32,
        ge=1,
        description="Minibatches per epoch; 32 of a 16384-sample rollout are 512 samples each.",
    )
    ent_coef: float = Field(0.0, ge=0, description="Entropy bonus coefficient.")
    vf_coef: float = Field(
        0.5, ge=0, description="Coefficient of the summed per-objective value losses."
    )
    max_grad_norm: float | None = Field(
        0.5, gt=0, description="Clip the gradient norm to this; None disables clipping."
    )
    grad_clip: Literal["joint", "separate"] = Field(
        "joint",
        description=(
            "'joint' clips the norm of all gradients together (standard PPO); 'separate' "
            "clips the actor's and the critics' gradients each on its own, so large value "
            "losses cannot shrink the policy step."
        ),
    )
    norm_adv: bool = Field(
        True, description="Normalise the scalarized advantages per minibatch (mean 0, std 1)."
    )
    target_kl: float | None = Field(
        None,
        gt=0,
        description=(
            "Stop the update early, before the optimizer step, once a minibatch's approx KL "
            "exceeds this; None never stops."
        ),
    )
    clip_vloss: bool = Field(
        False, description="Clip each value prediction to +-clip around its rollout value."
    )


Algo = Literal["ppo-ccs", "ppo"]
WeightMode = Literal["marginal", "corner", "fixed"]


class TrainConfig(BaseModel):
    """One training run. Defaults are the paper's Ant setup where the paper gives one."""

    model_config = ConfigDict(extra="forbid")

    env: str = Field("ant", description="Environment preset (see 'v2f envs').")
    algo: Algo = Field("ppo-ccs", description="ppo-ccs (V2f-MORL) or ppo (single objective).")
    objective: str | None = Field(
        None,
        description="For --algo ppo: the objective to train on, or 'env' for the env's reward.",
    )
    weights: WeightMode = Field(
        "marginal",
        description=(
            "How IORM rows are chosen: marginal (AOLS, the paper's method), corner (CCS corner "
            "weights in turn, no optimistic bound) or fixed (W stays the identity)."
        ),
    )
    steps: int = Field(1_000_000, gt=0, description="Total environment steps.")
    num_envs: int = Field(8, gt=0, description="Environment copies stepped together.")
    num_steps: int = Field(2048, gt=0, description="Steps per copy per PPO iteration.")
    seed: int = Field(0, description="Seeds torch, numpy and the environments.")
    prefer: str = Field(
        "env",
        description=(
            "Preference that picks the reported policy among the CCS members: 'env' (the env's "
            "own scalar reward), an objective name, or comma-separated weights on raw values."
        ),
    )
    select_by: Literal["eval", "training"] = Field(
        "eval",
        description=(
            "Rank the CCS members for --prefer by deterministic replays on held-out seeds "
            "(eval) or by the returns measured during training (training)."
        ),
    )
    select_episodes: int = Field(5, ge=1, description="Replays per CCS member for selection.")
    hidden: list[int] = Field([64, 64], description="Hidden layer widths of actor and critics.")
    critic: Literal["heads", "separate"] = Field(
        "heads", description="One critic trunk with I heads, or I separate critic networks."
    )
    ppo: PPOConfig = Field(default_factory=PPOConfig)
    phase_order: list[str] | None = Field(
        None, description="Order of the objective phases (names); default: the preset's order."
    )
    phase_shares: list[float] | None = Field(
        None, description="Share of the budget per phase; default: equal shares."
    )
    segments_per_phase: int = Field(
        5,
        gt=0,
        description="Weights each phase explores (a segment is a run of PPO iterations).",
    )
    aols_epsilon: float = Field(
        1e-3, ge=0, description="AOLS improvement threshold, in normalised objective units."
    )
    objective_scales: list[float] | None = Field(
        None,
        description=(
            "Per-objective scale the weights act on (raw reward / scale). Default: estimated "
            "from the first rollout (std of the discounted return per objective), then frozen."
        ),
    )
    obs_norm: bool = Field(True, description="Normalise observations with running statistics.")
    checkpoint_every: int = Field(5, gt=0, description="Write checkpoints/last.pt every N iters.")
    torch_threads: int = Field(
        1,
        gt=0,
        description=(
            "torch intra-op threads for the PPO update (the rollout's inference always uses "
            "one, leaving the other cores to the env workers)."
        ),
    )
    engine: Literal["auto", "sync", "subproc", "envpool"] = Field(
        "auto",
        description=(
            "How the copies are stepped: sync (one process), subproc (engine_workers worker "
            "processes) or envpool (EnvPool's threads; MuJoCo presets with an envpool block). "
            "auto takes envpool where it can, else sync; a run records the engine it used."
        ),
    )
    engine_workers: int = Field(
        2,
        gt=0,
        description="Worker processes (subproc) or threads (envpool); at most num_envs are used.",
    )

    @model_validator(mode="after")
    def _check_algo(self) -> TrainConfig:
        if self.algo == "ppo" and self.objective is None:
            self.objective = "env"
        if self.algo == "ppo-ccs" and self.objective is not None:
            raise ValueError("--objective is for --algo ppo; ppo-ccs trains every objective")
        return self

    @property
    def batch_size(self) -> int:
        return self.num_envs * self.num_steps

    @property
    def iterations(self) -> int:
        return max(1, -(-self.steps // self.batch_size))


def load_config_file(path: Path) -> dict:
    """Read a TOML or JSON config file into a dict (validated later, with the CLI options)."""
    try:
        text = path.read_text()
    except OSError as err:
        raise UserError(f"cannot read config file {path}: {err.strerror}") from None
    try:
        data = tomllib.loads(text) if path.suffix.lower() == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as err:
        raise UserError(f"config file {path} does not parse: {err}") from None
    if not isinstance(data, dict):
        raise UserError(f"config file {path} must hold a table/object of settings")
    return data


def build_config(values: dict) -> TrainConfig:
    """Validate settings; the first problem becomes one line naming the field."""
    try:
        return TrainConfig.model_validate(values)
    except ValidationError as err:
        e = err.errors()[0]
        where = ".".join(str(p) for p in e["loc"]) or "config"
        if e["type"] == "extra_forbidden":
            raise UserError(
                f"unknown setting '{where}' in the config; see 'v2f train --help'"
            ) from None
        raise UserError(f"bad setting '{where}': {e['msg']}") from None
