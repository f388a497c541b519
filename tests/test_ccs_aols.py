"""AOLS: recovers a finite set's CCS, proposes the right weights, serialises exactly."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from v2f_cli.ccs.aols import AOLS
from v2f_cli.ccs.bound import optimistic_bound, relative_improvement
from v2f_cli.ccs.corners import scalarised_max
from v2f_cli.ccs.prune import ccs_indices
from v2f_cli.ccs.region import dominance_region


def run_to_convergence(aols, candidates, max_steps=500):
    """Drive AOLS with an exact solver: the best candidate policy for each weight."""
    steps = 0
    while (w := aols.next_weight()) is not None and steps < max_steps:
        best = int(np.argmax(candidates @ w))
        aols.add_solution(w, candidates[best], label={"candidate": best})
        steps += 1
    return steps


def as_set(X):
    return {tuple(np.round(x, 9)) for x in X}


@pytest.mark.parametrize(("n", "seed"), [(2, 0), (2, 1), (3, 2), (3, 3), (4, 4), (4, 5)])
def test_recovers_ccs_of_finite_set(n, seed):
    rng = np.random.default_rng(seed)
    C = rng.normal(size=(30, n))
    aols = AOLS(n, epsilon=1e-7)
    steps = run_to_convergence(aols, C)
    assert steps < 500
    assert aols.converged and aols.delta_max < 1e-7 + 1e-9
    assert as_set(aols.values) == as_set(C[ccs_indices(C)])
    assert sorted(m.label["candidate"] for m in aols.members) == ccs_indices(C).tolist()


def test_recovers_ccs_with_v_max():
    rng = np.random.default_rng(7)
    C = np.abs(rng.normal(size=(25, 3)))
    aols = AOLS(3, epsilon=1e-7, v_max=C.max(axis=0) + 0.1)
    run_to_convergence(aols, C)
    assert aols.converged and as_set(aols.values) == as_set(C[ccs_indices(C)])


def test_extremes_first_then_marginal():
    aols = AOLS(3)
    assert aols.delta_max == math.inf and not aols.converged
    for i in range(3):
        w = aols.next_weight()
        assert np.array_equal(w, np.eye(3)[i])
        aols.add_solution(w, np.eye(3)[i])
    assert len(aols.unexplored_extremes) == 0
    # S = unit vectors: the only other corner is the centre, improvement 1 - 1/3 (+eps)
    assert np.allclose(aols.next_weight(), [1 / 3, 1 / 3, 1 / 3])
    assert aols.delta_max == pytest.approx(2 / 3 + aols.epsilon)
    assert aols.delta_r == pytest.approx((2 / 3 + 1e-3) / (1 + 1e-3))


def test_delta_r_is_zero_once_the_gap_is_within_epsilon_even_where_v_us_is_zero():
    # S = {(1, -1), (-1, 1)}: at the centre V*_S = 0, so V_US = Delta = epsilon there
    aols = AOLS(2)
    aols.add_solution(np.array([1.0, 0.0]), np.array([1.0, -1.0]))
    aols.add_solution(np.array([0.0, 1.0]), np.array([-1.0, 1.0]))
    assert np.allclose(aols.marginal_weight, [0.5, 0.5])
    # the LP reaches (1 + eps, 1 + eps): V_US = Delta = 1 + eps at the centre
    assert aols.delta_max == pytest.approx(1 + aols.epsilon) and aols.delta_r == 1.0
    aols.add_solution(np.array([0.5, 0.5]), np.array([1.0, -1.0]))  # nothing better there
    assert aols.converged and aols.delta_max == pytest.approx(aols.epsilon)
    # every corner's improvement is epsilon; at the centre V_US is epsilon too, so the
    # ratio there is 1, as if nothing were known
    (centre,) = np.flatnonzero(np.isclose(aols.corner_weights[:, 0], 0.5))
    assert aols.improvements[centre] == pytest.approx(aols.bounds[centre])
    assert relative_improvement(aols.improvements[centre], aols.bounds[centre]) == 1.0
    assert aols.delta_r == 0.0


def test_add_solution_reports_entry():
    aols = AOLS(2)
    assert aols.add_solution([1, 0], [1.0, 0.0], "a") is True
    assert aols.add_solution([1, 0], [1.0, 0.0], "dup") is False  # duplicate: older kept
    assert aols.add_solution([0, 1], [0.5, -1.0], "dominated") is False
    assert aols.add_solution([0, 1], [0.0, 1.0], "b") is True
    assert aols.labels == ["a", "b"]
    assert aols.add_solution([1, 0], [2.0, 0.0], "better") is True  # PPO improved
    assert aols.labels == ["b", "better"] and aols.ids == [1, 2]  # ids go to members only
    assert len(aols.explored) == 5 and [e.entered for e in aols.explored] == [
        True,
        False,
        False,
        True,
        True,
    ]


def test_a_member_offered_untrained_explores_no_weight():
    # S = {(1, 0)} solved at e_1; the untrained policy (0.2, 0.9) is offered without a
    # weight: it joins S, but e_2 stays unexplored, so AOLS still proposes it, with an
    # infinite improvement (no cap on objective 2)
    aols = AOLS(2, epsilon=0.0)
    aols.add_solution([1, 0], [1.0, 0.0], "a")
    assert aols.add_member([0.2, 0.9], "init") is True
    assert aols.labels == ["a", "init"] and aols.ids == [0, 1]
    assert len(aols.explored) == 1
    assert np.array_equal(aols.next_weight(), [0.0, 1.0])
    assert aols.delta_max == math.inf
    # once e_2 is solved at (0, 1) the corners are those of the three points, and the
    # bound holds constraints for the two solved weights only: at the corner between
    # (1, 0) and (0.2, 0.9), w = (0.9, 0.8) / 1.7, the LP's optimum is the vertex
    # v = (1, 1) of w'.v <= V*_S(w') at e_1 and e_2, so Delta = w.(1, 1) - w.(1, 0)
    aols.add_solution([0, 1], [0.0, 1.0], "b")
    corner = np.array([0.9, 0.8]) / 1.7
    k = int(np.argmin(np.abs(aols.corner_weights - corner).sum(axis=1)))
    assert np.allclose(aols.corner_weights[k], corner)
    assert aols.improvements[k] == pytest.approx(0.8 / 1.7)
    # a dominated offer does not enter, and one that makes a member redundant evicts it
    assert aols.add_member([0.1, 0.8], "worse") is False
    assert aols.add_member([0.3, 0.95], "better") is True
    assert aols.labels == ["a", "b", "better"]
    copy = AOLS.from_dict(json.loads(json.dumps(aols.to_dict())))
    assert copy.labels == aols.labels and len(copy.explored) == 2
    assert np.array_equal(copy.improvements, aols.improvements)


def test_bound_uses_current_values_not_stale_ones():
    aols = AOLS(2, epsilon=0.0)
    aols.add_solution([1, 0], [1.0, 0.0])
    aols.add_solution([0, 1], [0.0, 1.0])
    aols.add_solution([1, 0], [3.0, 0.0])  # e_1 explored twice; S now reaches 3 there
    W = aols.explored_weights
    u_now = scalarised_max(aols.values, W)
    assert u_now.tolist() == [3.0, 1.0, 3.0]
    for w, b in zip(aols.corner_weights, aols.bounds, strict=True):
        assert b == pytest.approx(optimistic_bound(w, W, u_now, 0.0))
    # with the stale u' = 1 at e_1 the bound at the middle corner would be too low
    mid = aols.corner_weights[1]
    stale = optimistic_bound(mid, W, [1.0, 1.0, 3.0], 0.0)
    assert aols.bounds[1] > stale


@pytest.mark.parametrize("i", [0, 1, 2])
def test_region_restriction(i):
    rng = np.random.default_rng(11 + i)
    C = rng.normal(size=(20, 3))
    aols = AOLS(3, epsilon=1e-7, region=dominance_region(i, 3))
    first = aols.next_weight()
    assert np.array_equal(first, np.eye(3)[i])
    proposed = []
    while (w := aols.next_weight()) is not None and len(proposed) < 200:
        proposed.append(w)
        aols.add_solution(w, C[np.argmax(C @ w)])
    assert aols.converged
    P = np.array(proposed)
    assert np.all(P[:, i][:, None] >= P - 1e-9)  # every weight in R_i
    assert np.all(aols.corner_weights[:, i][:, None] >= aols.corner_weights - 1e-9)
    # S covers R_i: V*_S equals the true V* on a sample of R_i
    W = rng.dirichlet(np.ones(3), 500)
    W = W[np.all(W[:, [i]] >= W, axis=1)]
    assert np.allclose(scalarised_max(aols.values, W), scalarised_max(C, W))


def test_switching_region_keeps_s():
    aols = AOLS(2, region=dominance_region(0, 2))
    aols.add_solution([1, 0], [1.0, 0.0])
    aols.set_region(dominance_region(1, 2))
    assert np.array_equal(aols.next_weight(), [0.0, 1.0])
    assert aols.values.tolist() == [[1.0, 0.0]]


def test_corner_mode_cycles_and_recovers_ccs():
    rng = np.random.default_rng(21)
    C = rng.normal(size=(20, 3))
    aols = AOLS(3, mode="corner")
    for _ in range(300):
        if aols.converged:
            break
        w = aols.next_weight()
        aols.add_solution(w, C[np.argmax(C @ w)])
    assert aols.converged
    assert as_set(aols.values) == as_set(C[ccs_indices(C)])
    # converged or not, corner mode always proposes the least recently explored corner
    w = aols.next_weight()
    assert w is not None
    aols.add_solution(w, C[np.argmax(C @ w)])
    assert not np.array_equal(aols.next_weight(), w)


def test_round_trip_is_exact():
    rng = np.random.default_rng(5)
    C = rng.normal(size=(15, 3))
    aols = AOLS(3, epsilon=1e-4, v_max=[2.0, math.inf, 3.0], region=dominance_region(1, 3))
    for _ in range(6):
        w = aols.next_weight()
        if w is None:
            break
        aols.add_solution(w, C[np.argmax(C @ w)], label={"snapshot": "s1", "w": w.tolist()})
    data = aols.to_dict()
    back = AOLS.from_dict(json.loads(json.dumps(data, allow_nan=False)))
    assert back.to_dict() == data
    assert np.array_equal(back.corner_weights, aols.corner_weights)
    assert np.array_equal(back.improvements, aols.improvements)
    a, b = aols.next_weight(), back.next_weight()
    assert (a is None and b is None) or np.array_equal(a, b)
    assert back.summary() == aols.summary()


def test_summary_is_json_safe_with_infinite_bounds():
    aols = AOLS(2)
    aols.add_solution([1, 0], [1.0, 0.0], "a")
    s = aols.summary()
    json.dumps(s.model_dump(), allow_nan=False)
    assert s.delta_max is None and s.improvements[-1] is None
    assert [m.model_dump() for m in s.members] == [{"id": 0, "value": [1.0, 0.0], "label": "a"}]


def test_rejects_bad_input():
    with pytest.raises(ValueError):
        AOLS(1)
    with pytest.raises(ValueError):
        AOLS(2, mode="random")
    aols = AOLS(2)
    with pytest.raises(ValueError):
        aols.add_solution([0.5, 0.6], [1.0, 0.0])  # not on the simplex
    with pytest.raises(ValueError):
        aols.add_solution([1.0, 0.0], [1.0, 0.0, 2.0])
    with pytest.raises(ValueError):
        aols.add_solution([1.0, 0.0], [np.nan, 0.0])
    with pytest.raises(ValueError):
        AOLS.from_dict({"format": "something else"})


def test_engine_does_not_import_torch():
    import subprocess
    import sys

    code = "import sys, v2f_cli.ccs; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr


def test_set_v_max_changes_the_bound_and_round_trips():
    # S = {e1, e2} explored at e1 and e2 with epsilon 0: at the corner (1/2, 1/2) the LP
    # gives max (v1 + v2) / 2 s.t. v1 <= 1, v2 <= 1 (and v <= v_max), against
    # V*_S = 1/2. So Delta = 1/2 with loose caps, and 0.8 - 1/2 = 0.3 with caps 0.8.
    a = AOLS(2, epsilon=0.0)
    a.add_solution(np.array([1.0, 0.0]), np.array([1.0, 0.0]))
    assert a.next_weight().tolist() == [0.0, 1.0]
    a.add_solution(np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    a.set_v_max(np.array([5.0, 5.0]))
    assert a.delta_max == pytest.approx(0.5)
    a.set_v_max(np.array([0.8, 0.8]))
    assert a.delta_max == pytest.approx(0.3)
    assert a.marginal_weight == pytest.approx([0.5, 0.5])
    b = AOLS.from_dict(json.loads(json.dumps(a.to_dict())))
    assert b.v_max.tolist() == [0.8, 0.8] and b.delta_max == pytest.approx(0.3)


def test_one_point_that_later_segments_fall_short_of_is_not_a_complete_ccs():
    """The mo-halfcheetah collapse: training under e_1 reached p; under e_2 it fell
    short of p (q is dominated by p), so S = {p} and both corners are explored. Trusting
    the solver to epsilon there made the improvement epsilon everywhere and AOLS reported
    a complete CCS although the known front (1, 0), (0.2, 0.9) beats p at e_2."""
    p, q = np.array([0.8, 0.3]), np.array([0.5, 0.1])
    aols = AOLS(2, epsilon=1e-3)
    aols.add_solution([1, 0], p)
    aols.add_solution([0, 1], q)
    assert as_set(aols.values) == {tuple(p)} and len(aols.unexplored_extremes) == 0
    # at e_2 the solver reached 0.1 where S reaches 0.3: it was at least 0.2 from optimal
    assert aols.solver_slack(scalarised_max(aols.values, aols.explored_weights)).tolist() == [
        pytest.approx(1e-3),
        pytest.approx(0.2),
    ]
    assert not aols.converged and aols.delta_max == pytest.approx(0.2)
    assert aols.delta_r > 0.3 and np.allclose(aols.next_weight(), [0, 1])
    # the exact solver at e_2 then finds the front's point and closes that gap
    aols.add_solution([0, 1], np.array([0.2, 0.9]))
    assert len(aols.values) == 2
    run_to_convergence(aols, np.array([[1.0, 0.0], [0.2, 0.9], p]))
    assert aols.converged
