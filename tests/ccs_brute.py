"""Brute-force oracles for the CCS tests: slow, obvious, independent of the engine.

Corner weights: every vertex of {(w, c): w on the simplex, A w <= b, w.v <= c} is the
solution of I+1 equations (sum w = 1 plus I active inequalities), so try every
I-subset of the inequalities, solve, keep the feasible solutions.
"""

from __future__ import annotations

import itertools

import numpy as np

TOL = 1e-7


def brute_corners(S, A=None, b=None):
    """(weights (m, I), values (m,)) of all vertices, deduplicated, in no order."""
    S = np.asarray(S, dtype=float)
    n = S.shape[1]
    # rows of G x <= h over x = (w_1..w_I, c)
    G = [np.append(v, -1.0) for v in S] + [np.append(-np.eye(n)[j], 0.0) for j in range(n)]
    h = [0.0] * (len(S) + n)
    if A is not None:
        G += [np.append(a, 0.0) for a in np.asarray(A, dtype=float)]
        h += list(np.asarray(b, dtype=float))
    G, h = np.array(G), np.array(h)
    eq = np.append(np.ones(n), 0.0)
    found = []
    for rows in itertools.combinations(range(len(G)), n):
        M = np.vstack([G[list(rows)], eq])
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        x = np.linalg.solve(M, np.append(h[list(rows)], 1.0))
        if np.all(G @ x <= h + TOL) and not any(np.max(np.abs(x - y)) < TOL for y in found):
            found.append(x)
    X = np.array(found).reshape(-1, n + 1)
    return X[:, :n], X[:, n]


def same_rows(X, Y, tol=1e-6):
    """Whether X and Y hold the same rows up to tol (as sets)."""
    X, Y = np.atleast_2d(X), np.atleast_2d(Y)
    if len(X) != len(Y):
        return False
    return all(np.min(np.max(np.abs(Y - x), axis=1)) <= tol for x in X) and all(
        np.min(np.max(np.abs(X - y), axis=1)) <= tol for y in Y
    )


def brute_ccs(S):
    """Indices of the minimal CCS: after dropping later duplicates, v stays when it beats
    the rest strictly at some corner weight of the rest (the gap w.v - V*_rest(w) is
    concave piecewise linear, so its maximum is at one of those corners)."""
    S = np.asarray(S, dtype=float)
    first = [i for i in range(len(S)) if not any(np.array_equal(S[i], S[j]) for j in range(i))]
    keep = []
    for i in first:
        rest = S[[j for j in first if j != i]]
        if len(rest) == 0:
            keep.append(i)
            continue
        W, _ = brute_corners(rest)
        gap = W @ S[i] - np.max(W @ rest.T, axis=1)
        if np.max(gap) > TOL:
            keep.append(i)
    return keep
