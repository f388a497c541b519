"""CCS pruning: keep the value vectors that are the best choice for some weight.

Definition used throughout v2f (the *minimal* convex coverage set, Roijers et al.
2013, "A Survey of Multi-Objective Sequential Decision-Making", JAIR 48): a vector v
stays if there is a weight w on the simplex where it beats every *other, distinct*
vector strictly, w.v > w.u. Vectors that only ever tie (the middle of three collinear
points, a vector weakly dominated by another, a vector optimal only on a face where
others are optimal too) add nothing to V*_S and are dropped. Exact duplicates (equal
within the tolerance) tie everywhere; of those the lowest index is kept, so the
result never depends on anything but the input order.

Each remaining candidate costs one small LP (HiGHS):

    maximise t  s.t.  w.(v - u) >= t  for every other candidate u,  w on the simplex,

and v stays when t > tol. Cheap filters run first: duplicates and Pareto dominance
drop vectors, and a fast accept keeps others without an LP: v's facet of the
polyhedron {(w, c) : c >= w.u for all u} is full-dimensional exactly when v is
strictly optimal somewhere, and then the centroid of the corner weights where v is
tight lies inside that facet, where v beats every other vector strictly. Only the
vectors the centroid test does not accept go to the LP, which alone rejects.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from v2f_cli.ccs.corners import corner_weights

#: Absolute tolerance, multiplied by max(1, max |value|): differences below it are ties.
PRUNE_TOL = 1e-9


def _scale(values: np.ndarray) -> float:
    return max(1.0, float(np.max(np.abs(values)))) if values.size else 1.0


def first_duplicates(values: np.ndarray, tol: float) -> np.ndarray:
    """Mask of rows that equal (max-abs <= tol) an earlier row: the ones to drop."""
    n = len(values)
    dup = np.zeros(n, dtype=bool)
    for i in range(1, n):
        close = np.max(np.abs(values[:i] - values[i]), axis=1) <= tol
        dup[i] = bool(np.any(close & ~dup[:i]))
    return dup


def _weakly_dominated(values: np.ndarray, tol: float) -> np.ndarray:
    """Mask of rows u for which another (distinct) row is >= u - tol everywhere."""
    ge = np.all(values[None, :, :] >= values[:, None, :] - tol, axis=2)  # ge[i, j]: j covers i
    np.fill_diagonal(ge, False)
    return np.any(ge, axis=1)


def _strict_margin(v: np.ndarray, others: np.ndarray) -> float:
    """max over the simplex of min_u w.(v - u); +inf when there are no others."""
    if len(others) == 0:
        return float("inf")
    n = v.shape[0]
    diff = v[None, :] - others  # rows: v - u
    # variables (w_1..w_I, t); minimise -t; t - diff.w <= 0; sum w = 1; w >= 0
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_ub = np.hstack([-diff, np.ones((len(diff), 1))])
    A_eq = np.append(np.ones(n), 0.0)[None, :]
    res = linprog(
        c,
        A_ub=A_ub,
        b_ub=np.zeros(len(diff)),
        A_eq=A_eq,
        b_eq=[1.0],
        bounds=[(0, None)] * n + [(None, None)],
        method="highs",
    )
    if res.status != 0:
        raise RuntimeError(f"CCS pruning LP failed: {res.message}")
    return float(-res.fun)


def _centroid_accept(cand: np.ndarray, atol: float) -> np.ndarray:
    """Mask of candidates that win strictly at the centroid of their tight corner weights."""
    corners = corner_weights(cand)
    util = corners.weights @ cand.T  # (m, k)
    tight = util >= corners.values[:, None] - atol
    accepted = np.zeros(len(cand), dtype=bool)
    for k in range(len(cand)):
        if not np.any(tight[:, k]):
            continue
        w_bar = corners.weights[tight[:, k]].mean(axis=0)
        scores = cand @ w_bar
        others = np.delete(scores, k)
        accepted[k] = scores[k] - np.max(others) > atol
    return accepted


def ccs_indices(values: np.ndarray, tol: float = PRUNE_TOL) -> np.ndarray:
    """Indices (ascending) of the minimal CCS of ``values`` (shape (n, I), maximised).

    See the module docstring for the exact definition and the tie rule (lowest index
    of a set of duplicates). An empty input gives an empty result.
    """
    pts = np.asarray(values, dtype=float)
    if pts.ndim != 2:
        raise ValueError(f"values must have shape (n, I), got {pts.shape}")
    if len(pts) == 0:
        return np.zeros(0, dtype=int)
    if not np.all(np.isfinite(pts)):
        raise ValueError("value vectors must be finite")
    atol = tol * _scale(pts)

    idx = np.flatnonzero(~first_duplicates(pts, atol))
    idx = idx[~_weakly_dominated(pts[idx], atol)]
    cand = pts[idx]
    if len(idx) <= 1:
        return idx

    accepted = _centroid_accept(cand, atol)
    keep = accepted.copy()
    for k in np.flatnonzero(~accepted):
        others = np.delete(cand, k, axis=0)
        keep[k] = _strict_margin(cand[k], others) > atol
    return idx[keep]


def ccs(values: np.ndarray, tol: float = PRUNE_TOL) -> np.ndarray:
    """The minimal CCS itself, rows in input order (see :func:`ccs_indices`)."""
    pts = np.asarray(values, dtype=float)
    return pts[ccs_indices(pts, tol)]
