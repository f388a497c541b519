"""The methods `v2f train --algo` names, each a weight schedule plus its label and checks.

The one place where the ``algo`` string of a config or a run record becomes
behaviour: everything else asks the :class:`Method` (does it keep a CCS, what
is its label in tables, which schedule does it train under).
"""

from __future__ import annotations

from typing import Protocol

from v2f_cli.config import TrainConfig, build_config
from v2f_cli.envs.preference import is_weight_list, objective_preference, preference_weights
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.errors import UserError
from v2f_cli.learn.schedule import (
    AolsSchedule,
    FixedWeight,
    WeightSchedule,
    plan_segments,
    smallest_plan,
)
from v2f_cli.number_text import general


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
    """PPO on one objective, on the env's own scalar reward (``objective = "env"``), or on
    weights over the front figures' normalised objectives (``objective = "0.5,0.5"``)."""

    has_ccs = False

    def label(self, cfg: TrainConfig, preset: EnvPreset) -> str:
        objective = str(cfg.objective)
        if objective == "env":
            return "PPO (env reward)"
        if is_weight_list(objective):  # a column of its own per weight in compare
            return f"PPO (w {_weights_text(objective)})"
        return f"PPO ({preset.objectives[preset.objective_index(objective)].short})"

    def validate(self, cfg: TrainConfig, preset: EnvPreset) -> None:
        objective_preference(preset, str(cfg.objective))

    def schedule(self, cfg: TrainConfig, preset: EnvPreset) -> FixedWeight:
        objective = str(cfg.objective)
        preference = objective_preference(preset, objective)
        shown = f"w {_weights_text(objective)}" if is_weight_list(objective) else objective
        return FixedWeight(cfg.iterations, preference, shown)


def _weights_text(weights: str) -> str:
    """--objective's weights as labels show them: ``0.5,0.1,0.1,0.3``."""
    return ",".join(general(float(x)) for x in weights.split(","))


class PPOCCS:
    """V2f-MORL: one phase per objective, IORM rows set by AOLS (``weights`` ablations)."""

    has_ccs = True
    LABELS = {"marginal": "PPO_CCS", "corner": "PPO_CCS (corner)", "fixed": "PPO_CCS (fixed W)"}

    def label(self, cfg: TrainConfig, preset: EnvPreset) -> str:
        """The method, then each of its settings that differs from today's default (the
        method-dependent defaults resolved as the config resolves them)."""
        label = self.LABELS[cfg.weights]
        if cfg.reuse != DEFAULTS.reuse:  # the paper's one actor: a column of its own
            label += f" (reuse {cfg.reuse})"
        if cfg.value_by != DEFAULTS.value_by:  # S holds values measured another way
            label += f" (value {cfg.value_by})"
        resolved = build_config(cfg.model_dump(exclude={"initial_member", "warm_members"}))
        if cfg.initial_member != resolved.initial_member:  # with replayed values only
            label += " (init in S)" if cfg.initial_member else " (no init)"
        if cfg.warm_members != resolved.warm_members:  # with a replayed warm start only
            count = cfg.warm_members
            label += f" (warm members {count})" if count else " (no warm members)"
        if cfg.warm_share != DEFAULTS.warm_share:  # the paper starts with the phases
            label += f" (warm {cfg.warm_share:g})" if cfg.warm_share > 0 else " (no warm)"
        if cfg.refine_share != DEFAULTS.refine_share:  # the paper refines nothing
            label += f" (refine {cfg.refine_share:g})" if cfg.refine_share > 0 else " (no refine)"
        if cfg.segments_per_phase != DEFAULTS.segments_per_phase:  # other weights explored
            label += f" (segments {cfg.segments_per_phase})"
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
        _check_budget(cfg, len(order))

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
            cfg.warm_share,
        )
        return AolsSchedule(
            segments,
            preset.objective_names,
            cfg.weights,
            cfg.aols_epsilon,
            cfg.reuse,
            preference_weights(preset, cfg.prefer),
        )


def _check_budget(cfg: TrainConfig, phases: int) -> None:
    """Refuse a budget too small to give every phase a segment (``plan_segments``), naming
    the smallest that works: that many iterations' worth of steps at this shape."""
    need = smallest_plan(phases, cfg.warm_share, cfg.refine_share)
    if cfg.iterations >= need:
        return
    parts = [_count(phases, "phase")]
    parts += ["a warm start"] * (cfg.warm_share > 0) + ["a refinement"] * (cfg.refine_share > 0)
    needs = ", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0]
    shape = f"on {cfg.env} at --envs {cfg.num_envs} --num-steps {cfg.num_steps}"
    raise UserError(
        f"--steps {cfg.steps} is too small for PPO_CCS {shape} "
        f"({_count(cfg.iterations, 'iteration')}; {needs} need {need}, one each): "
        f"the smallest budget that works is --steps {need * cfg.batch_size}"
    )


def _count(n: int, thing: str) -> str:
    return f"{n} {thing}" + ("" if n == 1 else "s")


#: PPO_CCS at today's defaults, which a label leaves unsaid.
DEFAULTS = build_config({"algo": "ppo-ccs"})

METHODS: dict[str, Method] = {"ppo": SingleObjectivePPO(), "ppo-ccs": PPOCCS()}


def method_of(algo: str) -> Method:
    """The method of a config's or a run record's ``algo``."""
    try:
        return METHODS[algo]
    except KeyError:
        raise UserError(f"unknown method '{algo}' (known: {', '.join(METHODS)})") from None
