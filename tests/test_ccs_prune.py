"""CCS pruning against a brute-force oracle, Deep Sea Treasure, and degenerate sets."""

from __future__ import annotations

import numpy as np
import pytest
from ccs_brute import brute_ccs
from hypothesis import given, settings
from hypothesis import strategies as st

from v2f_cli.ccs.prune import ccs, ccs_indices

# MO-Gymnasium's deep-sea-treasure-v0 (its default, "convex" map after Yang et al. 2019):
# each treasure with minus the number of steps to reach it on the shortest path.
DST_CONVEX = np.array(
    [
        [0.7, -1],
        [8.2, -3],
        [11.5, -5],
        [14.0, -7],
        [15.1, -8],
        [16.1, -9],
        [19.6, -13],
        [20.3, -14],
        [22.4, -17],
        [23.7, -19],
    ]
)

# Its concave-deep-sea-treasure-v0 (Vamplew et al. 2018's values), same shortest paths.
DST = np.array(
    [
        [1, -1],
        [2, -3],
        [3, -5],
        [5, -7],
        [8, -8],
        [16, -9],
        [24, -13],
        [50, -14],
        [74, -17],
        [124, -19],
    ],
    dtype=float,
)


def test_deep_sea_treasure_convex_hull():
    # The chord from (1, -1) to (124, -19) has slope -18/123 ~ -0.146 per unit of treasure.
    # Every other treasure lies strictly below it, e.g. 74 at -17 against -1 - 73 * 18/123
    # ~ -11.7, and 8 at -8 against ~ -2.0. So the convex hull keeps only the two ends: the
    # Pareto front has all ten, the CCS only {1, 124} (in these raw units).
    assert ccs_indices(DST).tolist() == [0, 9]
    chord = -1 + (DST[:, 0] - 1) * (-18 / 123)
    assert np.all(DST[1:9, 1] < chord[1:9])


def test_deep_sea_treasure_default_map():
    # Hand check of the one point that drops out: the chord from (19.6, -13) to
    # (22.4, -17) falls 4 per 2.8 of treasure, so at 20.3 it is at -13 - 0.7 * 4 / 2.8
    # = -14.0, exactly where (20.3, -14) sits. It ties on that chord and never wins
    # alone, so the tie rule (strictly best somewhere) leaves it out; the other nine
    # are each the unique best for some weight.
    assert ccs_indices(DST_CONVEX).tolist() == [0, 1, 2, 3, 4, 5, 6, 8, 9]
    chord_at_20_3 = -13 - 0.7 * 4 / 2.8
    assert chord_at_20_3 == pytest.approx(-14.0)
    w1 = np.linspace(0, 1, 200001)
    W = np.stack([w1, 1 - w1], axis=1)
    assert set(np.argmax(W @ DST_CONVEX.T, axis=1).tolist()) == {0, 1, 2, 3, 4, 5, 6, 8, 9}


def test_deep_sea_treasure_dense_grid():
    # independent check: the unique best treasure over 10001 weights
    w1 = np.linspace(0, 1, 10001)
    W = np.stack([w1, 1 - w1], axis=1)
    best = set(np.argmax(W @ DST.T, axis=1).tolist())
    assert best == {0, 9}


def test_two_objectives_by_hand():
    S = np.array([[3.0, 0.0], [2.0, 2.0], [0.0, 3.0], [1.0, 1.0], [1.5, 1.5]])
    assert ccs_indices(S).tolist() == [0, 1, 2]
    # the chord from (2, 2) to (0, 3) is y = 3 - x/2: 2.4 at x = 1.2, so (1.2, 2.1) is
    # below it (never best) and (1.2, 2.5) above it (best around w = (1/3, 2/3))
    assert ccs_indices(np.vstack([S, [[1.2, 2.1]]])).tolist() == [0, 1, 2]
    assert ccs_indices(np.vstack([S, [[1.2, 2.5]]])).tolist() == [0, 1, 2, 5]


@pytest.mark.parametrize(
    ("S", "expected"),
    [
        ([[1.0, 2.0]], [0]),  # single point
        ([[1.0, 1.0]] * 4, [0]),  # all equal: lowest index
        ([[0.0, 1.0], [1.0, 0.0], [0.0, 1.0], [1.0, 0.0]], [0, 1]),  # duplicates
        ([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]], [0, 2]),  # collinear: the middle only ties
        ([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], [2]),  # collinear, dominated
        ([[1.0, -1.0], [1.0, 0.0]], [1]),  # weakly dominated: ties at w = e_1 only
        ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1 / 3, 1 / 3, 1 / 3]], [0, 1, 2]),
        ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.4, 0.4, 0.4]], [0, 1, 2, 3]),
    ],
)
def test_degenerate_and_ties(S, expected):
    assert ccs_indices(np.array(S)).tolist() == expected


def test_duplicates_within_tolerance_keep_lowest_index():
    S = np.array([[0.0, 1.0], [1.0, 0.0], [1.0 + 1e-13, 0.0]])
    assert ccs_indices(S).tolist() == [0, 1]
    assert ccs_indices(S[::-1]).tolist() == [0, 2]


def test_empty_and_values():
    assert ccs_indices(np.zeros((0, 3))).tolist() == []
    S = np.array([[0.0, 1.0], [0.2, 0.2], [1.0, 0.0]])
    assert np.array_equal(ccs(S), S[[0, 2]])
    with pytest.raises(ValueError):
        ccs_indices(np.array([[np.inf, 0.0]]))


def sets(integers):
    elem = (
        st.integers(-3, 3).map(float)
        if integers
        else st.floats(-1, 1, allow_nan=False).map(lambda x: round(x, 2))
    )
    return st.integers(2, 4).flatmap(
        lambda n: st.lists(st.lists(elem, min_size=n, max_size=n), min_size=1, max_size=8)
    )


@settings(max_examples=60, deadline=None)
@given(sets(integers=True))
def test_matches_brute_force_integers(S):
    assert ccs_indices(np.array(S)).tolist() == brute_ccs(S)


@settings(max_examples=40, deadline=None)
@given(sets(integers=False))
def test_matches_brute_force_floats(S):
    assert ccs_indices(np.array(S)).tolist() == brute_ccs(S)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_two_objectives_dense_grid(seed):
    # continuous random points: ties have probability 0, so the unique argmaxes over a
    # dense grid of weights are all in the CCS
    rng = np.random.default_rng(seed)
    S = rng.normal(size=(12, 2))
    w1 = np.linspace(0, 1, 20001)
    best = set(np.argmax(np.stack([w1, 1 - w1], 1) @ S.T, axis=1).tolist())
    got = set(ccs_indices(S).tolist())
    assert best <= got
    assert got == set(brute_ccs(S))  # and anything extra is optimal on a tiny interval
