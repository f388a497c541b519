"""Paper Algorithm 3's outer loops made concrete: phases of segments of iterations.

The budget (in PPO iterations) is split into I phases, one per objective, by
``phase_shares``. Each phase is split into ``segments_per_phase`` segments of
near-equal length; AOLS picks one weight per segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Segment:
    phase: int  # position in the phase order
    objective: int  # the objective whose region this phase trains in
    index: int  # global segment number, 0-based
    iterations: int


def split_evenly(total: int, parts: int) -> list[int]:
    """``total`` items in ``parts`` near-equal runs, larger first; empty runs dropped."""
    base, extra = divmod(total, parts)
    return [n for n in [base + (i < extra) for i in range(parts)] if n > 0]


def phase_iterations(total: int, shares: list[float]) -> list[int]:
    """Iterations per phase in proportion to ``shares`` (largest remainders get the rest)."""
    shares_arr = np.asarray(shares, dtype=float)
    exact = total * shares_arr / shares_arr.sum()
    counts = np.floor(exact).astype(int)
    order = np.argsort(-(exact - counts), kind="stable")
    counts[order[: total - counts.sum()]] += 1
    return counts.tolist()


def plan_segments(
    total_iterations: int, order: list[int], shares: list[float], segments_per_phase: int
) -> list[Segment]:
    segments: list[Segment] = []
    for phase, (objective, iters) in enumerate(
        zip(order, phase_iterations(total_iterations, shares), strict=True)
    ):
        for n in split_evenly(iters, segments_per_phase):
            segments.append(Segment(phase, objective, len(segments), n))
    return segments
