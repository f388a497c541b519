"""Quality metrics for a set of value vectors (maximised), each with its source.

Small pure functions with stable output shapes; the sources are in each docstring.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog


def _points(points: np.ndarray, name: str = "points") -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1 and pts.size == 0:
        return pts.reshape(0, 0)
    if pts.ndim != 2:
        raise ValueError(f"{name} must have shape (n, I), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name} must be finite")
    return pts


def _nondominated(q: np.ndarray) -> np.ndarray:
    """Rows not weakly dominated by another row (exact duplicates: the first kept)."""
    if len(q) <= 1:
        return q
    q = np.unique(q, axis=0)
    ge = np.all(q[None, :, :] >= q[:, None, :], axis=2)  # ge[i, j]: row j >= row i
    np.fill_diagonal(ge, False)
    return q[~np.any(ge, axis=1)]


def _hv_from_origin(q: np.ndarray) -> float:
    """Volume of the union of boxes [0, q_k] (all q_k > 0), by slicing on the last axis."""
    if len(q) == 0:
        return 0.0
    d = q.shape[1]
    if d == 1:
        return float(np.max(q))
    q = _nondominated(q)
    if d == 2:
        q = q[np.argsort(-q[:, 0], kind="stable")]
        area, y_best = 0.0, 0.0
        for x, y in q:
            if y > y_best:
                area += x * (y - y_best)
                y_best = y
        return float(area)
    q = q[np.argsort(-q[:, -1], kind="stable")]
    z = np.append(q[:, -1], 0.0)
    vol = 0.0
    for k in range(len(q)):
        height = z[k] - z[k + 1]
        if height > 0:
            vol += height * _hv_from_origin(q[: k + 1, :-1])
    return float(vol)


def hypervolume(points: np.ndarray, ref: np.ndarray) -> float:
    """Hypervolume of ``points`` (maximised) against the reference point ``ref``.

    The Lebesgue measure of the region dominated by the points and dominating ``ref``
    (Zitzler and Thiele 1999, "Multiobjective Evolutionary Algorithms: A Comparative
    Case Study and the Strength Pareto Approach", IEEE TEC 3(4)). Computed exactly by
    slicing objective by objective, the HSO scheme of While, Hingston, Barone and
    Huband 2006, "A Faster Algorithm for Calculating Hypervolume", IEEE TEC 10(1),
    with a sweep for the 2-D slices. Exact in any dimension; the cost grows like
    n^(I-1), fine for the few-hundred-point fronts of 2-6 objectives v2f produces.
    Points that do not exceed ``ref`` in every objective add nothing.
    """
    pts = _points(points)
    r = np.asarray(ref, dtype=float).reshape(-1)
    if len(pts) == 0:
        return 0.0
    if r.shape != (pts.shape[1],) or not np.all(np.isfinite(r)):
        raise ValueError(f"ref must be {pts.shape[1]} finite numbers, got {r.tolist()}")
    q = pts[np.all(pts > r, axis=1)] - r
    return _hv_from_origin(q)


def eum_weights(n_objectives: int, n: int = 100, seed: int = 0) -> np.ndarray:
    """A fixed weight set for EUM: ``n`` Dirichlet(1) (uniform) simplex weights.

    Always shape (n, n_objectives), whatever n (morl-baselines' ``random_weights``
    changes shape with n; this does not), and the same for the same seed.
    """
    if n_objectives < 1 or n < 1:
        raise ValueError("eum_weights needs n_objectives >= 1 and n >= 1")
    rng = np.random.default_rng(seed)
    return rng.dirichlet(np.ones(n_objectives), size=n).reshape(n, n_objectives)


def expected_utility(points: np.ndarray, weights: np.ndarray) -> float:
    """EUM: the mean over ``weights`` (shape (m, I)) of max_v w.v.

    The expected utility metric of Zintgraf, Kanters, Roijers, Oliehoek and Beau 2015,
    "Quality Assessment of MORL Policies Using Utility Functions", BNAIC/Benelearn, for
    linear utilities. Use one fixed, seeded set (:func:`eum_weights`) to compare runs.
    """
    pts = _points(points)
    W = np.atleast_2d(np.asarray(weights, dtype=float))
    if len(pts) == 0:
        raise ValueError("expected utility needs at least one point")
    return float(np.mean(np.max(W @ pts.T, axis=1)))


def cardinality(points: np.ndarray) -> int:
    """The number of distinct vectors in the set.

    As used for MORL fronts in Hayes et al. 2022, "A Practical Guide to Multi-Objective
    Reinforcement Learning and Planning", AAMAS 36(26). More is not better by itself:
    count only a pruned set (the CCS or the Pareto front).
    """
    pts = _points(points)
    return int(len(np.unique(pts, axis=0))) if len(pts) else 0


def sparsity(points: np.ndarray) -> float:
    """Mean squared gap between neighbours, per objective, averaged over objectives.

    Xu, Tian, Ma, Rus, Sueda and Matusik 2020, "Prediction-Guided Multi-Objective
    Reinforcement Learning for Continuous Robot Control", ICML:
    sum_j sum_k (P_j(k) - P_j(k+1))^2 / (|P| - 1), P_j the sorted j-th values.
    0 for fewer than 2 points. Caveat: it misleads alone. A single point, or a tight
    cluster far from the true front, scores a perfect 0; read it next to the
    hypervolume or EUM, never instead of them.
    """
    pts = _points(points)
    if len(pts) < 2:
        return 0.0
    s = np.sort(pts, axis=0)
    return float(np.sum(np.diff(s, axis=0) ** 2) / (len(pts) - 1))


def max_utility_loss(
    points: np.ndarray, front: np.ndarray, weights: np.ndarray | None = None
) -> float:
    """Maximum utility loss: max over w of V*_front(w) - V*_points(w).

    Zintgraf et al. 2015 (as for :func:`expected_utility`), for linear utilities. With
    ``weights`` None it is exact over the whole simplex: for each front vector f one LP,
    max_{w, c} w.f - c s.t. c >= w.v for every point v (the gap is linear minus convex,
    so no sampling is needed). With ``weights`` it is the max over that set. Negative
    when the points beat the "known" front at every weight.
    """
    pts, ref = _points(points), _points(front, "front")
    if len(pts) == 0 or len(ref) == 0:
        raise ValueError("max utility loss needs at least one point and one front vector")
    if pts.shape[1] != ref.shape[1]:
        raise ValueError(f"points have {pts.shape[1]} objectives, front has {ref.shape[1]}")
    if weights is not None:
        W = np.atleast_2d(np.asarray(weights, dtype=float))
        return float(np.max(np.max(W @ ref.T, axis=1) - np.max(W @ pts.T, axis=1)))
    n = pts.shape[1]
    # variables (w, c); c >= w.v  <=>  w.v - c <= 0
    A_ub = np.hstack([pts, -np.ones((len(pts), 1))])
    A_eq = np.append(np.ones(n), 0.0)[None, :]
    best = -np.inf
    for f in ref:
        res = linprog(
            -np.append(f, -1.0),
            A_ub=A_ub,
            b_ub=np.zeros(len(pts)),
            A_eq=A_eq,
            b_eq=[1.0],
            bounds=[(0, None)] * n + [(None, None)],
            method="highs",
        )
        if res.status != 0:
            raise RuntimeError(f"max utility loss LP failed: {res.message}")
        best = max(best, -res.fun)
    return float(best)
