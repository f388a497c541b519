"""AV2f on hand-made candidate sets whose answers are worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from v2f_cli.explain.alternatives import (
    ExplainInputError,
    default_parameters,
    find_alternatives,
)


def run(chosen, rows: dict[str, list[float]], *, pref=None, dv=None, mv=None, mc=None, cid="c"):
    """find_alternatives on named rows; returns [(objective, id, target)]."""
    chosen = np.asarray(chosen, dtype=float)
    n = chosen.shape[0]
    ids = list(rows)
    cands = np.array([rows[k] for k in ids], dtype=float).reshape(-1, n)
    alts = find_alternatives(
        chosen,
        cands,
        np.ones(n) if pref is None else np.asarray(pref, float),
        np.ones(n) if dv is None else np.asarray(dv, float),
        cands.max(axis=0) if mv is None else np.asarray(mv, float),
        np.ones(n, dtype=int) if mc is None else np.asarray(mc),
        ids,
        chosen_id=cid,
    )
    return [(a.objective, a.id, a.target) for a in alts]


TWO = {"c": [0, 0], "a": [1, -1], "b": [2, -3], "d": [-1, 1]}


def test_two_objectives_one_each():
    # Objective 0: a and b reach 1; a gives up less on objective 1. Objective 1: only d.
    assert run([0, 0], TWO) == [(0, "a", 1.0), (1, "d", 1.0)]


def test_max_count_raises_the_target():
    # With two per objective, the second is searched at target 2, where only b is left.
    assert run([0, 0], TWO, mc=[2, 2]) == [(0, "a", 1.0), (0, "b", 2.0), (1, "d", 1.0)]


def test_max_count_zero_skips_the_objective():
    assert run([0, 0], TWO, mc=[0, 1]) == [(1, "d", 1.0)]


def test_max_v_caps_the_targets_not_the_candidates():
    # Target 2 would exceed max_v = 1.5, so b is never asked for.
    assert run([0, 0], TWO, mv=[1.5, 1], mc=[2, 2]) == [(0, "a", 1.0), (1, "d", 1.0)]
    # A cap below the first target leaves the objective without alternatives,
    assert run([0, 0], TWO, mv=[0.9, 1]) == [(1, "d", 1.0)]
    # but a candidate above the cap still answers a target below it.
    assert run([0, 0], {"c": [0, 0], "x": [5, 0]}, mv=[1, 0]) == [(0, "x", 1.0)]


def test_target_exactly_at_max_v_is_allowed():
    assert run([0, 0], TWO, mv=[2, 1], mc=[2, 1])[1] == (0, "b", 2.0)


def test_duplicates_do_not_use_up_the_count():
    # t=1: a and b qualify, a is best; t=2: a again (not counted); t=3: only b.
    rows = {"c": [0, 0], "a": [2, -1], "b": [4, -3]}
    assert run([0, 0], rows, mv=[4, 0], mc=[2, 0]) == [(0, "a", 1.0), (0, "b", 3.0)]
    # Counting to max_count exactly (the paper's `count_i <= M_i` would give one more).
    assert len(run([0, 0], rows, mv=[4, 0], mc=[1, 0])) == 1


def test_many_small_steps_jump_to_the_same_answer():
    rows = {"c": [0, 0], "a": [2, -1], "b": [4, -3]}
    got = run([0, 0], rows, dv=[1e-3, 1], mv=[4, 0], mc=[3, 0])
    assert [(o, i) for o, i, _ in got] == [(0, "a"), (0, "b")]
    assert got[1][2] == pytest.approx(2.001)  # first target past a's value


FOUR = {
    "c": [0, 0, 0, 0],
    "a": [1, 1, -5, 0],  # best for objective 0; also improves objective 1 by 1
    "b": [1, 0, -1, -5],
    "e": [0, 2, 0, -1],  # what objective 1 would find
    "f": [-1, -1, 3, 0],
    "g": [0, -2, -2, 1],
}


def test_four_objectives_drop_rule():
    # a improves objective 1 by >= delta_v[1] = 1, so objective 1 leaves D.
    assert run([0, 0, 0, 0], FOUR) == [(0, "a", 1.0), (2, "f", 1.0), (3, "g", 1.0)]


def test_drop_rule_uses_each_objectives_own_step():
    # With delta_v[1] = 2, a's +1 on objective 1 is not enough to drop it.
    got = run([0, 0, 0, 0], FOUR, dv=[1, 2, 1, 1])
    assert [(o, i) for o, i, _ in got] == [(0, "a"), (1, "e"), (2, "f"), (3, "g")]


def test_drop_rule_only_for_improvements_of_a_full_step():
    rows = dict(FOUR, a=[1, 0.5, -5, 0])
    got = run([0, 0, 0, 0], rows)
    assert [(o, i) for o, i, _ in got] == [(0, "a"), (1, "e"), (2, "f"), (3, "g")]


def test_preference_weighs_the_other_objectives():
    rows = {"c": [0, 0, 0], "a": [1, 10, -2], "b": [1, 0, 0]}
    assert run([0, 0, 0], rows, mc=[1, 0, 0]) == [(0, "a", 1.0)]
    assert run([0, 0, 0], rows, pref=[1, 0.1, 1], mc=[1, 0, 0]) == [(0, "b", 1.0)]
    # Objective i's own weight does not enter the search for i.
    assert run([0, 0, 0], rows, pref=[-100, 0.1, 1], mc=[1, 0, 0]) == [(0, "b", 1.0)]


def test_ties_go_to_more_of_the_objective_then_to_the_smaller_id():
    rows = {"c": [0, 0], "x": [1, 0], "y": [2, 0]}
    assert run([0, 0], rows, mc=[1, 0]) == [(0, "y", 1.0)]
    for order in (["c", "b", "a"], ["a", "c", "b"], ["b", "a", "c"]):
        rows = {k: {"c": [0, 0], "a": [1, 0], "b": [1, 0]}[k] for k in order}
        assert run([0, 0], rows, mc=[1, 0]) == [(0, "a", 1.0)]


def test_chosen_is_excluded_by_id():
    rows = {"c": [1, 5], "z": [1, -5]}  # c's row differs from the chosen values passed
    assert run([0, 0], rows, mc=[1, 0]) == [(0, "z", 1.0)]
    assert run([0, 0], rows, mc=[1, 0], cid=None) == [(0, "c", 1.0)]


def test_no_candidate_better_than_chosen():
    rows = {"c": [3, 3], "a": [2, 3], "b": [3, 1]}
    assert run([3, 3], rows) == []


def test_single_candidate_and_empty_set():
    assert run([0, 0], {"c": [0, 0]}) == []
    assert run([0, 0], {}, mv=[0, 0]) == []


def test_alternative_fields():
    chosen = np.array([0.0, 0.0])
    cands = np.array([[0.0, 0.0], [1.0, -1.0]])
    pref = np.array([2.0, 3.0])
    (alt,) = find_alternatives(
        chosen, cands, pref, [1, 1], [1, 1], [1, 1], ["c", "a"], chosen_id="c", names=["p", "q"]
    )
    assert alt.objective == 0 and alt.objective_name == "p" and alt.id == "a"
    assert alt.values == [1.0, -1.0] and alt.deltas == [1.0, -1.0]
    assert alt.utility == pytest.approx(-1.0) and alt.chosen_utility == 0.0


def test_default_parameters():
    dv, mv, mc = default_parameters([0, 10, 7], [[0, 10, 7], [5, 30, 7]])
    assert dv == pytest.approx([0.5, 2.0, 7e-6])
    assert mv.tolist() == [5, 30, 7]
    assert mc.tolist() == [1, 1, 1] and mc.dtype.kind == "i"


def test_defaults_reach_the_best_candidate_despite_rounding():
    # 0.1 + 10 * 0.06 is 0.7000000000000001 in floating point: the top must still count.
    chosen = np.array([0.1])
    cands = np.array([[0.1], [0.7]])
    dv, mv, _ = default_parameters(chosen, cands)
    alts = find_alternatives(chosen, cands, [1.0], dv, mv, [20], ["c", "a"], chosen_id="c")
    assert [a.id for a in alts] == ["a"]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"delta_v": [0, 1]},
        {"delta_v": [-1, 1]},
        {"max_count": [1.5, 1]},
        {"max_count": [-1, 1]},
        {"preference": [1, np.nan]},
        {"ids": ["c", "c"]},
        {"ids": ["c"]},
        {"candidates": np.zeros((2, 3))},
        {"max_v": [1, 1, 1]},
    ],
)
def test_bad_inputs_are_refused(kwargs):
    args = {
        "chosen": np.zeros(2),
        "candidates": np.zeros((2, 2)),
        "preference": np.ones(2),
        "delta_v": np.ones(2),
        "max_v": np.ones(2),
        "max_count": np.ones(2, dtype=int),
        "ids": ["c", "a"],
    } | kwargs
    with pytest.raises(ExplainInputError):
        find_alternatives(**args, chosen_id="c")
