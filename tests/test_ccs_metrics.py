"""Metrics: hypervolume against inclusion-exclusion, EUM, cardinality, sparsity, MUL."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2f_cli.ccs.metrics import (
    cardinality,
    eum_weights,
    expected_utility,
    hypervolume,
    max_utility_loss,
    sparsity,
)


def hv_inclusion_exclusion(P, ref):
    """Union of boxes [ref, p] by inclusion-exclusion over every subset (tiny sets only)."""
    P, ref = np.asarray(P, float), np.asarray(ref, float)
    total = 0.0
    for r in range(1, len(P) + 1):
        for T in itertools.combinations(range(len(P)), r):
            side = np.clip(np.min(P[list(T)], axis=0) - ref, 0, None)
            total += (-1) ** (r + 1) * float(np.prod(side))
    return total


def test_hypervolume_by_hand():
    assert hypervolume([[1.0, 1.0]], [0.0, 0.0]) == 1.0
    assert hypervolume([[2.0, 1.0], [1.0, 2.0]], [0.0, 0.0]) == 3.0
    # 1 + 0.5 - overlap 0.25
    assert hypervolume([[1, 1, 1], [2, 0.5, 0.5]], [0, 0, 0]) == pytest.approx(1.25)
    assert hypervolume([[1, 1, 1, 1]], [0, 0, 0, -1]) == 2.0


def test_hypervolume_ignores_dominated_and_points_below_ref():
    base = hypervolume([[2.0, 1.0], [1.0, 2.0]], [0.0, 0.0])
    assert hypervolume([[2.0, 1.0], [1.0, 2.0], [1.0, 1.0], [2.0, 1.0]], [0.0, 0.0]) == base
    assert hypervolume([[2.0, 1.0], [1.0, 2.0], [5.0, -1.0]], [0.0, 0.0]) == base
    assert hypervolume(np.zeros((0, 2)), [0.0, 0.0]) == 0.0
    with pytest.raises(ValueError):
        hypervolume([[1.0, 1.0]], [0.0])


@settings(max_examples=50, deadline=None)
@given(
    st.integers(2, 4).flatmap(
        lambda n: st.lists(
            st.lists(st.integers(0, 5).map(float), min_size=n, max_size=n),
            min_size=1,
            max_size=7,
        )
    )
)
def test_hypervolume_matches_inclusion_exclusion(P):
    ref = np.full(len(P[0]), -0.5)
    assert hypervolume(P, ref) == pytest.approx(hv_inclusion_exclusion(P, ref))


def test_eum_weights_shape_and_seed():
    for n in (1, 2, 100):
        W = eum_weights(3, n)
        assert W.shape == (n, 3)
        assert np.allclose(W.sum(axis=1), 1) and np.all(W >= 0)
    assert np.array_equal(eum_weights(4, 10, seed=3), eum_weights(4, 10, seed=3))
    assert not np.array_equal(eum_weights(4, 10, seed=3), eum_weights(4, 10, seed=4))


def test_expected_utility():
    W = np.array([[1.0, 0.0], [0.0, 1.0]])
    assert expected_utility([[1.0, 0.0], [0.0, 3.0]], W) == 2.0
    v = np.array([0.3, 0.7])
    W = eum_weights(2, 50)
    assert expected_utility([v], W) == pytest.approx(float(np.mean(W @ v)))
    # adding a point never lowers EUM
    assert expected_utility([v, [1.0, 0.0]], W) >= expected_utility([v], W)


def test_cardinality_counts_distinct():
    assert cardinality([[1.0, 2.0], [1.0, 2.0], [2.0, 1.0]]) == 2
    assert cardinality(np.zeros((0, 2))) == 0


def test_sparsity():
    # per objective sorted gaps 1 and 2: (1 + 4) * 2 objectives / (3 - 1)
    assert sparsity([[0.0, 0.0], [1.0, 1.0], [3.0, 3.0]]) == 5.0
    assert sparsity([[4.0, 2.0]]) == 0.0  # one point: perfect score, which is the caveat


def test_max_utility_loss_by_hand():
    front = [[1.0, 0.0], [0.0, 1.0]]
    assert max_utility_loss([[1.0, 0.0]], front) == pytest.approx(1.0)  # at w = e_2
    assert max_utility_loss(front, front) == pytest.approx(0.0, abs=1e-12)
    assert max_utility_loss([[0.5, 0.5]], front) == pytest.approx(0.5)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_max_utility_loss_exact_vs_dense_grid(seed):
    rng = np.random.default_rng(seed)
    front, points = rng.normal(size=(6, 2)), rng.normal(size=(4, 2))
    w1 = np.linspace(0, 1, 20001)
    W = np.stack([w1, 1 - w1], axis=1)
    grid = max_utility_loss(points, front, weights=W)
    exact = max_utility_loss(points, front)
    assert exact >= grid - 1e-9
    assert exact == pytest.approx(grid, abs=1e-3)
