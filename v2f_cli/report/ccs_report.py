"""`v2f ccs RUN`: the CCS a PPO_CCS run found, read from its log and run record.

Everything comes from the run folder: the last ``/ccs`` record holds S (each
member's snapshot, measured raw values, normalised values and the weight it was
trained under), the corner weights with their improvements, the marginal weight
and Delta_r; the earlier ``/ccs`` records give Delta_r over training; ``/iorm``
gives W after every iteration; run.json gives the preference and the selected
policy. ``None`` in improvements and Delta_r means infinite (an unbounded
optimistic value before every extreme weight has been explored).
"""

from __future__ import annotations

import numpy as np
from rich.markup import escape
from rich.table import Table

from v2f_cli.envs.presets import EnvPreset, get_preset
from v2f_cli.errors import UserError
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.records import TOPIC_CCS, TOPIC_IORM, CcsRecord, IormRecord
from v2f_cli.learn.schedule import is_warm_snapshot
from v2f_cli.number_text import fixed, vector
from v2f_cli.registry.eval_cache import Evaluated
from v2f_cli.registry.mcap_log import read_log
from v2f_cli.registry.run_record import FinalBound, RunRecord
from v2f_cli.registry.runs import RunFolder, shown_status
from v2f_cli.report.bound_text import bound_meaning, delta_max_text, delta_r_note, delta_r_text
from v2f_cli.report.corner_table import corner_weights_table
from v2f_cli.report.front import FrontScale, front_quality, front_scale, scale_note


def no_ccs_message(record: RunRecord) -> str:
    return (
        f"run {record.id} is single-objective PPO ({record.label}): it has no CCS; "
        "'v2f eval' and 'v2f explain' describe its final policy"
    )


def ccs_run_data(folder: RunFolder, record: RunRecord) -> dict:
    """S, corners, improvements, marginal weight, Delta_r history and W history, as data."""
    if not method_of(record.algo).has_ccs:
        raise UserError(no_ccs_message(record))
    history: list[CcsRecord] = []
    iorm: list[IormRecord] = []
    for m in read_log(folder.log_path, [TOPIC_CCS, TOPIC_IORM]):
        if m.topic == TOPIC_CCS:
            history.append(CcsRecord.model_validate(m.data))
        else:
            iorm.append(IormRecord.model_validate(m.data))
    if not history:
        raise UserError(
            f"run {record.id} has no CCS records yet (status {shown_status(record)}): "
            "its first segment has not ended"
        )
    last = history[-1]
    preset = get_preset(record.env)
    summary = record.summary
    preference = summary.preference
    # The run's own ranking (held-out replays when it selected by evaluation).
    ranked = {m.snapshot: m for m in summary.ccs}
    members = []
    for member in last.members:
        policy = member.label
        training = None if preference is None else float(np.dot(preference, policy.raw))
        kept = ranked.get(policy.snapshot)
        entry = {
            "snapshot": policy.snapshot,
            "raw": policy.raw,
            "value": member.value,
            "weight": policy.weight,
            "utility": training if kept is None else kept.utility,
            "utility_training": training,
            "selected": policy.snapshot == summary.selected,
        }
        members.append(entry)
    # A finished run's bound is over the whole simplex; an unfinished one shows its last
    # record's, over the region of the phase it was in.
    final = summary.final_bound
    corners, deltas = (last, last) if final is None else (final, summary)
    bound = {key: getattr(corners, key) for key in FinalBound.model_fields} | {
        "delta_max": deltas.delta_max,
        "delta_r": deltas.delta_r,
        "bound_over": "region" if final is None else "simplex",
    }
    return {
        "run": record.id,
        "env": record.env,
        "label": record.label,
        "status": shown_status(record),
        "objectives": preset.objective_names,
        "shorts": preset.vocabulary.shorts,
        "objective_scales": record.objective_scales,
        "preference": preference,
        "selected": summary.selected,
        "refined": None if summary.refined is None else summary.refined.model_dump(),
        "members": members,
        "value_by": record.config["value_by"],  # what measured the values in S
        "value_episodes": record.config["value_episodes"],
        **bound,
        "step": last.step,
        "episodes": last.episodes,
        "history": [
            h.model_dump(
                include={
                    "step",
                    "episodes",
                    "phase",
                    "segment",
                    "weight",
                    "measured_raw",
                    "entered",
                    "snapshot",
                    "offered",
                    "delta_max",
                    "delta_r",
                }
            )
            for h in history
        ],
        "iorm": [r.model_dump() for r in iorm],
    }


def front_data(
    preset: EnvPreset, evaluated: dict[str, Evaluated], episodes: int, seed: int
) -> dict:
    """Front quality of the run's evaluated policies (its CCS members, the selected one
    and the refined one)."""
    values = np.asarray([e.result.mean for e in evaluated.values()])
    scale = front_scale(preset, values)
    return {
        "evaluated": list(evaluated),
        "episodes": episodes,
        "seed": seed,
        "scale": scale.model_dump(),
        **front_quality(values, scale).model_dump(),
    }


def _num(x: float | None, digits: int = 4) -> str:
    return "inf" if x is None else fixed(x, digits)


def _vec(xs: list[float], digits: int = 3) -> str:
    return vector(xs, digits)


def kept_values(data: dict) -> str:
    """Which returns the values S keeps are the mean of (what AOLS got at a segment's end)."""
    if data.get("value_by") == "eval":
        from v2f_cli.learn.selection import VALUE_SEED  # torch: only for such runs

        return (
            f"of {data['value_episodes']} deterministic replays from seed {VALUE_SEED}, "
            "value_by = eval"
        )
    return "of the training episodes that ended in its last iteration"


def members_table(data: dict) -> Table:
    """S: one row per member, raw measured values, the weight it was trained under."""
    table = Table(title=f"S, the CCS of {data['run']}: {len(data['members'])} policies")
    table.add_column("snapshot")
    for short in data["shorts"]:
        table.add_column(escape(short), justify="right")
    table.add_column("trained under w", justify="right")
    table.add_column("utility", justify="right")
    for m in data["members"]:
        name = f"{m['snapshot']} (selected)" if m["selected"] else m["snapshot"]
        table.add_row(
            name,
            *(fixed(v) for v in m["raw"]),
            "untrained" if m["weight"] is None else _vec(m["weight"]),
            "-" if m["utility"] is None else fixed(m["utility"]),
        )
    measured = kept_values(data)
    untrained = [m["snapshot"] for m in data["members"] if m["weight"] is None]
    if untrained:  # initial_member: measured before training, like a segment's end
        measured += f"; {', '.join(untrained)}: the untrained policy, before training"
    part_way = [m["snapshot"] for m in data["members"] if is_warm_snapshot(m["snapshot"])]
    if part_way:  # warm_members: the warm start part-way, measured as it went on
        measured += f"; {', '.join(part_way)}: the warm start part-way, no weight explored"
    table.caption = (
        f"raw values measured at the segment's end (mean undiscounted returns {measured}); "
        "utility: what the run ranked by (held-out deterministic replays, or these values) "
        f"under the preference {_vec(data['preference'] or [], 2)}"
    )
    return table


def corners_table(data: dict) -> Table:
    """Corner weights of V*_S with AOLS's improvement at each; the marginal one marked."""
    mw = data["marginal_weight"]
    weights = data["corner_weights"]
    marks = ["marginal" if mw is not None and np.allclose(w, mw) else "" for w in weights]
    improvements = [_num(x, 5) for x in data["improvements"]]
    return corner_weights_table(
        f"Corner weights {bound_scope(data)} (normalised objectives)",
        data["shorts"],
        weights,
        {"improvement": improvements, "": marks},
    )


def history_table(data: dict) -> Table:
    """Delta_r at every segment end (the paper's Figure 2 as numbers)."""
    table = Table(title="Delta_r over training (at each segment end)")
    for col in ("episodes", "step", "phase", "segment", "trained under w", "entered S", "Delta_r"):
        table.add_column(col, justify="left" if col in ("trained under w",) else "right")
    for h in data["history"]:
        table.add_row(
            str(h["episodes"]),
            str(h["step"]),
            str(h["phase"]),
            str(h["segment"]) if h.get("offered") is None else f"{h['segment']} ({h['offered']})",
            _vec(h["weight"]),
            h["snapshot"] or "no",
            _num(h["delta_r"]),
        )
    table.caption = (
        "Delta_r: inside the phase's region R_i for a phase's segments, over the whole "
        "simplex otherwise; inf: the optimistic bound is still unbounded"
    ) + (
        "; segment (warmK): the warm start's policy part-way, offered once the phases ended"
        if any(h.get("offered") for h in data["history"])
        else ""
    )
    return table


def summary_lines(data: dict) -> list[str]:
    mw = data["marginal_weight"]
    front = data.get("front")
    if front is None:
        quality = (
            "front quality: none (the run has no finished CCS to evaluate)"
            if data["status"] == "finished"
            else "front quality: once the run has finished (it evaluates the final CCS)"
        )
    else:
        quality = (
            f"front quality of {front['policies']} "
            f"evaluated policies ({front['episodes']} episodes from seed {front['seed']}): "
            f"hypervolume {fixed(front['hypervolume'], 4)}, expected utility "
            f"{fixed(front['expected_utility'], 4)}; {scale_note(FrontScale(**front['scale']))}"
        )
    return [
        f"{bound_scope(data)}: marginal weight {'none' if mw is None else _vec(mw, 4)}; "
        f"Delta_max {delta_max_text(data['delta_max'])}; "
        f"Delta_r {delta_r_text(data['delta_r'])}",
        bound_meaning(data["delta_max"], data.get("bound_over") == "simplex", data["converged"]),
        *delta_r_note(data["delta_max"], data["delta_r"]),
        f"selected policy {data['selected'] or 'none yet'}",
        *refined_lines(data.get("refined"), data["selected"]),
        quality,
    ]


def bound_scope(data: dict) -> str:
    """Which weights the shown corners and Delta bound."""
    if data.get("bound_over") == "simplex":
        return "over the whole simplex"
    return "at the last record, inside its phase's region"


def refined_lines(refined: dict | None, selected: str | None) -> list[str]:
    """The preference refinement's policy, which is reported beside S, not in it."""
    if refined is None:
        return []
    chosen = "selected" if refined["snapshot"] == selected else "not selected"
    start = refined["start"] or "the policy as it was"
    return [
        f"refined policy {refined['snapshot']} ({chosen}): {start} trained "
        f"{refined['steps']:,} more steps under the preference; utility "
        f"{fixed(refined['utility'])} by the rule S was ranked by (not a member of S)"
    ]
