"""Regions of the weight simplex: extra half-spaces ``A w <= b``.

The learner trains phase i on objective i's region R_i = {w : w_i >= w_j for all j}
(DESIGN.md, "Schedule"), so corner weights, extreme weights and the marginal weight
must all be computable inside such a region. A region is only the extra half-spaces;
the simplex itself (w >= 0, sum w = 1) is always implied.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: How far outside a half-space a weight may lie and still count as inside it.
REGION_TOL = 1e-9


@dataclass(frozen=True)
class Region:
    """The half-spaces ``A @ w <= b`` cut from the simplex, with ``A`` of shape (m, I)."""

    A: np.ndarray
    b: np.ndarray

    def __post_init__(self) -> None:
        A = np.atleast_2d(np.asarray(self.A, dtype=float))
        b = np.atleast_1d(np.asarray(self.b, dtype=float))
        if A.ndim != 2 or b.shape != (A.shape[0],):
            raise ValueError(
                f"region needs A of shape (m, I) and b of shape (m,), got {A.shape} and {b.shape}"
            )
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise ValueError("region half-spaces must be finite")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)

    @property
    def n_objectives(self) -> int:
        return int(self.A.shape[1])

    def contains(self, w: np.ndarray, tol: float = REGION_TOL) -> bool:
        """Whether ``w`` satisfies every extra half-space (the simplex is not checked)."""
        return bool(np.all(self.A @ np.asarray(w, dtype=float) <= self.b + tol))

    def to_dict(self) -> dict:
        return {"A": self.A.tolist(), "b": self.b.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> Region:
        return cls(np.asarray(data["A"], dtype=float), np.asarray(data["b"], dtype=float))


def dominance_region(i: int, n_objectives: int) -> Region:
    """R_i = {w : w_i >= w_j for every j}: the weights under which objective i leads."""
    if not 0 <= i < n_objectives:
        raise ValueError(f"objective index {i} is outside 0..{n_objectives - 1}")
    rows = []
    for j in range(n_objectives):
        if j != i:
            row = np.zeros(n_objectives)
            row[j], row[i] = 1.0, -1.0  # w_j - w_i <= 0
            rows.append(row)
    return Region(np.array(rows).reshape(-1, n_objectives), np.zeros(len(rows)))


def extreme_weights(n_objectives: int, region: Region | None = None) -> np.ndarray:
    """The simplex vertices e_k that lie in ``region``, shape (k, I), in objective order.

    These are the weights an optimistic search explores first: without per-objective
    upper bounds the bound there is infinite. For R_i this is just e_i.
    """
    eye = np.eye(n_objectives)
    if region is None:
        return eye
    keep = [k for k in range(n_objectives) if region.contains(eye[k])]
    return eye[keep].reshape(-1, n_objectives)
