"""The methods `v2f train --algo` names, each a weight schedule plus its label and checks.

The one place where the ``algo`` string of a config or a run record becomes
behaviour: everything else asks the :class:`Method` (does it keep a CCS, what
is its label in tables, which schedule does it train under).
"""

from __future__ import annotations

from typing import Protocol

from v2f_cli.config import TrainConfig
from v2f_cli.envs.preference import preference_weights
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.errors import UserError
from v2f_cli.learn.schedule import AolsSchedule, FixedWeight, WeightSchedule, plan_segments


class Method(Protocol):
    #: A run of this method keeps a CCS (S, corner weights, Delta_r) to show and explain.
    has_ccs: bool

    def label(self, cfg: TrainConfig, preset: EnvPreset) -> str:
        """How comparison tables name the method, as in the paper's Table I."""
        ...

    def validate(self, cfg: TrainConfig, preset: EnvPreset) -> None:
        """Checks that need the env's objectives (a UserError before any folder is made)."""
        ...

    def schedule(self, cfg: TrainConfig, preset: EnvPreset) -> WeightSchedule: ...


class SingleObjectivePPO:
    """PPO on one objective, or on the env's own scalar reward (``objective = "env"``)."""

    has_ccs = False

    def label(self, cfg: TrainConfig, preset: EnvPreset) -> str:
        if cfg.objective == "env":
            return "PPO (env reward)"
        return f"PPO ({preset.objectives[preset.objective_index(str(cfg.objective))].short})"

    def validate(self, cfg: TrainConfig, preset: EnvPreset) -> None:
        if cfg.objective != "env":
            preset.objective_index(str(cfg.objective))

    def schedule(self, cfg: TrainConfig, preset: EnvPreset) -> FixedWeight:
        objective = None if cfg.objective == "env" else preset.objective_index(str(cfg.objective))
        return FixedWeight(cfg.iterations, objective, str(cfg.objective))


class PPOCCS:
    """V2f-MORL: one phase per objective, IORM rows set by AOLS (``weights`` ablations)."""

    has_ccs = True
    LABELS = {"marginal": "PPO_CCS", "corner": "PPO_CCS (corner)", "fixed": "PPO_CCS (fixed W)"}

    def label(self, cfg: TrainConfig, preset: EnvPreset) -> str:
        label = self.LABELS[cfg.weights]
        if cfg.reuse == "last":  # the paper's one actor: a column of its own in comparisons
            label += " (reuse last)"
        if cfg.reuse_optimizer != REUSE_OPTIMIZER_DEFAULT:
            label += f" (reuse {cfg.reuse_optimizer} Adam)"
        if cfg.value_by != VALUE_BY_DEFAULT:  # S holds values measured another way
            label += f" (value {cfg.value_by})"
        elif cfg.initial_member != INITIAL_MEMBER_DEFAULT:  # with replayed values only
            label += " (init in S)" if cfg.initial_member else " (no init)"
        if cfg.value_by == "eval" and cfg.warm_share > 0:  # where they can be
            label += warm_members_label(cfg)
        if cfg.phase_rounds > 1:
            label += f" (rounds {cfg.phase_rounds})"
        if cfg.close_segments:  # off by default
            label += f" (close {cfg.close_segments})"
            if cfg.close_from != CLOSE_FROM_DEFAULT:
                label += f" (close from the {cfg.close_from.replace('_', ' ')})"
        if cfg.warm_share != WARM_DEFAULT:  # the paper starts with the phases: "no warm"
            label += f" (warm {cfg.warm_share:g})" if cfg.warm_share > 0 else " (no warm)"
        if cfg.refine_share != REFINE_DEFAULT:  # the paper refines nothing: "no refine"
            label += f" (refine {cfg.refine_share:g})" if cfg.refine_share > 0 else " (no refine)"
        return label

    def validate(self, cfg: TrainConfig, preset: EnvPreset) -> None:
        if preset.n_objectives < 2:
            raise UserError(f"{cfg.env} has one objective; use --algo ppo")
        order = cfg.phase_order or preset.objective_names
        for name in order:
            preset.objective_index(name)
        if cfg.phase_shares is not None and len(cfg.phase_shares) != len(order):
            raise UserError(
                f"phase_shares has {len(cfg.phase_shares)} entries for {len(order)} phases"
            )

    def schedule(self, cfg: TrainConfig, preset: EnvPreset) -> AolsSchedule:
        names = cfg.phase_order or preset.objective_names
        order = [preset.objective_index(name) for name in names]
        shares = cfg.phase_shares or [1.0] * len(order)
        segments = plan_segments(
            cfg.iterations,
            order,
            shares,
            cfg.segments_per_phase,
            cfg.refine_share,
            cfg.phase_rounds,
            cfg.warm_share,
            cfg.close_segments,
            cfg.close_from,
        )
        return AolsSchedule(
            segments,
            preset.objective_names,
            cfg.weights,
            cfg.aols_epsilon,
            cfg.reuse,
            preference_weights(preset, cfg.prefer),
        )


def warm_members_label(cfg: TrainConfig) -> str:
    """What a label says of ``warm_members``: nothing at the defaults."""
    if cfg.warm_members == 0:
        return " (no warm members)" if WARM_MEMBERS_DEFAULT else ""
    count = "" if cfg.warm_members == WARM_MEMBERS_DEFAULT else f" {cfg.warm_members}"
    join = " at once" if cfg.warm_members_join == "at_once" else ""
    return f" (warm members{count}{join})" if count or join else ""


#: The defaults a PPO_CCS label leaves unsaid.
WARM_DEFAULT = TrainConfig.model_fields["warm_share"].default
REFINE_DEFAULT = TrainConfig.model_fields["refine_share"].default
REUSE_OPTIMIZER_DEFAULT = TrainConfig.model_fields["reuse_optimizer"].default
VALUE_BY_DEFAULT = TrainConfig.model_fields["value_by"].default
INITIAL_MEMBER_DEFAULT = TrainConfig.model_fields["initial_member"].default
WARM_MEMBERS_DEFAULT = TrainConfig.model_fields["warm_members"].default
CLOSE_FROM_DEFAULT = TrainConfig.model_fields["close_from"].default

METHODS: dict[str, Method] = {"ppo": SingleObjectivePPO(), "ppo-ccs": PPOCCS()}


def method_of(algo: str) -> Method:
    """The method of a config's or a run record's ``algo``."""
    try:
        return METHODS[algo]
    except KeyError:
        raise UserError(f"unknown method '{algo}' (known: {', '.join(METHODS)})") from None
