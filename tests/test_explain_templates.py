"""Sentence templates: exact texts for hand-made cases, and the edge cases."""

from __future__ import annotations

import json

import numpy as np
import pytest

from v2f_cli.envs.vocab import Objective, Vocabulary
from v2f_cli.explain.alternatives import Alternative, ExplainInputError
from v2f_cli.explain.templates import (
    Explanation,
    describe_alternative,
    describe_chosen,
    explain,
    format_signed,
    format_value,
    join_words,
)

ANT = Vocabulary(
    objectives=[
        Objective(name="ctrl", short="Rctrl", phrase="control cost", direction="minimize"),
        Objective(name="contact", short="Rcont", phrase="contact cost", direction="minimize"),
        Objective(name="survive", short="Rsurv", phrase="survival reward", direction="maximize"),
        Objective(name="forward", short="Rfor", phrase="forward reward", direction="maximize"),
    ],
)
CHOSEN = [-5.025, -4.0, 92.546, 0.818]  # the paper's Figure 3 values
ALT = [-3.095, -4.0, 45.046, 0.398]  # better control cost, much less survival and progress
OTHER = [-5.056, -2.047, 84.664, 0.644]  # better contact cost


def vocab(*dirs: str, units: list[str] | None = None) -> Vocabulary:
    units = units or [""] * len(dirs)
    return Vocabulary(
        objectives=[
            Objective(name=f"o{j}", short=f"R{j}", phrase=f"thing {j}", direction=d, unit=u)
            for j, (d, u) in enumerate(zip(dirs, units, strict=True))
        ],
    )


def alt(values, chosen, pref, objective=0, id_="p1") -> Alternative:
    values, chosen, pref = (np.asarray(x, dtype=float) for x in (values, chosen, pref))
    return Alternative(
        objective=objective,
        objective_name=f"o{objective}",
        target=float(values[objective]),
        id=id_,
        values=values.tolist(),
        deltas=(values - chosen).tolist(),
        utility=float(values @ pref),
        chosen_utility=float(chosen @ pref),
    )


def test_paper_style_ant_example():
    ex = explain(ANT, "sel", CHOSEN, [CHOSEN, ALT, OTHER], ["sel", "p7", "p3"], np.ones(4))
    assert ex.sentences == [
        "I aim to maximize the survival reward and the forward reward while minimizing the "
        "control cost and the contact cost. I plan to carry out policy sel. "
        "The Rctrl is -5.03, Rcont is -4.00, Rsurv is 92.55, and Rfor is 0.82.",
        "I could improve Rctrl to -3.10 (+1.93) by carrying out policy p7 instead. However, this "
        "would worsen Rsurv to 45.05 (-47.50) and Rfor to 0.40 (-0.42). It would leave Rcont at "
        "-4.00 unchanged. I decided not to do that because the improvement in Rctrl is not worth "
        "the deterioration in Rsurv and Rfor: under my preference the alternative scores 38.35 "
        "against my 84.34.",
        "I could improve Rcont to -2.05 (+1.95) by carrying out policy p3 instead. However, this "
        "would worsen Rctrl to -5.06 (-0.03), Rsurv to 84.66 (-7.88), and Rfor to 0.64 (-0.17). "
        "I decided not to do that because the improvement in Rcont is not worth the "
        "deterioration in Rctrl, Rsurv, and Rfor: under my preference the alternative scores "
        "78.21 against my 84.34.",
    ]
    assert [a.id for a in ex.alternatives] == ["p7", "p3"]
    assert ex.sentences[1:] == [a.sentence for a in ex.alternatives]


def test_join_words():
    assert join_words([]) == ""
    assert join_words(["a"]) == "a"
    assert join_words(["a", "b"]) == "a and b"
    assert join_words(["a", "b", "c"]) == "a, b, and c"


def test_number_formatting():
    assert format_value(-0.001) == "0.00"
    assert format_value(2.345, 1) == "2.3"
    assert format_signed(1.925) in ("+1.93", "+1.92")  # whatever rounding gives, with a sign
    assert format_signed(-0.42) == "-0.42"
    assert format_signed(0.0) == "0.00"
    assert format_signed(-0.001) == "0.00"


@pytest.mark.parametrize(
    ("dirs", "aim"),
    [
        (["maximize"], "I aim to maximize the thing 0."),
        (["minimize"], "I aim to minimize the thing 0."),
        (["maximize", "maximize"], "I aim to maximize the thing 0 and the thing 1."),
        (
            ["minimize", "minimize", "minimize"],
            "I aim to minimize the thing 0, the thing 1, and the thing 2.",
        ),
        (
            ["minimize", "maximize", "maximize", "maximize"],
            "I aim to maximize the thing 1, the thing 2, and the thing 3 while minimizing the "
            "thing 0.",
        ),
    ],
)
def test_describe_chosen_aims(dirs, aim):
    text = describe_chosen(vocab(*dirs), np.arange(len(dirs)) + 0.5, "pid")
    assert text.startswith(aim + " I plan to carry out policy pid. The R0 is 0.50")


def test_describe_chosen_value_lists():
    assert describe_chosen(vocab("maximize"), [1], "x").endswith("The R0 is 1.00.")
    two = describe_chosen(vocab("maximize", "minimize"), [1, -2], "x")
    assert two.endswith("The R0 is 1.00 and R1 is -2.00.")
    units = describe_chosen(vocab("maximize", "minimize", units=["m", ""]), [1, -2], "x", 1)
    assert units.endswith("The R0 is 1.0 m and R1 is -2.0.")


def test_alternative_that_dominates_says_so_and_is_better():
    a = alt([2, 1], [1, 1], [1, 1])
    assert describe_alternative(vocab("maximize", "minimize"), a, [1, 1], a.chosen_utility) == (
        "I could improve R0 to 2.00 (+1.00) by carrying out policy p1 instead. It would worsen "
        "no objective, so it dominates my policy. It would leave R1 at 1.00 unchanged. Under my "
        "preference the alternative scores 3.00 against my 2.00, so it would be the better choice."
    )


def test_alternative_better_despite_a_loss():
    a = alt([3, 0], [1, 1], [1, 1])
    text = describe_alternative(vocab("maximize", "maximize"), a, [1, 1], a.chosen_utility)
    assert text == (
        "I could improve R0 to 3.00 (+2.00) by carrying out policy p1 instead. However, this "
        "would worsen R1 to 0.00 (-1.00). Under my preference the alternative scores 3.00 against "
        "my 2.00: the improvement in R0 outweighs the deterioration in R1, so it would be the "
        "better choice."
    )
    assert "not worth" not in text


def test_alternative_with_equal_utility():
    a = alt([2, 0], [1, 1], [1, 1])
    text = describe_alternative(vocab("maximize", "maximize"), a, [1, 1], a.chosen_utility)
    assert text.endswith(
        "Under my preference the alternative scores 2.00 against my 2.00, so neither is better "
        "than the other."
    )


def test_all_deltas_zero():
    a = alt([1, 1], [1, 1], [1, 1])
    assert describe_alternative(vocab("maximize", "minimize"), a, [1, 1], 2.0) == (
        "I could carry out policy p1 instead. It would leave every objective unchanged. Under my "
        "preference the alternative scores 2.00 against my 2.00, so neither is better than the "
        "other."
    )


def test_small_changes_and_close_utilities_get_more_decimals():
    a = alt([1.003, 0.9], [1.0, 1.0], [1, 0.0305])
    text = describe_alternative(vocab("maximize", "maximize"), a, [1, 1], a.chosen_utility)
    assert "improve R0 to 1.003 (+0.003)" in text
    assert "worsen R1 to 0.90 (-0.10)" in text
    # 1.03045 (in binary just below) against 1.0305: 4 decimals tell them apart.
    assert "scores 1.0304 against my 1.0305" in text
    assert "not worth" in text


def test_change_below_tolerance_is_unchanged():
    a = alt([2, 1 + 1e-12], [1, 1], [1, 1])
    text = describe_alternative(vocab("maximize", "maximize"), a, [1, 1], a.chosen_utility)
    assert "leave R1 at 1.00 unchanged" in text and "dominates" in text


def test_explain_single_candidate():
    ex = explain(ANT, "sel", CHOSEN, [CHOSEN], ["sel"], np.ones(4))
    assert ex.alternatives == []
    assert ex.sentences[0].startswith("I aim to maximize")
    assert ex.sentences[1:] == [
        "No other policy was evaluated, so there is no alternative to weigh against this one."
    ]
    assert ex.candidates == 1


def test_explain_chosen_is_the_only_best():
    worse = [[-6.0, -4.5, 90.0, 0.5], [-5.5, -4.0, 92.0, 0.8]]
    ex = explain(ANT, "sel", CHOSEN, [CHOSEN, *worse], ["sel", "a", "b"], np.ones(4))
    assert ex.alternatives == []
    assert ex.sentences[1] == (
        "None of the 2 other evaluated policies improves an objective by at least its step "
        "(--delta-v), so "
        "there is no alternative to weigh against this one."
    )


def test_explain_data_and_parameters():
    ex = explain(
        ANT, "sel", CHOSEN, [CHOSEN, ALT, OTHER], ["sel", "p7", "p3"], np.ones(4), max_count=[2] * 4
    )
    p = ex.parameters
    assert p.defaulted == ["delta_v", "max_v"]
    assert p.max_count == [2, 2, 2, 2]
    assert p.max_v == pytest.approx([-3.095, -2.047, 92.546, 0.818])
    assert ex.chosen.utility == pytest.approx(sum(CHOSEN))
    assert [o.short for o in ex.objectives] == ["Rctrl", "Rcont", "Rsurv", "Rfor"]
    for a in ex.alternatives:
        assert a.utility == pytest.approx(sum(a.values))
        assert a.deltas == pytest.approx(np.subtract(a.values, CHOSEN).tolist())
    back = Explanation.model_validate(json.loads(ex.model_dump_json()))
    assert back == ex


def test_explain_refuses_mismatched_inputs():
    with pytest.raises(ExplainInputError):
        explain(ANT, "sel", CHOSEN[:3], [CHOSEN], ["sel"], np.ones(4))
    with pytest.raises(ExplainInputError):
        explain(ANT, "sel", CHOSEN, [CHOSEN], ["sel"], np.ones(3))
    with pytest.raises(ExplainInputError):
        explain(ANT, "sel", CHOSEN, [CHOSEN], ["sel"], np.ones(4), decimals=-1)
