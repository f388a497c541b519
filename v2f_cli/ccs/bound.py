"""The optimistic upper bound of optimistic linear support, and the improvement.

At a weight w_c the best any policy could still do, given what is known, is

    V_US(w_c) = max_v  w_c.v   s.t.  w'.v <= V*_S(w') + eps_w'  for every explored w',
                                   v <= v_max                  (per objective, optional)

(the maximal possible improvement of optimistic linear support: Roijers, Whiteson and
Oliehoek 2015, "Computing Convex Coverage Sets for Faster Multi-objective
Coordination", JAIR 52; eps_w' is the slack of an approximate solver at w', one
number for all or one per explored weight). u' is
V*_S(w') *now*, not the value seen when w' was explored: PPO keeps improving, and a
stale u' would cap the bound below what S already reaches. Without v_max the LP is
unbounded at any weight outside the cone of explored weights, so an unexplored
extreme weight has infinite priority (the bound is +inf there).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.optimize import linprog, nnls

#: Smallest |V_US| used as the denominator of the relative improvement.
TINY = 1e-12


def optimistic_bound(
    weight: np.ndarray,
    explored_weights: np.ndarray,
    explored_values: np.ndarray,
    epsilon: float | np.ndarray,
    v_max: np.ndarray | None = None,
) -> float:
    """V_US(weight); +inf when the LP is unbounded.

    ``explored_weights`` has shape (k, I) (k may be 0), ``explored_values`` (k,) holds
    u' = V*_S(w') for each, ``v_max`` (I,) caps each objective (None, or inf entries,
    for no cap).
    """
    w = np.asarray(weight, dtype=float)
    n = w.shape[0]
    W = np.asarray(explored_weights, dtype=float).reshape(-1, n)
    u = np.asarray(explored_values, dtype=float).reshape(-1)
    if len(u) != len(W):
        raise ValueError(f"{len(W)} explored weights but {len(u)} explored values")
    upper: list[float | None]
    if v_max is None:
        upper = [None] * n
    else:
        cap = np.asarray(v_max, dtype=float).reshape(n)
        upper = [None if np.isposinf(x) else float(x) for x in cap]
    uncapped = [i for i, x in enumerate(upper) if x is None]
    if len(W) == 0 and np.any(w[uncapped] > 0):
        return float("inf")
    res = linprog(
        -w,
        A_ub=W if len(W) else None,
        b_ub=u + epsilon if len(W) else None,
        bounds=[(None, x) for x in upper],
        method="highs",
    )
    if res.status == 3:
        return float("inf")
    if res.status != 0:
        # HiGHS may answer "infeasible or unbounded"; the LP is always feasible (send v
        # far down), so that answer means unbounded.
        if res.status == 2:
            return float("inf")
        raise RuntimeError(f"optimistic bound LP failed: {res.message}")
    return float(-res.fun)


def relative_improvement(delta: float, bound: float) -> float:
    """Delta_r = Delta / max(|V_US|, TINY), 0 when Delta == 0, 1 when V_US is infinite.

    The max() keeps zero and negative values well defined (normalised values may be
    negative or cross zero); an infinite bound means the whole bound is unexplored
    improvement, so its ratio is taken as its limit, 1.
    """
    if delta == 0.0:
        return 0.0
    if np.isinf(bound):
        return 1.0
    return float(delta / max(abs(bound), TINY))


def _caps(v_max: np.ndarray | None, n: int) -> np.ndarray:
    """Per-objective caps as an array, +inf where there is none."""
    if v_max is None:
        return np.full(n, np.inf)
    return np.asarray(v_max, dtype=float).reshape(n).copy()


def _bounded(weights: np.ndarray, W: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """Mask of weights at which the bound is finite.

    By LP duality, max w.v s.t. W v <= u, v_j <= cap_j is finite iff w is a non-negative
    combination of the explored weights and the e_j of capped objectives. Tested with a
    non-negative least-squares fit (no LP needed).
    """
    n = weights.shape[1]
    gens = np.vstack([W.reshape(-1, n), np.eye(n)[np.isfinite(caps)]])
    if len(gens) == 0:
        return np.zeros(len(weights), dtype=bool)
    out = np.empty(len(weights), dtype=bool)
    for k, w in enumerate(weights):
        _, resid = nnls(gens.T, w)
        out[k] = resid <= 1e-9
    return out


def bounds_at(
    weights: np.ndarray,
    explored_weights: np.ndarray,
    explored_values: np.ndarray,
    epsilon: float | np.ndarray,
    v_max: np.ndarray | None = None,
) -> np.ndarray:
    """V_US at each row of ``weights`` (shape (m, I)), +inf where unbounded.

    The m LPs share their constraints but not their objectives, so they are solved as
    one block-diagonal LP (one HiGHS call instead of m: the per-call overhead dominates
    these tiny problems). Unbounded weights are found first (see ``_bounded``) and left
    out; if HiGHS still disagrees with that, every weight is solved on its own.
    """
    cw = np.atleast_2d(np.asarray(weights, dtype=float))
    m, n = cw.shape
    W = np.asarray(explored_weights, dtype=float).reshape(-1, n)
    u = np.asarray(explored_values, dtype=float).reshape(-1)
    caps = _caps(v_max, n)
    out = np.full(m, np.inf)
    finite = _bounded(cw, W, caps) if m else np.zeros(0, dtype=bool)
    idx = np.flatnonzero(finite)
    if len(idx) == 0:
        return out
    k = len(idx)
    A_ub = sparse.kron(sparse.eye(k), W, format="csr") if len(W) else None
    b_ub = np.tile(u + epsilon, k) if len(W) else None
    ub = np.tile(caps, k)
    bounds = np.stack([np.full(k * n, -np.inf), ub], axis=1)
    res = linprog(-cw[idx].reshape(-1), A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status == 0:
        out[idx] = np.einsum("ij,ij->i", cw[idx], res.x.reshape(k, n))
        return out
    return np.array([optimistic_bound(w, W, u, epsilon, v_max) for w in cw])


def improvements(
    corner_weights: np.ndarray,
    corner_values: np.ndarray,
    explored_weights: np.ndarray,
    explored_values: np.ndarray,
    epsilon: float | np.ndarray,
    v_max: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(V_US, Delta = V_US - V*_S) at each corner weight; both +inf where unbounded."""
    bounds = bounds_at(corner_weights, explored_weights, explored_values, epsilon, v_max)
    deltas = bounds - np.asarray(corner_values, dtype=float).reshape(-1)
    return bounds, deltas
