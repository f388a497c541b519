"""Properties over random candidate sets: the sentences never disagree with the numbers."""

from __future__ import annotations

import re

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from v2f_cli.envs.vocab import Objective, Vocabulary
from v2f_cli.explain.alternatives import default_parameters, find_alternatives, tolerance
from v2f_cli.explain.templates import explain, format_signed, format_value

NUM = r"[+-]?\d+(?:\.\d+)?"
MOVED = re.compile(rf"(R\d+) to ({NUM}) \(({NUM})\)")
KEPT = re.compile(rf"(R\d+) at ({NUM})")
SCORES = re.compile(rf"the alternative scores ({NUM}) against my ({NUM})")
IS = re.compile(rf"(R\d+) is ({NUM})")

number = st.one_of(
    st.integers(-5, 5).map(float),  # ties and zero deltas
    st.floats(-1000, 1000, allow_nan=False, allow_infinity=False),
)


@st.composite
def problems(draw):
    n = draw(st.integers(1, 4))
    k = draw(st.integers(1, 7))
    cands = np.array(
        draw(st.lists(st.lists(number, min_size=n, max_size=n), min_size=k, max_size=k))
    )
    pref = np.array(
        draw(st.lists(st.one_of(st.just(1.0), st.floats(-2, 2)), min_size=n, max_size=n))
    )
    if draw(st.booleans()):
        chosen_row = int(np.argmax(cands @ pref))  # the run's own selection rule
    else:
        chosen_row = draw(st.integers(0, k - 1))  # chosen some other way
    ids = [f"p{r}" for r in range(k)]
    dv, _, _ = default_parameters(cands[chosen_row], cands)
    dv = dv * 10 / draw(st.integers(1, 30))  # from one step per range to thirty
    max_count = np.array(draw(st.lists(st.integers(0, 3), min_size=n, max_size=n)))
    decimals = draw(st.integers(0, 4))
    dirs = draw(st.lists(st.sampled_from(["maximize", "minimize"]), min_size=n, max_size=n))
    vocab = Vocabulary(
        objectives=[
            Objective(name=f"o{j}", short=f"R{j}", phrase=f"thing {j}", direction=d)
            for j, d in enumerate(dirs)
        ],
    )
    return vocab, cands, pref, chosen_row, ids, dv, max_count, decimals


def decimals_of(text: str) -> int:
    return len(text.split(".")[1]) if "." in text else 0


def check_moved(text, j, alt, decimals):
    value, delta = text
    d = decimals_of(value)
    assert d >= decimals and decimals_of(delta) == d
    assert value == format_value(alt.values[j], d)
    assert delta == format_signed(alt.deltas[j], d)
    assert float(delta) != 0  # a change is never shown as +0.00


@settings(max_examples=300, deadline=None)
@given(problems())
def test_sentences_agree_with_numbers(problem):
    vocab, cands, pref, chosen_row, ids, dv, max_count, decimals = problem
    chosen = cands[chosen_row]
    n = chosen.shape[0]
    ex = explain(
        vocab,
        ids[chosen_row],
        chosen,
        cands,
        ids,
        pref,
        delta_v=dv,
        max_count=max_count,
        decimals=decimals,
    )
    u_mine = ex.chosen.utility
    assert np.isclose(u_mine, chosen @ pref, rtol=1e-12, atol=1e-12)

    # The chosen policy's description shows its values, rounded, in order.
    assert IS.findall(ex.sentences[0]) == [
        (f"R{j}", format_value(chosen[j], decimals)) for j in range(n)
    ]

    for a in ex.alternatives:
        text = a.sentence
        assert a.id != ids[chosen_row]
        assert np.isclose(a.utility, np.dot(a.values, pref), rtol=1e-12, atol=1e-12)
        assert a.deltas == (np.asarray(a.values) - chosen).tolist()

        improve = re.search(r"I could improve (.*?) by carrying out policy \S+ instead\.", text)
        worsen = re.search(r"However, this would worsen (.*?\))\.", text)
        kept = re.search(r"It would leave (.*?) unchanged\.", text)
        seen = []
        for match, sign in ((improve, 1), (worsen, -1)):
            for short, value, delta in MOVED.findall(match.group(1)) if match else []:
                j = int(short[1:])
                seen.append(j)
                assert np.sign(a.deltas[j]) == sign  # the verb matches the sign
                assert delta.startswith("+" if sign > 0 else "-")
                check_moved((value, delta), j, a, decimals)
        if kept and kept.group(1) == "every objective":
            assert not seen
            unchanged = list(range(n))
        else:
            unchanged = []
            for short, value in KEPT.findall(kept.group(1)) if kept else []:
                j = int(short[1:])
                unchanged.append(j)
                assert value == format_value(a.values[j], decimals)
        for j in unchanged:
            scale = max(abs(chosen[j]), abs(a.values[j]))
            assert abs(a.deltas[j]) <= tolerance(scale)
        assert sorted(seen + unchanged) == list(range(n))  # every objective, once
        assert improve and int(MOVED.findall(improve.group(1))[0][0][1:]) == a.objective

        ((u_alt_text, u_mine_text),) = SCORES.findall(text)
        d = decimals_of(u_alt_text)
        assert d >= decimals and decimals_of(u_mine_text) == d
        assert u_alt_text == format_value(a.utility, d)
        assert u_mine_text == format_value(u_mine, d)
        tol = tolerance(max(abs(a.utility), abs(u_mine)))
        worse, better = a.utility < u_mine - tol, a.utility > u_mine + tol
        if u_alt_text == u_mine_text:
            assert not (worse or better)  # different utilities never print the same
        assert ("I decided not to do that" in text) == worse
        assert ("not worth" in text) <= worse
        assert ("better choice" in text) == better
        assert ("neither is better" in text) == (not worse and not better)
        assert ("dominates" in text) == (worsen is None and improve is not None)


def reference_av2f(chosen, cands, pref, dv, mv, mc, ids, chosen_id):
    """AV2f step by step, every target tried (no jumps), with the same readings."""
    n = chosen.shape[0]
    others = [r for r, cid in enumerate(ids) if cid != chosen_id]
    pool = cands[others]
    todo, out = list(range(n)), []
    while todo:
        i = todo.pop(0)
        rest = [j for j in range(n) if j != i]
        other_u = pool[:, rest] @ pref[rest]
        got: list[str] = []
        k = 0
        while pool.shape[0] and len(got) < mc[i]:
            k += 1
            t = chosen[i] + k * dv[i]
            if t > mv[i] + tolerance(mv[i]):
                break
            feas = [r for r in range(len(others)) if pool[r, i] >= t - tolerance(t)]
            if not feas:
                break
            best = min(feas, key=lambda r: (-other_u[r], -pool[r, i], ids[others[r]]))
            if ids[others[best]] in got:
                continue
            got.append(ids[others[best]])
            out.append((i, ids[others[best]], float(t)))
            for j in rest:
                if j in todo and pool[best, j] >= chosen[j] + dv[j] - tolerance(chosen[j] + dv[j]):
                    todo.remove(j)
    return out


@settings(max_examples=300, deadline=None)
@given(problems())
def test_av2f_matches_the_step_by_step_reference(problem):
    _, cands, pref, chosen_row, ids, dv, max_count, _ = problem
    chosen = cands[chosen_row]
    _, mv, _ = default_parameters(chosen, cands)
    alts = find_alternatives(chosen, cands, pref, dv, mv, max_count, ids, chosen_id=ids[chosen_row])
    got = [(a.objective, a.id, a.target) for a in alts]
    assert got == reference_av2f(chosen, cands, pref, dv, mv, max_count, ids, ids[chosen_row])
    for a in alts:
        i = a.objective
        assert a.values[i] >= a.target - tolerance(a.target)
        assert chosen[i] + dv[i] - tolerance(a.target) <= a.target <= mv[i] + tolerance(mv[i])
    for i in range(chosen.shape[0]):
        assert sum(a.objective == i for a in alts) <= max_count[i]


@settings(max_examples=200, deadline=None)
@given(problems())
def test_defaults_find_an_alternative_wherever_one_exists(problem):
    """With the defaults, an objective some other policy beats by a step is never left bare:
    it has an alternative, or an earlier alternative already improves it by a step."""
    _, cands, pref, chosen_row, ids, _, _, _ = problem
    chosen = cands[chosen_row]
    dv, mv, mc = default_parameters(chosen, cands)
    alts = find_alternatives(chosen, cands, pref, dv, mv, mc, ids, chosen_id=ids[chosen_row])
    for i in range(chosen.shape[0]):
        t = chosen[i] + dv[i]
        beaten = any(cands[r, i] >= t - tolerance(t) for r in range(len(ids)) if r != chosen_row)
        covered = any(a.values[i] >= t - tolerance(t) for a in alts)
        assert covered == beaten
