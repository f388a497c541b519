"""Who picks the weight a segment trains under: AOLS (the paper), or a fixed weight.

PPO_CCS asks AOLS for objective i's row of the IORM inside R_i at the start of
each segment and hands it the measured value vector at the end. The
single-objective baseline is the same learner with one fixed weight.
"""

from __future__ import annotations

import numpy as np

from v2f_cli.ccs.aols import AOLS
from v2f_cli.ccs.region import dominance_region

#: The optimistic bound caps each objective at the best value seen plus this share
#: of the spread seen (DESIGN.md: "the best seen plus a margin").
V_MAX_MARGIN = 0.25


def optimistic_caps(values: np.ndarray) -> np.ndarray:
    """Per-objective v_max from every value measured so far."""
    best, worst = values.max(axis=0), values.min(axis=0)
    spread = np.maximum(best - worst, 0.1 * np.abs(best))
    return best + V_MAX_MARGIN * np.maximum(spread, 1e-3)


class WeightPicker:
    """Sets W[i] at each segment start and records each segment's result."""

    def __init__(self, n_objectives: int, mode: str, epsilon: float):
        self.n = n_objectives
        self.mode = mode  # marginal | corner | fixed
        aols_mode = "corner" if mode == "corner" else "marginal"
        self.aols = AOLS(n_objectives, epsilon=epsilon, mode=aols_mode)
        self.W = np.eye(n_objectives)

    def start_segment(self, objective: int) -> np.ndarray:
        """The row W[objective] to train under now (AOLS inside R_objective)."""
        if self.mode == "fixed":
            return self.W[objective].copy()
        self.aols.set_region(dominance_region(objective, self.n))
        w = self.aols.next_weight()
        if w is not None:  # None: this phase has converged and keeps its last weight
            self.W[objective] = w
        return self.W[objective].copy()

    def end_segment(self, weight: np.ndarray, value: np.ndarray, label: dict) -> bool:
        """Give AOLS the measured (normalised) value; True if it entered S."""
        entered = self.aols.add_solution(weight, value, label=label)
        self.aols.set_v_max(optimistic_caps(np.array([e.value for e in self.aols.explored])))
        return entered

    def state(self) -> dict:
        return {"W": self.W.tolist(), "aols": self.aols.to_dict()}

    def load(self, state: dict) -> None:
        self.W = np.asarray(state["W"], dtype=float)
        self.aols = AOLS.from_dict(state["aols"])
