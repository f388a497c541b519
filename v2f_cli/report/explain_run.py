"""`v2f explain RUN`: AV2f over a run's evaluated CCS members, then the sentences.

The chosen policy is the run's selected one (run.json ``summary.selected``);
the candidates are the CCS members that run.json lists, each replayed by
`v2f eval` (missing evaluations are run first and cached). Every number in the
explanation is an evaluated mean return or a measured behaviour (speed,
distance, episode length, falls), so each alternative names a snapshot that
``v2f eval RUN --policy SNAPSHOT`` replays with the same numbers. The
preference is run.json's ``summary.preference`` (weights on raw values). The
notes say how the run chose its policy, from what run.json recorded.

A single-objective PPO run has no CCS: its final policy is described alone.
"""

from __future__ import annotations

import numpy as np
from rich.markup import escape
from rich.table import Table

from v2f_cli.envs.preference import preference_weights
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.errors import UserError
from v2f_cli.explain.alternatives import ExplainInputError, tolerance
from v2f_cli.explain.noise import difference_noise
from v2f_cli.explain.templates import explain
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.selection import SELECTION_SEED, VALUE_SEED
from v2f_cli.number_text import fixed, general, signed
from v2f_cli.registry.eval_cache import Evaluated
from v2f_cli.registry.run_record import RunRecord
from v2f_cli.report.eval_table import behaviour_of


def higher_scoring(
    evaluated: dict[str, Evaluated], chosen: str, preference: np.ndarray
) -> tuple[list[str], list[str]]:
    """The policies that score higher than ``chosen`` under the preference: by more than
    the evaluation noise (or noise unknown), and by less."""
    mine = np.asarray(evaluated[chosen].result.returns) @ preference
    better: list[str] = []
    close: list[str] = []
    for name, e in evaluated.items():
        if name == chosen:
            continue
        theirs = np.asarray(e.result.returns) @ preference
        gap = float(theirs.mean() - mine.mean())
        if gap <= tolerance(max(abs(float(theirs.mean())), abs(float(mine.mean())))):
            continue
        noise = difference_noise(theirs, mine)
        (close if noise is not None and gap < float(noise) else better).append(name)
    return better, close


def selection_note(
    record: RunRecord, chosen: str, better: list[str], episodes: int, seed: int
) -> str:
    """Why the run chose ``chosen`` although ``better`` score higher on these episodes:
    the reason that holds, read from what run.json recorded."""
    names = ", ".join(better)
    scores = "scores" if len(better) == 1 else "score"
    here = f"replayed on these {episodes} episodes from seed {seed}, {names} {scores} higher"
    by = record.summary.selected_by
    if by == "eval":
        n = int(record.config["select_episodes"])
        recorded = {m.snapshot: m.utility_selection for m in record.summary.ccs}
        if record.summary.refined is not None:
            recorded[record.summary.refined.snapshot] = record.summary.refined.utility_selection
        shown = [
            f"{name} {fixed(utility)}"
            for name in [chosen, *better]
            if (utility := recorded.get(name)) is not None
        ]
        utilities = f" (utilities there: {', '.join(shown)})" if shown else ""
        if (n, SELECTION_SEED) == (episodes, seed):
            return (
                f"The run selected {chosen} on these same {n} episodes from seed {seed}"
                f"{utilities}; {here}, so the replays no longer match the recorded selection "
                "(the snapshot, v2f or a simulator library changed since)."
            )
        return (
            f"The run selected {chosen} by deterministic replays of {n} other episodes (from "
            f"seed {SELECTION_SEED}){utilities}; {here}: the two sets of episodes rank them "
            "differently."
        )
    if by == "training" and record.config["value_by"] == "eval":
        return (
            f"The run selected {chosen} by the values S holds (select_by = training), which "
            f"are replays on other episodes (value_by = eval, from seed {VALUE_SEED}); "
            f"{here}: the two sets of episodes rank them differently."
        )
    if by == "training":
        return (
            f"The run selected {chosen} by the returns its stochastic policy measured during "
            f"training (select_by = training); {here} with deterministic actions."
        )
    if by == "final policy":
        return (
            f"The run reported its final policy {chosen}: it kept no CCS member to select "
            f"from; {here}."
        )
    return f"run.json does not record how {chosen} was selected; {here}."


def explanation_data(
    record: RunRecord,
    preset: EnvPreset,
    chosen: str,
    evaluated: dict[str, Evaluated],
    episodes: int,
    seed: int,
    delta_v: list[float] | None = None,
    max_v: list[float] | None = None,
    max_count: list[float] | None = None,
) -> dict:
    """The explanation of ``chosen`` against the other evaluated policies, with where
    each number came from. ``evaluated`` holds the CCS members in run.json's order
    (and ``chosen``)."""
    ids = list(evaluated)
    members = record.summary.ccs_snapshots
    notes = []
    if not method_of(record.algo).has_ccs:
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
    refined = record.summary.refined
    if refined is not None and refined.snapshot in ids:
        start = refined.start or "the policy as it was"
        role = "the chosen policy" if refined.snapshot == chosen else "an alternative here"
        notes.append(
            f"{refined.snapshot} is the preference refinement ({role}): {start} trained "
            f"{refined.steps:,} more steps under the preference. It is not a member of the "
            "CCS that AOLS found."
        )
    preference = record.summary.preference
    if preference is None:
        prefer = str(record.config["prefer"])
        preference = preference_weights(preset, prefer).tolist()
        notes.append(
            f"run.json records no preference; this uses --prefer {prefer} from its config."
        )
    values = [evaluated[i].result.mean for i in ids]
    behaviours = {i: behaviour_of(evaluated[i].result) for i in ids}
    try:
        explanation = explain(
            preset.vocabulary,
            chosen,
            evaluated[chosen].result.mean,
            values,
            ids,
            preference,
            delta_v=delta_v,
            max_v=max_v,
            max_count=max_count,
            spec=preset.behaviour,
            behaviours=behaviours,
            episode_returns={i: evaluated[i].result.returns for i in ids},
        )
    except ExplainInputError as err:
        raise UserError(f"cannot explain run {record.id}: {err}") from None
    better, close = higher_scoring(evaluated, chosen, np.asarray(preference, dtype=float))
    if better:
        notes.append(selection_note(record, chosen, better, episodes, seed))
    if close:
        names = ", ".join(close)
        notes.append(
            f"On these episodes {names} {'scores' if len(close) == 1 else 'score'} higher than "
            f"{chosen} by less than the evaluation noise: they cannot be told apart."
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
                "behaviour": behaviours[i].model_dump(),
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
        cells = [str(x) if key == "max_count" else general(x) for x in params[key]]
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
        chosen["id"], "chosen", *(fixed(v) for v in chosen["values"]), fixed(chosen["utility"])
    )
    for a in exp["alternatives"]:
        cells = [f"{fixed(v)} ({signed(d)})" for v, d in zip(a["values"], a["deltas"], strict=True)]
        role = f"alternative for {a['objective_name']}"
        table.add_row(a["id"], role, *cells, fixed(a["utility"]))
    table.caption = "mean undiscounted raw returns; (change against the chosen policy)"
    return table
