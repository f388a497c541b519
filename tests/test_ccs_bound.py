"""The optimistic LP bound: hand cases, pinned-down optima, unboundedness, brute force."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2f_cli.ccs.bound import (
    TINY,
    bounds_at,
    improvements,
    optimistic_bound,
    relative_improvement,
)


def test_two_objectives_by_hand():
    # S = {(1,0), (0,1)}, both extremes explored: at (1/2,1/2) the best any v could do
    # under v1 <= 1, v2 <= 1 is 1, while S reaches 1/2.
    W, u = np.eye(2), np.ones(2)
    assert optimistic_bound([0.5, 0.5], W, u, 0.0) == pytest.approx(1.0)
    bounds, deltas = improvements([[0.5, 0.5]], [0.5], W, u, 0.0)
    assert bounds == pytest.approx([1.0]) and deltas == pytest.approx([0.5])


def test_epsilon_slack():
    assert optimistic_bound([0.5, 0.5], np.eye(2), np.ones(2), 0.1) == pytest.approx(1.1)


def test_explored_weight_is_pinned():
    # at an explored weight the bound is exactly u' + epsilon
    W = np.array([[1.0, 0.0], [0.3, 0.7], [0.0, 1.0]])
    u = np.array([1.0, 0.8, 1.0])
    assert optimistic_bound([0.3, 0.7], W, u, 0.01) == pytest.approx(0.81)


def test_convex_combination_pinned_by_one_vector():
    # one vector v reaches u' at both explored weights, so at any mix of them nothing
    # can beat w.v: the bound is the true optimum (plus epsilon)
    v = np.array([0.6, 0.9, 0.3])
    W = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5]])
    for a in (0.0, 0.25, 0.5, 1.0):
        w = a * W[0] + (1 - a) * W[1]
        assert optimistic_bound(w, W, W @ v, 0.0) == pytest.approx(w @ v)


def test_unexplored_extreme_is_infinite_without_v_max():
    assert optimistic_bound([1.0, 0.0], np.zeros((0, 2)), [], 0.0) == math.inf
    assert optimistic_bound([1.0, 0.0], [[0.0, 1.0]], [1.0], 0.0) == math.inf
    assert optimistic_bound([0.9, 0.1], [[0.5, 0.5]], [1.0], 0.0) == math.inf
    # but a weight inside the cone of explored weights is bounded
    assert optimistic_bound([0.5, 0.5], [[0.8, 0.2], [0.2, 0.8]], [1.0, 1.0], 0.0) == (
        pytest.approx(1.0)
    )


def test_v_max_keeps_it_finite():
    assert optimistic_bound([1.0, 0.0], np.zeros((0, 2)), [], 0.0, [2.0, 3.0]) == 2.0
    assert optimistic_bound([0.5, 0.5], [[1.0, 0.0]], [1.0], 0.0, [5.0, 3.0]) == 2.0
    # inf entries mean "no cap on that objective"
    assert optimistic_bound([0.0, 1.0], np.zeros((0, 2)), [], 0.0, [2.0, math.inf]) == math.inf


def test_relative_improvement():
    assert relative_improvement(0.0, 0.0) == 0.0
    assert relative_improvement(0.5, 2.0) == 0.25
    assert relative_improvement(0.5, -2.0) == 0.25  # |V_US|
    assert relative_improvement(math.inf, math.inf) == 1.0
    assert relative_improvement(1e-3, 0.0) == 1e-3 / TINY  # finite, no ZeroDivisionError


def brute_bound(w, W, u, v_max):
    """Max of w.v over every vertex of {W v <= u, v <= v_max}."""
    n = len(w)
    G = np.vstack([W, np.eye(n)])
    h = np.concatenate([u, v_max])
    best = -math.inf
    for rows in itertools.combinations(range(len(G)), n):
        M = G[list(rows)]
        if abs(np.linalg.det(M)) < 1e-10:
            continue
        v = np.linalg.solve(M, h[list(rows)])
        if np.all(G @ v <= h + 1e-9):
            best = max(best, float(w @ v))
    return best


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 4), st.integers(0, 5), st.integers(0, 10_000))
def test_matches_vertex_enumeration(n, k, seed):
    rng = np.random.default_rng(seed)
    W = rng.dirichlet(np.ones(n), size=k)
    u = rng.normal(size=k)
    v_max = rng.normal(size=n) + 1
    w = rng.dirichlet(np.ones(n))
    got = optimistic_bound(w, W, u, 0.0, v_max)
    assert got == pytest.approx(brute_bound(w, W, u, v_max), abs=1e-7)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(2, 4),
    st.integers(0, 6),
    st.integers(0, 10_000),
    st.sampled_from(["none", "some", "all"]),
)
def test_batched_bounds_match_one_by_one(n, k, seed, caps):
    rng = np.random.default_rng(seed)
    W = np.vstack([rng.dirichlet(np.ones(n), size=k), np.eye(n)[: rng.integers(0, n + 1)]])
    u = rng.normal(size=len(W))
    v_max = {
        "none": None,
        "some": np.where(rng.random(n) < 0.5, math.inf, rng.normal(size=n) + 2),
        "all": rng.normal(size=n) + 2,
    }[caps]
    C = np.vstack([rng.dirichlet(np.ones(n), size=6), np.eye(n), W[:2]])
    got = bounds_at(C, W, u, 0.01, v_max)
    want = np.array([optimistic_bound(w, W, u, 0.01, v_max) for w in C])
    assert np.array_equal(np.isinf(got), np.isinf(want))
    fin = np.isfinite(want)
    assert np.allclose(got[fin], want[fin], atol=1e-7)
