"""`v2f explain RUN`: AV2f over a run's evaluated CCS members, then the sentences.

The chosen policy is the run's selected one (run.json ``summary["selected"]``);
the candidates are the CCS members that run.json lists, each replayed by
`v2f eval` (missing evaluations are run first and cached). Every number in the
explanation is an evaluated mean return, so each alternative names a snapshot
that ``v2f eval RUN --policy SNAPSHOT`` replays with the same numbers. The
preference is run.json's ``summary["preference"]`` (weights on raw values).

A single-objective PPO run has no CCS: its final policy is described alone.
"""

from __future__ import annotations

import numpy as np
from rich.markup import escape
from rich.table import Table

from v2f_cli.envs.presets import get_preset
from v2f_cli.errors import UserError
from v2f_cli.explain.alternatives import ExplainInputError
from v2f_cli.explain.templates import explain
from v2f_cli.learn.trainer import preference_weights
from v2f_cli.registry.run_record import RunRecord
from v2f_cli.registry.runs import RunFolder
from v2f_cli.report.eval_cache import (
    ccs_snapshots,
    check_evaluable,
    evaluate_policies,
    resolve_policy,
)


def parse_per_objective(
    text: str | None, option: str, shorts: list[str], integer: bool = False
) -> list[float] | None:
    """``"a,b,c"`` (one number per objective) or ``"a"`` (the same for every one)."""
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [int(p) if integer else float(p) for p in parts]
    except ValueError:
        kind = "whole numbers" if integer else "numbers"
        raise UserError(f"{option} '{text}' is not a list of {kind}") from None
    if len(values) == 1:
        values = values * len(shorts)
    if len(values) != len(shorts):
        raise UserError(
            f"{option} needs one value per objective ({', '.join(shorts)}) or a single value, "
            f"got {len(parts)}"
        )
    if not all(np.isfinite(values)):
        raise UserError(f"{option} must be finite, got '{text}'")
    return values


def explain_run(
    folder: RunFolder,
    record: RunRecord,
    episodes: int,
    seed: int,
    delta_v: str | None = None,
    max_v: str | None = None,
    max_count: str | None = None,
    progress: bool = True,
) -> dict:
    """The explanation of a run's selected policy, with where each number came from."""
    check_evaluable(record)
    preset = get_preset(record.env)
    shorts = preset.vocabulary.shorts
    dv = parse_per_objective(delta_v, "--delta-v", shorts)
    mv = parse_per_objective(max_v, "--max-v", shorts)
    mc = parse_per_objective(max_count, "--max-count", shorts, integer=True)
    chosen = resolve_policy(folder, record, "selected")
    members = [resolve_policy(folder, record, s) for s in ccs_snapshots(record)]
    ids = members if chosen in members else [*members, chosen]
    notes = []
    if record.algo == "ppo":
        notes.append(
            f"Run {record.id} is single-objective PPO ({record.label}): it has no CCS, so "
            + (
                "this describes its final policy alone."
                if chosen == "final"
                else f"this describes its selected policy {chosen} alone."
            )
        )
    elif len(members) < 2:
        notes.append(
            f"Run {record.id}'s CCS has {len(members)} member"
            f"{'' if len(members) == 1 else 's'}: there are no alternatives to compare against."
        )
    evaluated = evaluate_policies(folder, record, ids, episodes, seed, progress=progress)
    preference = record.summary.get("preference")
    if preference is None:
        preference = preference_weights(preset, str(record.config.get("prefer", "env"))).tolist()
    values = [evaluated[i].result.mean for i in ids]
    try:
        explanation = explain(
            preset.vocabulary,
            chosen,
            evaluated[chosen].result.mean,
            values,
            ids,
            preference,
            delta_v=dv,
            max_v=mv,
            max_count=mc,
        )
    except ExplainInputError as err:
        raise UserError(f"cannot explain run {record.id}: {err}") from None
    better = [
        i for i, v in zip(ids, values, strict=True)
        if i != chosen and float(np.dot(preference, v)) > explanation.chosen.utility
    ]  # fmt: skip
    if better:
        notes.append(
            f"The run selected {chosen} by the returns measured during training; replayed "
            f"deterministically, {', '.join(better)} "
            f"{'scores' if len(better) == 1 else 'score'} higher under the same preference."
        )
    return {
        "run": record.id,
        "env": record.env,
        "label": record.label,
        "episodes": episodes,
        "seed": seed,
        "notes": notes,
        "evaluations": [
            {
                "policy": i,
                "cache_file": str(evaluated[i].path),
                "cached": evaluated[i].cached,
                "mean": evaluated[i].result.mean,
            }
            for i in ids
        ],
        "replay": {
            a.id: f"v2f eval {record.id} --policy {a.id} --episodes {episodes} --seed {seed}"
            for a in explanation.alternatives
        },
        "explanation": explanation.model_dump(),
    }


def parameters_table(data: dict) -> Table:
    """The AV2f parameters used, per objective, and which were defaults."""
    exp = data["explanation"]
    params = exp["parameters"]
    table = Table(title="AV2f parameters (raw units)")
    table.add_column("")
    for o in exp["objectives"]:
        table.add_column(escape(o["short"]), justify="right")
    table.add_column("source")
    for key, option in (
        ("delta_v", "--delta-v"),
        ("max_v", "--max-v"),
        ("max_count", "--max-count"),
    ):
        cells = [str(x) if key == "max_count" else f"{x:.4g}" for x in params[key]]
        source = "default" if key in params["defaulted"] else "given"
        table.add_row(option, *cells, source)
    return table


def candidates_table(data: dict) -> Table:
    """The chosen policy and each alternative: evaluated values, deltas, utility."""
    exp = data["explanation"]
    table = Table(
        title=f"Evaluated policies ({data['episodes']} episodes from seed {data['seed']})"
    )
    table.add_column("policy")
    table.add_column("role")
    for o in exp["objectives"]:
        table.add_column(escape(o["short"]), justify="right")
    table.add_column("utility", justify="right")
    chosen = exp["chosen"]
    table.add_row(
        chosen["id"], "chosen", *(f"{v:.2f}" for v in chosen["values"]), f"{chosen['utility']:.2f}"
    )
    for a in exp["alternatives"]:
        cells = [f"{v:.2f} ({d:+.2f})" for v, d in zip(a["values"], a["deltas"], strict=True)]
        role = f"alternative for {a['objective_name']}"
        table.add_row(a["id"], role, *cells, f"{a['utility']:.2f}")
    table.caption = "mean undiscounted raw returns; (change against the chosen policy)"
    return table
