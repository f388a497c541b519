"""How many deterministic replays a PPO_CCS run can afford: at most a quarter of its budget.

The replays that steer a run (the values AOLS is handed, the untrained policy's
value, the part-way warm members', the selection among S) are env steps like the
training's. At a fixed count per policy they grow with the number of segments,
not with the budget, so a small run would spend more steps replaying than
training (232% at 40k steps on Ant), and a tiny pixel run hours rendering them.

Before a run starts, :func:`fit_replays` bounds the most they could cost, every
replay played to the time limit and every valued policy ranked, at
:data:`MAX_REPLAY_SHARE` of the budget. It lowers the counts the user left to
their defaults: first both in proportion (one each at the least), then it ranks S
by the values S holds (``select_by = training``), then it measures by training
returns (``value_by = training``, which leaves the untrained and part-way members
out). Counts the user gave are kept as given, whatever they cost.
"""

from __future__ import annotations

from dataclasses import dataclass

from v2f_cli.config import TrainConfig, build_config
from v2f_cli.errors import UserError
from v2f_cli.learn.schedule import Segment, warm_member_points

#: The most of the budget that replays may take at the defaults (worst case).
MAX_REPLAY_SHARE = 0.25


@dataclass(frozen=True)
class ReplayLoad:
    """The policies a run's plan replays: ``valued`` by ``value_episodes`` each (the
    untrained policy, every warm or phase segment's end, the part-way warm members),
    and at most ``ranked`` by ``select_episodes`` each (every valued policy, and the
    refined one)."""

    valued: int
    ranked: int

    def worst_steps(self, cfg: TrainConfig, time_limit: int) -> int:
        """The most env steps the replays take under ``cfg``'s settings."""
        values = self.valued * cfg.value_episodes if cfg.value_by == "eval" else 0
        selection = self.ranked * cfg.select_episodes if cfg.select_by == "eval" else 0
        return (values + selection) * time_limit


def replay_load(cfg: TrainConfig, segments: list[Segment]) -> ReplayLoad:
    """What ``segments`` (a PPO_CCS plan) replays under ``cfg``."""
    valued = sum(seg.kind in ("warm", "phase") for seg in segments)
    valued += int(cfg.initial_member)
    for seg in segments:
        if seg.kind == "warm":
            valued += len(warm_member_points(seg.iterations, cfg.warm_members))
    refined = any(seg.kind == "refine" for seg in segments)
    return ReplayLoad(valued=valued, ranked=valued + int(refined))


def fit_replays(cfg: TrainConfig, segments: list[Segment], time_limit: int | None) -> TrainConfig:
    """``cfg`` with the replay settings it left to their defaults lowered until the
    replays' worst case fits :data:`MAX_REPLAY_SHARE` of the budget (module docstring).
    Episodes without a time limit (the toy task's) end at a short horizon: kept."""
    if time_limit is None:
        return cfg
    allowance = MAX_REPLAY_SHARE * cfg.iterations * cfg.batch_size
    given = cfg.model_dump(include=cfg.model_fields_set)
    free = {"value_episodes", "select_episodes", "value_by", "select_by"} - cfg.model_fields_set

    def fits(candidate: TrainConfig) -> bool:
        load = replay_load(candidate, segments)
        return load.worst_steps(candidate, time_limit) <= allowance

    worst = replay_load(cfg, segments).worst_steps(cfg, time_limit)
    if worst <= allowance:
        return cfg
    share = allowance / worst
    fewer: dict[str, object] = {
        name: max(1, int(getattr(cfg, name) * share))
        for name in ("value_episodes", "select_episodes")
        if name in free
    }
    steps: list[dict[str, object]] = [fewer, fewer | {"select_by": "training"}]
    steps.append(steps[-1] | {"value_by": "training"})
    candidate = cfg
    for update in steps:
        if not set(update) <= free:
            break  # a setting the user gave is never changed
        try:
            candidate = build_config(given | update)
        except UserError:
            break  # the user asked for something only replays give (initial_member)
        if fits(candidate):
            break
    return candidate


def replay_plan_text(cfg: TrainConfig, segments: list[Segment], time_limit: int | None) -> str:
    """One line on what the run will replay and its worst case against the budget."""
    load = replay_load(cfg, segments)
    parts = []
    if cfg.value_by == "eval":
        parts.append(f"{cfg.value_episodes} per valued policy ({load.valued})")
    if cfg.select_by == "eval":
        parts.append(f"{cfg.select_episodes} per ranked policy (up to {load.ranked})")
    if not parts:
        return "replays: none (values and selection by training returns)"
    text = "replays: " + ", ".join(parts)
    if time_limit is None:
        return text
    worst = load.worst_steps(cfg, time_limit)
    budget = cfg.iterations * cfg.batch_size
    return text + f"; at most {worst:,} env steps, {worst / budget:.0%} of the budget"
