"""Weight schedules: who decides each segment's weight, and what is learned from its result.

Paper Algorithm 3's outer loops made concrete. The budget (in PPO iterations)
is split into segments; at a segment's start the schedule gives the weight w
(on normalised objectives) that PPO scalarizes the advantages with, and at its
end it receives the value vector measured there. The trainer runs the same
loop for every method; the method is the schedule:

* :class:`FixedWeight`, single-objective PPO: one segment, one weight (e_k, the
  env's own reward, which is w proportional to the objective scales, or weights on
  the front figures' normalised objectives);
* :class:`AolsSchedule`, PPO_CCS: one phase per objective, each a run of
  ``segments_per_phase`` segments; AOLS sets row i of the IORM W inside R_i at
  each segment start and adds the measured vector to S at its end. Once the
  phases have ended AOLS looks at the whole simplex, so the run's final Delta_r
  bounds all of it. With ``warm_share`` a first segment trains under the user's
  preference before the phases, and with ``refine_share`` a last one trains the
  selected member under it (:func:`refine_weight`), outside AOLS.

A schedule's state (``state_dict``/``load_state_dict``) is JSON-able and part
of the trainer's checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from v2f_cli.ccs.aols import AOLS, AolsSummary
from v2f_cli.ccs.region import dominance_region
from v2f_cli.config import Reuse, WeightMode
from v2f_cli.registry.run_record import CcsPolicy, FinalBound

#: The snapshot of the untrained policy that ``initial_member`` offers S.
INITIAL_SNAPSHOT = "init"


def warm_snapshot(k: int) -> str:
    """The snapshot of the warm start's k-th policy part-way (``warm_members``), 1-based."""
    return f"warm{k}"


def is_warm_snapshot(name: str) -> bool:
    """Whether ``name`` is one of :func:`warm_snapshot`'s."""
    return name.startswith("warm") and name[4:].isdigit()


def warm_member_points(iterations: int, count: int) -> list[int]:
    """The warm start's iterations (1-based, counted within it) after which
    ``warm_members`` offers S its policy: ``count`` evenly spaced, before its end (the
    end is the segment's own value). Fewer where the warm start is too short."""
    points = {round(iterations * k / (count + 1)) for k in range(1, count + 1)}
    return sorted(p for p in points if 0 < p < iterations)


#: Two members whose w.V differ by less than this share are tied at w (a corner).
TIE_TOL = 1e-9

#: The optimistic bound caps each objective at the best value seen plus this share
#: of the spread seen (DESIGN.md: "the best seen plus a margin").
V_MAX_MARGIN = 0.25


#: What a segment is for: ``warm``, the warm start (``warm_share``): the first segment,
#: under the --prefer weight, its value offered to S like a phase segment's; ``phase``,
#: a segment of an objective's phase (or single-objective PPO's one segment);
#: ``refine``, the preference refinement (``refine_share``): the selected member trained
#: under the --prefer weight, its result the final policy, never a member of S.
SegmentKind = Literal["warm", "phase", "refine"]


@dataclass(frozen=True)
class Segment:
    kind: SegmentKind
    phase: int  # its phase's number: 0 for a warm start, then the objectives' in order
    index: int  # global segment number, 0-based
    iterations: int
    #: The objective whose IORM row a phase segment sets (its region R_i); None where a
    #: segment sets no row.
    objective: int | None = None


@dataclass(frozen=True)
class SegmentResult:
    """What a schedule made of a segment's measured value."""

    snapshot: str | None  # the value entered S: its policy is to be saved under this name
    summary: AolsSummary  # AOLS's state after the value was added


@dataclass(frozen=True)
class Front:
    """The schedule's CCS as it stands: S's policies, the IORM, AOLS's last Delta."""

    members: list[CcsPolicy] = field(default_factory=list)
    W: np.ndarray | None = None
    delta_max: float | None = None
    delta_r: float | None = None
    bound: FinalBound | None = None  # the corners behind the deltas


class WeightSchedule(Protocol):
    """What the trainer asks of a method (see the module docstring)."""

    segments: list[Segment]

    def describe(self, seg: Segment) -> str:
        """What the segment trains for, as the progress display names it."""
        ...

    def start_segment(self, seg: Segment, scales: np.ndarray) -> np.ndarray:
        """The weight (on the simplex, normalised objectives) to train ``seg`` under."""
        ...

    def start_policy(self, weight: np.ndarray) -> str | None:
        """The snapshot a segment under ``weight`` starts from, or None: go on from the
        policy as it is (policy reuse, ``--reuse``)."""
        ...

    def end_phases(self) -> None:
        """The phases have ended: from now on the CCS's bound covers the whole simplex."""
        ...

    def end_segment(
        self, seg: Segment, weight: np.ndarray, raw: np.ndarray, value: np.ndarray
    ) -> SegmentResult | None:
        """Receive the raw and normalised values measured at the end of ``seg``;
        None when the schedule keeps no CCS."""
        ...

    def add_member(
        self, snapshot: str, raw: np.ndarray, value: np.ndarray, weight: np.ndarray | None
    ) -> SegmentResult | None:
        """Offer S a policy measured without exploring a weight: the untrained one
        (``initial_member``, ``weight`` None) or the warm start part-way
        (``warm_members``, the weight it trains under); None when the schedule keeps no
        CCS."""
        ...

    def iorm(self) -> np.ndarray | None:
        """The IORM W to log after every iteration, or None (no IORM)."""
        ...

    def front(self) -> Front: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


# ---------------------------------------------------------------- the plan


def split_evenly(total: int, parts: int) -> list[int]:
    """``total`` items in ``parts`` near-equal runs, larger first; empty runs dropped."""
    base, extra = divmod(total, parts)
    return [n for n in [base + (i < extra) for i in range(parts)] if n > 0]


def phase_iterations(total: int, shares: list[float]) -> list[int]:
    """Iterations per phase in proportion to ``shares`` (largest remainders get the rest),
    none below one: a phase whose proportional part is under one iteration gets exactly
    one, and the other phases share what is left in proportion. Where every part is at
    least one, this is plain proportional rounding. Needs ``total >= len(shares)``."""
    if total < len(shares):
        raise ValueError(f"{total} iterations cannot give {len(shares)} phases one each")
    counts = np.zeros(len(shares), dtype=int)
    free = np.ones(len(shares), dtype=bool)  # the phases still shared in proportion
    shares_arr = np.asarray(shares, dtype=float)
    while True:
        left = total - int(counts[~free].sum())
        exact = np.where(free, left * shares_arr / shares_arr[free].sum(), 0.0)
        under = free & (exact < 1)
        if not under.any():
            break
        counts[under] = 1
        free &= ~under
    counts[free] = np.floor(exact[free]).astype(int)
    remainders = np.where(free, exact - counts, -1.0)
    order = np.argsort(-remainders, kind="stable")
    counts[order[: total - counts.sum()]] += 1
    return counts.tolist()


def smallest_plan(phases: int, warm_share: float = 0.0, refine_share: float = 0.0) -> int:
    """The fewest iterations :func:`plan_segments` can plan: one per phase, and one for
    each positive share (the warm start, the refinement)."""
    return phases + (warm_share > 0) + (refine_share > 0)


def plan_segments(
    total_iterations: int,
    order: list[int],
    shares: list[float],
    segments_per_phase: int,
    refine_share: float = 0.0,
    warm_share: float = 0.0,
) -> list[Segment]:
    """The warm-start segment (``warm_share`` of the iterations), the phases' segments in
    ``order``, then the refinement segment (``refine_share``).

    Each share is rounded and gives at least one iteration when positive. Every phase
    gets at least one iteration, so at least one segment (:func:`phase_iterations`): where
    the rounded shares leave the phases fewer iterations than there are phases, the
    refinement yields what they lack first, then the warm start, each down to one
    iteration. A budget under :func:`smallest_plan` is a ValueError (``PPOCCS.validate``
    refuses it first). ``Segment.phase`` is the position in ``order``, plus one after a
    warm start (phase 0).
    """
    smallest = smallest_plan(len(order), warm_share, refine_share)
    if total_iterations < smallest:
        raise ValueError(f"{total_iterations} iterations, and the plan needs {smallest}")
    warm = _share_iterations(total_iterations, warm_share)
    refine = _share_iterations(total_iterations, refine_share)
    lacking = max(0, len(order) - (total_iterations - warm - refine))
    refine, lacking = _yield(refine, lacking)
    warm, lacking = _yield(warm, lacking)
    phases = total_iterations - warm - refine
    first = 1 if warm else 0
    segments: list[Segment] = []
    if warm:
        segments.append(Segment("warm", 0, 0, warm))
    counts = phase_iterations(phases, shares)
    for k, (objective, iters) in enumerate(zip(order, counts, strict=True)):
        for n in split_evenly(iters, segments_per_phase):
            segments.append(Segment("phase", first + k, len(segments), n, objective))
    if refine:
        segments.append(Segment("refine", first + len(order), len(segments), refine))
    return segments


def _share_iterations(total: int, share: float) -> int:
    """``share`` of ``total`` iterations, rounded, at least one when the share is
    positive."""
    return max(1, round(total * share)) if share > 0 else 0


def _yield(iterations: int, lacking: int) -> tuple[int, int]:
    """A share's iterations after it gives the phases up to ``lacking`` of them, keeping
    one (a positive share keeps its segment); and what the phases still lack."""
    given = min(lacking, max(0, iterations - 1))
    return iterations - given, lacking - given


def refine_weight(preference: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """A preference p on raw values (--prefer; --algo ppo's --objective) as a weight on
    the objectives training sees, r_i / s_i (s: the run's objective scales):
    p.r = sum_i (p_i s_i)(r_i / s_i), so w is p * s, scaled to sum 1 in absolute value
    (the scalarized advantages are normalised per minibatch, so only the direction
    matters)."""
    w = np.asarray(preference, dtype=float) * np.asarray(scales, dtype=float)
    total = np.abs(w).sum()
    if total == 0:
        raise ValueError("the preference weights are all zero")
    return w / total


# ---------------------------------------------------------------- single-objective PPO


class FixedWeight:
    """Single-objective PPO: the whole budget is one segment under one weight."""

    def __init__(self, iterations: int, preference: np.ndarray, label: str):
        self.segments = [Segment("phase", 0, 0, iterations)]  # no IORM to set a row of
        # Weights on raw values (envs/preference.py: objective_preference): ones for the
        # env's own scalar reward, e_k for objective k, w_i / span_i for weights w on
        # the front figures' normalised objectives.
        self.preference = np.asarray(preference, dtype=float)
        self.label = label

    def describe(self, seg: Segment) -> str:
        return self.label

    def start_segment(self, seg: Segment, scales: np.ndarray) -> np.ndarray:
        """The preference as a weight on scaled objectives (:func:`refine_weight`): the
        env reward's is s / sum(s), objective k's is e_k."""
        return refine_weight(self.preference, scales)

    def start_policy(self, weight: np.ndarray) -> None:
        return None

    def end_phases(self) -> None:
        pass

    def end_segment(self, seg, weight, raw, value) -> None:
        return None

    def add_member(self, snapshot, raw, value, weight) -> None:
        return None

    def iorm(self) -> None:
        return None

    def front(self) -> Front:
        return Front()

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


# ---------------------------------------------------------------- PPO_CCS


def optimistic_caps(values: np.ndarray) -> np.ndarray:
    """Per-objective v_max from every value measured so far."""
    best, worst = values.max(axis=0), values.min(axis=0)
    spread = np.maximum(best - worst, 0.1 * np.abs(best))
    return best + V_MAX_MARGIN * np.maximum(spread, 1e-3)


class AolsSchedule:
    """PPO_CCS: phases of segments; AOLS sets W[i] at each segment start (paper Alg. 3).

    ``mode``: ``marginal`` (AOLS, the paper's method), ``corner`` (the corner
    weights in turn, no optimistic bound) or ``fixed`` (W stays the identity).
    ``reuse``: ``last`` (the one actor carries over) or ``best`` (a segment
    starts from the member of S that is best for its weight).
    """

    def __init__(
        self,
        segments: list[Segment],
        objective_names: list[str],
        mode: WeightMode,
        epsilon: float,
        reuse: Reuse,
        preference: np.ndarray | None = None,
    ):
        self.segments = segments
        self.names = objective_names
        self.preference = preference  # raw-value weights, for the refinement segment
        self.n = len(objective_names)
        self.mode = mode
        self.reuse = reuse
        self.aols = AOLS(self.n, epsilon=epsilon, mode="corner" if mode == "corner" else "marginal")
        self.W = np.eye(self.n)

    def describe(self, seg: Segment) -> str:
        if seg.objective is None:
            return "prefer" if seg.kind == "warm" else seg.kind
        return self.names[seg.objective]

    def start_segment(self, seg: Segment, scales: np.ndarray) -> np.ndarray:
        """Row W[i] for phase i's objective: AOLS inside R_i (first e_i, then the
        marginal weight; a converged phase keeps its last weight). The warm-start and
        refinement segments train under the preference instead, and leave W as it is."""
        if seg.objective is None:  # the warm start or the refinement
            if self.preference is None:
                raise ValueError("a warm-start or refinement segment needs the preference")
            return refine_weight(self.preference, scales)
        i = seg.objective
        if self.mode == "fixed":
            return self.W[i].copy()
        self.aols.set_region(dominance_region(i, self.n))
        w = self.aols.next_weight()
        if w is not None:
            self.W[i] = w
        return self.W[i].copy()

    def end_phases(self) -> None:
        """AOLS over the whole simplex from now on: S is the partial CCS of all of it, so
        the run's final Delta_r, corners and marginal weight are the simplex's, not the
        last phase's region's. Once: lifting it again would only drop AOLS's cache."""
        if self.aols.region is not None:
            self.aols.set_region(None)

    def start_policy(self, weight: np.ndarray) -> str | None:
        """``best``: the member of S with the highest w.V (normalised values; the first
        of equals), as in OLS with policy reuse (Roijers 2016; Mossalam et al. 2016).

        The untrained policy (``initial_member``) goes on only where it is best by more
        than float rounding: a corner weight is where two members tie, and at the
        corner between the stander and a runner a few iterations make the runner
        cheaper, but never teach the stander to run."""
        if self.reuse != "best" or not self.aols.members:
            return None
        policies = [CcsPolicy.model_validate(m.label) for m in self.aols.members]
        scores = [float(np.dot(weight, m.value)) for m in self.aols.members]
        best = int(np.argmax(scores))  # the first of equals
        if policies[best].weight is None:
            tied = scores[best] - TIE_TOL * max(1.0, abs(scores[best]))
            trained = [k for k, p in enumerate(policies) if p.weight is not None]
            best = next((k for k in trained if scores[k] >= tied), best)
        return policies[best].snapshot

    def end_segment(
        self, seg: Segment, weight: np.ndarray, raw: np.ndarray, value: np.ndarray
    ) -> SegmentResult | None:
        if seg.kind == "refine":  # the refined policy is reported beside the CCS, not in S
            return None
        snapshot = f"seg{seg.index:03d}"
        policy = CcsPolicy(snapshot=snapshot, raw=raw.tolist(), weight=weight.tolist())
        # AOLS keeps labels as plain JSON data (its state is serialised as such).
        entered = self.aols.add_solution(weight, value, label=policy.model_dump())
        self.aols.set_v_max(optimistic_caps(self._measured()))
        return SegmentResult(snapshot if entered else None, self.aols.summary())

    def add_member(
        self, snapshot: str, raw: np.ndarray, value: np.ndarray, weight: np.ndarray | None
    ) -> SegmentResult:
        """Offer S a policy that explores no weight (the untrained one, or the warm start
        part-way): it is no evidence about the bound, only a candidate member."""
        label = None if weight is None else weight.tolist()
        policy = CcsPolicy(snapshot=snapshot, raw=raw.tolist(), weight=label)
        entered = self.aols.add_member(value, label=policy.model_dump())
        self.aols.set_v_max(optimistic_caps(self._measured()))
        return SegmentResult(snapshot if entered else None, self.aols.summary())

    def _measured(self) -> np.ndarray:
        """Every value measured so far: the explored weights', and the members' (the
        untrained policy's and the warm start's part-way are measured without exploring
        a weight)."""
        values = [e.value for e in self.aols.explored] + [m.value for m in self.aols.members]
        return np.array(values)

    def iorm(self) -> np.ndarray:
        return self.W

    def front(self) -> Front:
        members = [CcsPolicy.model_validate(m.label) for m in self.aols.members]
        s = self.aols.summary()
        bound = FinalBound(**s.model_dump(include=set(FinalBound.model_fields)))
        return Front(members, self.W.copy(), s.delta_max, s.delta_r, bound)

    def state_dict(self) -> dict:
        return {"W": self.W.tolist(), "aols": self.aols.to_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.W = np.asarray(state["W"], dtype=float)
        self.aols = AOLS.from_dict(state["aols"])
