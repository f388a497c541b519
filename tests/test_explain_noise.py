"""Noise and reasons: differences the episodes cannot tell apart, and why no alternative.

Two objectives (R0, R1), preference (1, 1). The chosen policy sits at (0, 10);
the alternative gains on R0 and loses on R1. Its episodes are built so that the
spread, and so the noise, is known by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from v2f_cli.envs.vocab import Objective, Vocabulary
from v2f_cli.explain.noise import NOISE_Z, difference_noise, standard_error
from v2f_cli.explain.templates import explain

TWO = Vocabulary(
    objectives=[
        Objective(name=f"o{j}", short=f"R{j}", phrase=f"thing {j}", direction="maximize")
        for j in range(2)
    ]
)
PREF = [1.0, 1.0]


def episodes(mean, spread):
    """Four episodes with the given means and sample std ``spread`` in both columns; the
    columns vary independently, so the utility R0 + R1 has sample std sqrt(2) * spread."""
    offsets = np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]])
    return (np.asarray(mean, dtype=float) + offsets * spread * np.sqrt(3) / 2).tolist()


def test_standard_error_and_difference_noise_by_hand():
    x = episodes([1.0, 2.0], 2.0)
    np.testing.assert_allclose(standard_error(x), [1.0, 1.0])  # 2 / sqrt(4)
    np.testing.assert_allclose(difference_noise(x, x), [NOISE_Z * np.sqrt(2)] * 2)
    assert standard_error([[1.0, 2.0]]) is None and difference_noise([[1.0]], x) is None


def run(alt_mean, spread):
    chosen = [0.0, 10.0]
    returns = {"me": episodes(chosen, spread), "alt": episodes(alt_mean, spread)}
    return explain(
        TWO, "me", chosen, [chosen, alt_mean], ["me", "alt"], PREF, episode_returns=returns
    )


def test_a_difference_inside_the_noise_is_marked():
    # gain 1 on R0, loss 7 on R1; noise 2 * sqrt(2 * 2**2 / 4) = 2.83 per objective and
    # 2 * sqrt(2 * 8 / 4) = 4 on the utility, whose gap is 6
    ex = run([1.0, 3.0], spread=2.0)
    (a,) = ex.alternatives
    assert a.noise is not None
    assert a.noise.deltas == pytest.approx([2 * np.sqrt(2)] * 2)
    assert a.within_noise == [True, False]
    assert "R0 to 1.00 (+1.00, within the noise of ±2.83)" in a.sentence
    assert "R1 to 3.00 (-7.00)" in a.sentence  # outside the noise: not marked
    # the gain cannot be told apart, so no trade-off "not worth it" is claimed
    assert "not worth" not in a.sentence
    assert "I decided not to do that because under my preference" in a.sentence
    assert a.utility_within_noise is False and a.noise.utility == pytest.approx(4.0)
    assert "2 standard errors" in ex.noise_rule


def test_a_difference_far_outside_the_noise_is_not_marked():
    ex = run([1.0, 3.0], spread=0.01)
    (a,) = ex.alternatives
    assert a.within_noise == [False, False] and a.utility_within_noise is False
    assert "within the noise" not in a.sentence
    assert "the improvement in R0 is not worth the deterioration in R1" in a.sentence


def test_a_utility_gap_inside_the_noise_claims_no_winner():
    ex = run([1.0, 8.0], spread=2.0)  # utility 9 against 10, noise 4
    (a,) = ex.alternatives
    assert a.utility_within_noise is True
    assert "cannot tell which is better" in a.sentence
    assert "decided not to" not in a.sentence and "better choice" not in a.sentence


def test_one_episode_has_no_noise_to_judge():
    chosen, other = [0.0, 10.0], [1.0, 7.0]
    returns = {"me": [chosen], "alt": [other]}
    ex = explain(TWO, "me", chosen, [chosen, other], ["me", "alt"], PREF, episode_returns=returns)
    (a,) = ex.alternatives
    assert a.noise is None and a.within_noise is None
    assert "within the noise" not in a.sentence


# ---------------------------------------------------------------- no alternative: why


CHOSEN = [0.0, 10.0]
CANDIDATES = [CHOSEN, [5.0, 4.0], [-1.0, 9.0]]  # "a" improves R0 by 5; nothing improves R1
IDS = ["me", "a", "b"]


def no_alt(**params):
    ex = explain(TWO, "me", CHOSEN, CANDIDATES, IDS, PREF, delta_v=[1.0, 1.0], **params)
    assert ex.alternatives == [] and ex.no_alternative is not None
    return ex.no_alternative, ex.sentences[1]


def test_no_candidate_improves_by_its_step():
    ex = explain(TWO, "me", CHOSEN, CANDIDATES, IDS, PREF, delta_v=[6.0, 1.0])
    assert ex.no_alternative is not None
    assert ex.no_alternative.causes == {"o0": "step", "o1": "step"}
    assert ex.sentences[1].startswith("None of the 2 other evaluated policies improves")


def test_the_count_cap_is_named():
    why, text = no_alt(max_count=[0, 1])
    assert why.improving == 1 and why.causes == {"o0": "max_count", "o1": "step"}
    assert text.startswith("1 of the 2 other evaluated policies improves an objective by at least")
    assert "--max-count is 0 for R0" in text and "--max-v" not in text


def test_the_value_cap_is_named():
    why, text = no_alt(max_v=[0.5, 10.0])
    assert why.causes == {"o0": "max_v", "o1": "step"}
    assert "the first target lies above --max-v on R0 (1.00 > 0.50)" in text
    assert "--max-count" not in text


def test_both_caps_together():
    ex = explain(
        TWO, "me", CHOSEN, [CHOSEN, [5.0, 4.0], [-1.0, 12.0]], IDS, PREF,
        delta_v=[1.0, 1.0], max_count=[0, 1], max_v=[10.0, 10.5],
    )  # fmt: skip
    assert ex.no_alternative is not None
    assert ex.no_alternative.improving == 2
    assert ex.no_alternative.causes == {"o0": "max_count", "o1": "max_v"}
    assert (
        "--max-count is 0 for R0 and the first target lies above --max-v on R1" in (ex.sentences[1])
    )
