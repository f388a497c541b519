"""Corner weights against hand-computed cases, brute-force enumeration and degenerate sets."""

from __future__ import annotations

import numpy as np
import pytest
from ccs_brute import brute_corners, same_rows
from hypothesis import given, settings
from hypothesis import strategies as st

from v2f_cli.ccs.corners import corner_weights
from v2f_cli.ccs.region import Region, dominance_region


def value_sets(max_objectives=4, max_points=7, integers=True):
    """Small S; integer values make ties and degenerate vertices common on purpose."""
    elem = (
        st.integers(-4, 4).map(float)
        if integers
        else st.floats(-1, 1, allow_nan=False).map(lambda x: round(x, 3))
    )
    return st.integers(2, max_objectives).flatmap(
        lambda n: st.lists(st.lists(elem, min_size=n, max_size=n), min_size=1, max_size=max_points)
    )


def test_two_objectives_by_hand():
    # (3,0) vs (2,2) meet at 3 w1 = 2 -> w1 = 2/3; (2,2) vs (0,3) at 2 = 3 (1 - w1) -> w1 = 1/3
    c = corner_weights(np.array([[3.0, 0.0], [2.0, 2.0], [0.0, 3.0]]))
    assert np.allclose(c.weights, [[1, 0], [2 / 3, 1 / 3], [1 / 3, 2 / 3], [0, 1]])
    assert np.allclose(c.values, [3, 2, 2, 3])


def test_region_by_hand():
    # R_1 = {w1 >= w2}: w1 in [1/2, 1]; the region's own vertex (1/2, 1/2) is a corner
    c = corner_weights(np.array([[3.0, 0.0], [2.0, 2.0], [0.0, 3.0]]), dominance_region(0, 2))
    assert np.allclose(c.weights, [[1, 0], [2 / 3, 1 / 3], [0.5, 0.5]])
    assert np.allclose(c.values, [3, 2, 2])


@pytest.mark.parametrize(
    "S",
    [
        [[1.0, 2.0, 3.0]],  # single point: the simplex vertices
        [[1.0, 1.0, 1.0]] * 5,  # all equal
        [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]],  # collinear, one dominates
        [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]],  # collinear on the tie line
        [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.5, 0.0]],
        [[1e6, -1e6], [-1e6, 1e6]],  # large scale
    ],
)
def test_degenerate_sets(S):
    c = corner_weights(np.array(S))
    W, V = brute_corners(S)
    assert same_rows(c.weights, W)
    assert np.allclose(np.sort(c.values), np.sort(V))


def test_single_point_gives_simplex_vertices():
    c = corner_weights(np.array([[1.0, 2.0, 3.0, 4.0]]))
    assert same_rows(c.weights, np.eye(4))
    assert np.allclose(c.values, [1, 2, 3, 4])


def test_six_objectives_against_brute_force():
    rng = np.random.default_rng(3)
    S = np.round(rng.normal(size=(6, 6)), 2)
    c = corner_weights(S)
    W, _ = brute_corners(S)
    assert same_rows(c.weights, W)


@settings(max_examples=60, deadline=None)
@given(value_sets())
def test_matches_brute_force_integers(S):
    c = corner_weights(np.array(S))
    W, _ = brute_corners(S)
    assert same_rows(c.weights, W)
    # values are V*_S at the corners
    assert np.allclose(c.values, np.max(c.weights @ np.array(S).T, axis=1))


@settings(max_examples=40, deadline=None)
@given(value_sets(integers=False))
def test_matches_brute_force_floats(S):
    c = corner_weights(np.array(S))
    W, _ = brute_corners(S)
    assert same_rows(c.weights, W)


@settings(max_examples=40, deadline=None)
@given(value_sets(max_objectives=4, max_points=6), st.integers(0, 3))
def test_region_matches_brute_force(S, i):
    n = len(S[0])
    region = dominance_region(i % n, n)
    c = corner_weights(np.array(S), region)
    W, _ = brute_corners(S, region.A, region.b)
    assert same_rows(c.weights, W)
    assert np.all(c.weights[:, i % n][:, None] >= c.weights - 1e-9)


def test_general_region():
    # w1 <= 0.3 cuts the simplex; the cut's vertices are corners
    S = np.array([[1.0, 0.0], [0.0, 1.0]])
    c = corner_weights(S, Region(np.array([[1.0, 0.0]]), np.array([0.3])))
    assert np.allclose(c.weights, [[0.3, 0.7], [0.0, 1.0]])


def test_rejects_bad_input():
    with pytest.raises(ValueError):
        corner_weights(np.zeros((0, 3)))
    with pytest.raises(ValueError):
        corner_weights(np.array([[1.0], [2.0]]))
    with pytest.raises(ValueError):
        corner_weights(np.array([[np.nan, 1.0]]))
    with pytest.raises(ValueError, match="interior"):
        # w1 <= 0 and w2 <= 0 leaves nothing of the simplex
        corner_weights(np.array([[1.0, 0.0]]), Region(np.eye(2), np.zeros(2)))
