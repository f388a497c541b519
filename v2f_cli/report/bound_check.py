"""The bound, held against measurement: `v2f ccs RUN --against RUN ...`.

At each test weight w, AOLS's final bound claims that no policy reaches more than
V_US(w) = V*_S(w) + Delta(w) (:mod:`v2f_cli.ccs.bound`). That claim is set against the
best evaluated policy of any run given: its mean utility at w over its evaluation
episodes, with the standard error of that mean. A policy above the claim by more than
:data:`NOISE_SE` standard errors is a false bound.

Units. A test weight is given on the front-normalised objectives of the preset's
``front`` block, z = (v - reference) / span (raw units v); AOLS works on the run's
normalised objectives x = v / scale (``objective_scales`` in run.json). The two are
one affine map apart (:func:`to_run_units`), so each claim is computed at the matching
weight on x and reported, like the measurements, as w.z.

AOLS's final state is the last checkpoint's (the schedule's state) with the finish
replayed on it: the region lifted and the warm start's part-way policies that waited
offered to S (the checkpoint is written before the finish does both).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from pydantic import BaseModel
from rich.markup import escape
from rich.table import Table

from v2f_cli.errors import UserError
from v2f_cli.number_text import fixed, general, vector

if TYPE_CHECKING:
    from v2f_cli.ccs.aols import AOLS
    from v2f_cli.envs.presets import EnvPreset, FrontSpec
    from v2f_cli.registry.eval_cache import EvalResult
    from v2f_cli.registry.run_record import RunRecord
    from v2f_cli.registry.runs import RunFolder

#: A measurement this many standard errors above the claim contradicts it.
NOISE_SE = 2.0
#: The fewest evaluation episodes that give a standard error.
MIN_EPISODES = 2

Verdict = Literal["holds", "FALSE BOUND"]


@dataclass(frozen=True)
class RunUnits:
    """A front weight as the run sees it: w.z = factor * (weight . x) + constant."""

    weight: np.ndarray  # on x = v / scale, on the simplex
    factor: float  # > 0
    constant: float


def to_run_units(
    weight: np.ndarray, reference: np.ndarray, span: np.ndarray, scales: np.ndarray
) -> RunUnits:
    """A weight w on z = (v - reference) / span as a weight on x = v / scales:

        w.z = sum_i (w_i scale_i / span_i) x_i - sum_i w_i reference_i / span_i,

    the first sum renormalised to the simplex, its total carried as the factor."""
    w = np.asarray(weight, dtype=float)
    if np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"a test weight must be >= 0 and not all zero, got {w.tolist()}")
    span, scales = np.asarray(span, dtype=float), np.asarray(scales, dtype=float)
    a = w * scales / span
    factor = float(a.sum())
    constant = -float(np.sum(w * np.asarray(reference, dtype=float) / span))
    return RunUnits(a / factor, factor, constant)


@dataclass(frozen=True)
class Claim:
    """What the final bound says at one weight (run units): S's best and V_US."""

    best_s: float
    bound: float  # +inf where the bound is unbounded


def claims_at(aols: AOLS, weights: np.ndarray) -> list[Claim]:
    """V*_S and V_US at each row of ``weights`` (on the run's normalised objectives),
    with the explored weights, u' = V*_S(w') now, the solver slack and the caps exactly
    as AOLS computes its improvements at its corners."""
    from v2f_cli.ccs.bound import bounds_at
    from v2f_cli.ccs.corners import scalarised_max

    if not aols.members:
        raise ValueError("S is empty: the bound claims nothing")
    ws = np.atleast_2d(np.asarray(weights, dtype=float))
    S, W = aols.values, aols.explored_weights
    u = scalarised_max(S, W) if len(W) else np.zeros(0)
    best = scalarised_max(S, ws)
    bounds = bounds_at(ws, W, u, aols.solver_slack(u), aols.v_max)
    # V_US >= V*_S in exact arithmetic (every member meets every constraint)
    return [Claim(float(b), float(max(v, b))) for b, v in zip(best, bounds, strict=True)]


def final_aols(folder: RunFolder, record: RunRecord) -> AOLS:
    """AOLS as the run ended. The last checkpoint is written before the run's finish,
    so the finish is done again here by the schedule that did it in the run: the phases
    end (the region lifts) and the warm start's waiting policies are offered to S."""
    from v2f_cli.config import build_config
    from v2f_cli.envs.presets import get_preset
    from v2f_cli.learn.methods import method_of
    from v2f_cli.learn.schedule import AolsSchedule
    from v2f_cli.learn.trainer_state import load_trainer_checkpoint

    if record.status != "finished":
        raise UserError(
            f"run {record.id} has not finished (status {record.status}): "
            "its final bound is not known yet"
        )
    if not folder.last_checkpoint.is_file():
        raise UserError(f"run {record.id} has no checkpoint ({folder.last_checkpoint}) to read")
    _, state = load_trainer_checkpoint(folder.last_checkpoint)
    cfg = build_config(record.config)
    schedule = method_of(cfg.algo).schedule(cfg, get_preset(record.env))
    assert isinstance(schedule, AolsSchedule)  # check_against admits PPO_CCS runs only
    schedule.load_state_dict(state.schedule)
    if not schedule.aols.members and not state.waiting:
        raise UserError(f"run {record.id} has an empty CCS: its bound claims nothing")
    schedule.end_phases()
    scales = np.asarray(state.scales, dtype=float)
    for policy in state.waiting:
        raw = np.asarray(policy.raw)
        schedule.add_member(policy.name, raw, raw / scales, np.asarray(policy.weight))
    return schedule.aols


@dataclass(frozen=True)
class Measured:
    """One evaluated policy's utility at a weight: the mean over its episodes and the
    standard error of that mean."""

    run: str
    policy: str
    utility: float
    se: float


def measured_at(weight: np.ndarray, result: EvalResult, front: FrontSpec) -> Measured:
    """w.z per evaluation episode, its mean and standard error (sample std / sqrt(n))."""
    returns = np.asarray(result.returns, dtype=float)
    if len(returns) < MIN_EPISODES:
        raise ValueError(f"a standard error needs {MIN_EPISODES} episodes, got {len(returns)}")
    z = (returns - np.asarray(front.reference)) / np.asarray(front.span)
    u = z @ np.asarray(weight, dtype=float)
    se = float(u.std(ddof=1) / np.sqrt(len(u)))
    return Measured(result.run, result.policy, float(u.mean()), se)


def verdict(claim: float, measured: Measured) -> Verdict:
    """FALSE BOUND where the measured utility exceeds the claim by more than the noise."""
    return "FALSE BOUND" if measured.utility - claim > NOISE_SE * measured.se else "holds"


class BoundRow(BaseModel):
    """One test weight: the claim (w.z units) against the best measured policy there."""

    weight: list[float]  # on front-normalised objectives
    best_s: float  # V*_S(w): S's best, as the run measured it
    delta: float | None  # V_US - V*_S; None: infinite
    claim: float | None  # V_US(w); None: infinite (an unbounded bound claims nothing)
    run: str
    policy: str
    utility: float
    se: float
    verdict: Verdict


def bound_rows(
    aols: AOLS,
    scales: np.ndarray,
    front: FrontSpec,
    weights: np.ndarray,
    results: list[EvalResult],
) -> list[BoundRow]:
    """At each test weight: the claim of ``aols`` (a run with ``scales``) and the best
    of ``results`` (evaluations of any runs of the task) by mean utility."""
    if not results:
        raise ValueError("no evaluated policy to hold the bound against")
    rows = []
    for w in np.atleast_2d(np.asarray(weights, dtype=float)):
        units = to_run_units(w, np.asarray(front.reference), np.asarray(front.span), scales)
        (claim,) = claims_at(aols, units.weight)
        best_s = units.factor * claim.best_s + units.constant
        bound = units.factor * claim.bound + units.constant
        best = max((measured_at(w, r, front) for r in results), key=lambda m: m.utility)
        finite = bool(np.isfinite(bound))
        rows.append(
            BoundRow(
                weight=w.tolist(),
                best_s=best_s,
                delta=bound - best_s if finite else None,
                claim=bound if finite else None,
                run=best.run,
                policy=best.policy,
                utility=best.utility,
                se=best.se,
                verdict=verdict(bound, best),
            )
        )
    return rows


def check_against(record: RunRecord, preset: EnvPreset, others: list[RunRecord]) -> FrontSpec:
    """The preset's front block, once the runs are known to be comparable; else one line."""
    if preset.front is None:
        raise UserError(
            f"--against needs the preset of env '{record.env}' to have a front block (the "
            "reference and spans that put the test weights on one scale); it has none"
        )
    for other in others:
        if other.env != record.env:
            raise UserError(
                f"--against run {other.id} is on env '{other.env}', run {record.id} on "
                f"'{record.env}': the bound is held against runs of the same task only"
            )
    return preset.front


def bound_table(rows: list[BoundRow], shorts: list[str]) -> Table:
    """One row per test weight: the claim, the best measured policy, the verdict."""
    table = Table(title="The final bound against measurement (w.z, front-normalised)")
    table.add_column(f"test weight ({', '.join(escape(s) for s in shorts)})", justify="right")
    table.add_column("S's best", justify="right")
    table.add_column("Delta", justify="right")
    table.add_column("claim V_US", justify="right")
    table.add_column("best measured (run, snapshot)")
    table.add_column(f"utility +- {general(NOISE_SE)} SE", justify="right")
    table.add_column("verdict")
    for r in rows:
        table.add_row(
            vector(r.weight, 2),
            fixed(r.best_s, 4),
            "inf" if r.delta is None else fixed(r.delta, 4),
            "inf" if r.claim is None else fixed(r.claim, 4),
            f"{escape(r.run)}, {escape(r.policy)}",
            f"{fixed(r.utility, 4)} +- {fixed(NOISE_SE * r.se, 4)}",
            r.verdict,
        )
    table.caption = (
        "z = (v - reference) / span of the preset's front block; claim: AOLS's final "
        "optimistic bound, the best any policy could reach (S's best, as the run measured "
        f"it, plus Delta); FALSE BOUND: a policy above it by more than {general(NOISE_SE)} "
        "standard errors of its evaluation episodes"
    )
    return table


class ColumnBound(BaseModel):
    """A PPO_CCS column of `v2f compare`: its runs' final bounds held against every
    policy the table evaluated, at the test weights (:func:`bound_rows` per run)."""

    checked: int  # test weights x the column's runs
    false: int  # of them, a measured policy above the claim by more than the noise
    worst_excess: float | None  # max over them of measured utility - claim (w.z); None: no
    # finite claim


def column_bound(
    runs: list[tuple[RunFolder, RunRecord]],
    front: FrontSpec,
    weights: np.ndarray,
    results: list[EvalResult],
) -> ColumnBound | None:
    """The bound check of one column's runs; None where a run's final bound cannot be
    rebuilt (no checkpoint, no objective scales) or an evaluation is too short for a
    standard error: compare then leaves the cell empty rather than fail."""
    if any(len(r.returns) < MIN_EPISODES for r in results):
        return None
    rows: list[BoundRow] = []
    for folder, record in runs:
        if record.objective_scales is None:
            return None
        try:
            aols = final_aols(folder, record)
        except UserError:
            return None
        scales = np.asarray(record.objective_scales, dtype=float)
        rows += bound_rows(aols, scales, front, weights, results)
    excess = [r.utility - r.claim for r in rows if r.claim is not None]
    return ColumnBound(
        checked=len(rows),
        false=sum(r.verdict == "FALSE BOUND" for r in rows),
        worst_excess=max(excess) if excess else None,
    )


def column_bound_text(bound: ColumnBound | None, digits: int = 4) -> str:
    """A compare cell: ``3 of 5 (worst +0.4800)``; ``-`` where nothing was checked."""
    if bound is None:
        return "-"
    text = f"{bound.false} of {bound.checked}"
    if bound.worst_excess is not None:
        sign = "+" if bound.worst_excess >= 0 else ""
        text += f" (worst {sign}{fixed(bound.worst_excess, digits)})"
    return text
