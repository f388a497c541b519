"""The `v2f eval` table and JSON: per-objective mean ± std of the evaluation episodes."""

from __future__ import annotations

from rich.markup import escape
from rich.table import Table

from v2f_cli.explain.behaviour import BehaviourSummary, summarize_behaviour
from v2f_cli.number_text import fixed
from v2f_cli.registry.eval_cache import EvalResult, Evaluated
from v2f_cli.registry.run_record import RunRecord


def behaviour_of(result: EvalResult) -> BehaviourSummary:
    """What the evaluated policy did over its episodes."""
    return summarize_behaviour(result.lengths, result.terminated, result.motion, result.time_limit)


def pm(mean: float, std: float, digits: int = 2) -> str:
    """``mean ± std`` as tables print it."""
    return f"{fixed(mean, digits)} ± {fixed(std, digits)}"


def eval_table(record: RunRecord, evaluated: list[Evaluated]) -> Table:
    """One row per policy: raw per-objective returns, the env's return, episode length."""
    first = evaluated[0].result
    table = Table(
        title=f"Evaluation of {record.id} ({record.label} on {record.env}): "
        f"{first.episodes} episodes from seed {first.seed}, deterministic actions"
    )
    table.add_column("policy")
    for short in first.shorts:
        table.add_column(escape(short), justify="right")
    table.add_column("env return", justify="right")
    table.add_column("length", justify="right")
    table.add_column("ended early", justify="right")
    moves = first.motion is not None
    if moves:
        table.add_column("speed", justify="right")
    table.add_column("source")
    selected = record.summary.selected
    for e in evaluated:
        r = e.result
        b = behaviour_of(r)
        name = f"{r.policy} (selected)" if r.policy == selected else r.policy
        speed = [fixed(b.speed)] if moves and b.speed is not None else ([""] if moves else [])
        table.add_row(
            name,
            *(pm(m, s) for m, s in zip(r.mean, r.std, strict=True)),
            pm(r.scalar_mean, r.scalar_std),
            pm(r.length_mean, r.length_std, 1),
            f"{b.terminated}/{b.episodes}",
            *speed,
            "cache" if e.cached else "new",
        )
    table.caption = (
        "mean ± std (population) over the episodes of undiscounted raw returns; ended early: "
        "episodes that terminated before the time limit"
        + ("; speed: mean forward speed over every step" if moves else "")
    )
    return table


def eval_json(record: RunRecord, evaluated: list[Evaluated]) -> dict:
    selected = record.summary.selected
    return {
        "run": record.id,
        "env": record.env,
        "label": record.label,
        "results": [
            e.result.model_dump()
            | {
                "behaviour": behaviour_of(e.result).model_dump(),
                "selected": e.result.policy == selected,
                "cached": e.cached,
                "cache_file": str(e.path),
            }
            for e in evaluated
        ],
    }
