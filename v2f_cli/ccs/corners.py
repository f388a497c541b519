"""Corner weights of V*_S(w) = max_{v in S} w.v on the weight simplex.

The corner weights are the w-parts of the vertices of the polyhedron

    P = {(w, c) : w on the simplex, w in the region, w.v <= c for every v in S}.

Optimistic linear support only has to look at these weights: the gap between the
true V*(w) and V*_S(w) is linear minus piecewise linear, so its maximum over the
simplex sits at a vertex of one of V*_S's linear pieces, i.e. at a corner weight.

How: write w = (w_1, ..., w_{I-1}, 1 - sum) so that P lives in I dimensions
(x = (w_1..w_{I-1}, c)), cap it with c <= top (top above every value, so the cap
never touches a true vertex, and P becomes a bounded polytope), and let qhull
(scipy.spatial.HalfspaceIntersection) intersect the half-spaces. qhull needs a
strictly interior point: the simplex centre, or the Chebyshev centre of the region
found with linprog/HiGHS, at a height half way between V*_S and the cap. Vertices on
the cap are dropped, near-identical vertices (qhull repeats a vertex once per facet
of the dual hull when more than I planes meet there) are merged with a tolerance, and
c is recomputed as max_v w.v so the values are exact for the returned weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import HalfspaceIntersection
from scipy.spatial._qhull import QhullError

from v2f_cli.ccs.region import Region

#: Vertices closer than this (max-abs, relative to the value scale) are one vertex.
VERTEX_TOL = 1e-9


@dataclass(frozen=True)
class Corners:
    """Corner weights, shape (m, I), sorted (e_1 side first), and V*_S at each, shape (m,)."""

    weights: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        return int(self.weights.shape[0])


def scalarised_max(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """V*_S(w) for each row of ``weights``: the best linear utility S reaches there."""
    return np.max(np.atleast_2d(weights) @ np.atleast_2d(values).T, axis=1)


def _as_points(values: np.ndarray) -> np.ndarray:
    pts = np.atleast_2d(np.asarray(values, dtype=float))
    if pts.ndim != 2 or pts.shape[0] == 0:
        raise ValueError("corner weights need at least one value vector")
    if pts.shape[1] < 2:
        raise ValueError("corner weights need at least 2 objectives")
    if not np.all(np.isfinite(pts)):
        raise ValueError("value vectors must be finite")
    return pts


def _region_rows(n: int, region: Region | None) -> tuple[np.ndarray, np.ndarray]:
    """Simplex and region constraints in the reduced coordinates w' as G w' <= h."""
    G = [-np.eye(n - 1), np.ones((1, n - 1))]  # w_j >= 0 (j < I) and w_I >= 0
    h = [np.zeros(n - 1), np.ones(1)]
    if region is not None:
        if region.n_objectives != n:
            raise ValueError(f"region is for {region.n_objectives} objectives, values have {n}")
        A, b = region.A, region.b
        # A w = A[:, :I-1] w' + A[:, I-1] (1 - sum w')
        G.append(A[:, :-1] - A[:, -1:])
        h.append(b - A[:, -1])
    return np.vstack(G), np.concatenate(h)


def _interior_weight(G: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Chebyshev centre of {w' : G w' <= h}; raises if the region has no interior."""
    norms = np.linalg.norm(G, axis=1)
    keep = norms > 0
    if np.any(h[~keep] < -VERTEX_TOL):
        raise ValueError("the region is empty")
    d = G.shape[1]
    c = np.zeros(d + 1)
    c[-1] = -1.0  # maximise the radius r
    res = linprog(
        c,
        A_ub=np.hstack([G[keep], norms[keep, None]]),
        b_ub=h[keep],
        bounds=[(None, None)] * d + [(0, 1)],
        method="highs",
    )
    if res.status != 0 or res.x[-1] <= 1e-12:
        raise ValueError("the region has no interior on the simplex (check its half-spaces)")
    return res.x[:-1]


def _dedupe_rows(x: np.ndarray, tol: float) -> np.ndarray:
    """Rows of ``x`` with near-duplicates merged (one representative each).

    Rows are quantised to a grid of step ``tol`` and made unique; two rows that fall
    either side of a grid line end up adjacent in lexicographic order and one grid
    step apart, so a second pass over neighbours merges those too.
    """
    if len(x) == 0:
        return x
    q = np.round(x / tol).astype(np.int64)
    _, first = np.unique(q, axis=0, return_index=True)  # sorted lexicographically by q
    q, x = q[first], x[first]
    near = np.max(np.abs(np.diff(q, axis=0)), axis=1) <= 1 if len(q) > 1 else np.zeros(0, bool)
    keep = np.concatenate([[True], ~near])
    return x[keep]


def _snap(vertices: np.ndarray, halfspaces: np.ndarray, tol: float) -> np.ndarray:
    """Move each approximate vertex onto the exact intersection of its nearly active planes."""
    a, b = halfspaces[:, :-1], halfspaces[:, -1]
    out = []
    for x in vertices:
        active = np.abs(a @ x + b) <= tol
        if np.count_nonzero(active) >= a.shape[1]:
            x, *_ = np.linalg.lstsq(a[active], -b[active], rcond=None)
        out.append(x)
    return np.array(out).reshape(-1, a.shape[1])


def corner_weights(values: np.ndarray, region: Region | None = None) -> Corners:
    """All corner weights of V*_S on the simplex (or on ``region`` of it).

    ``values`` is S, shape (n, I), maximised. Dominated and duplicate rows are allowed:
    they are redundant half-spaces and change nothing. The simplex's own vertices (and
    the region's) are corner weights too. Raises ValueError for an empty S, fewer than
    2 objectives, non-finite values, or a region without interior.
    """
    pts = _as_points(values)
    n = pts.shape[1]
    pts = np.unique(pts, axis=0)  # exact duplicates would be duplicate dual points for qhull
    scale = max(1.0, float(np.max(np.abs(pts))))
    spread = float(np.ptp(pts)) if pts.size > 1 else 0.0
    top = float(np.max(pts)) + max(1.0, spread)

    G, h = _region_rows(n, region)
    w0 = np.full(n - 1, 1.0 / n) if region is None else _interior_weight(G, h)
    w0_full = np.append(w0, 1.0 - w0.sum())
    c0 = 0.5 * (float(scalarised_max(pts, w0_full)[0]) + top)

    # half-spaces [a | b] with a.x + b <= 0, x = (w', c)
    value_rows = np.hstack([pts[:, :-1] - pts[:, -1:], -np.ones((len(pts), 1)), pts[:, -1:]])
    bound_rows = np.hstack([G, np.zeros((len(G), 1)), -h[:, None]])
    cap_row = np.concatenate([np.zeros(n - 1), [1.0, -top]])[None, :]
    halfspaces = np.vstack([value_rows, bound_rows, cap_row])
    interior = np.append(w0, c0)

    tol = VERTEX_TOL * scale
    try:
        vertices = HalfspaceIntersection(halfspaces, interior).intersections
    except QhullError:
        # Precision trouble in a degenerate arrangement: joggle, then snap back.
        joggled = HalfspaceIntersection(halfspaces, interior, qhull_options="QJ").intersections
        vertices = _snap(joggled, halfspaces, 1e-6 * scale)
    vertices = vertices[vertices[:, -1] < top - 1e-6 * max(1.0, top - c0)]
    w_red = vertices[:, :-1]
    w = np.hstack([w_red, 1.0 - w_red.sum(axis=1, keepdims=True)])
    w = np.clip(w, 0.0, None)
    w /= w.sum(axis=1, keepdims=True)
    w = _dedupe_rows(w, tol)
    # Sort with e_1 first: lexicographically descending weights.
    key = -np.round(w, 9)  # float noise (5e-17 for a 0) must not decide the order
    w = w[np.lexsort(key.T[::-1])]
    return Corners(weights=w, values=scalarised_max(pts, w))
