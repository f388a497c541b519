"""Front quality figures: hand-computed cases, the preset's reference, the fallback."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from v2f_cli.envs.presets import EnvPreset, get_preset
from v2f_cli.report.front import FrontScale, front_quality, front_scale


def test_hand_computed_hypervolume_and_expected_utility():
    scale = FrontScale(reference=[0.0, -10.0], span=[2.0, 10.0], source="preset")
    # normalised: (1, 0), (0, 1), (0.5, 0.5), and one below the reference (adds nothing)
    raw = np.array([[2.0, -10.0], [0.0, 0.0], [1.0, -5.0], [-1.0, -20.0]])
    q = front_quality(raw, scale)
    assert q.policies == 4
    # only (0.5, 0.5) lies strictly above the origin in both objectives: 0.25
    assert q.hypervolume == pytest.approx(0.25)
    # the best of w1, w2, 0.5 and a negative: max(w1, w2), averaged over the fixed weights
    from v2f_cli.ccs.metrics import eum_weights

    w = eum_weights(2, 100, 0)
    z = (raw - np.array([0.0, -10.0])) / np.array([2.0, 10.0])
    assert q.expected_utility == pytest.approx(float(np.mean(np.max(w @ z.T, axis=1))))
    assert q.expected_utility == pytest.approx(float(np.mean(np.maximum(w[:, 0], w[:, 1]))))


def test_a_presets_front_block_is_used_as_is_and_checked():
    ant = get_preset("ant")
    scale = front_scale(ant, np.zeros((3, 4)))
    assert scale.source == "preset" and scale.reference == [-4000.0, -42.0, 0.0, -1000.0]
    data = ant.model_dump() | {"front": {"reference": [0.0, 0.0], "span": [1.0, 1.0]}}
    with pytest.raises(ValidationError, match="4 numbers each"):
        EnvPreset.model_validate(data)
    data["front"] = {"reference": [0.0] * 4, "span": [1.0, 1.0, 0.0, 1.0]}
    with pytest.raises(ValidationError, match="positive"):
        EnvPreset.model_validate(data)


def test_without_a_front_block_the_range_of_the_values_is_used():
    values = np.array([[1.0, 5.0], [3.0, 5.0]])
    scale = front_scale(get_preset("toy"), values)
    assert scale.source == "range"
    # range 2 on the first objective (1% below the minimum), none on the second (1 below)
    np.testing.assert_allclose(scale.reference, [0.98, 4.0])
    np.testing.assert_allclose(scale.span, [2.02, 1.0])
    q = front_quality(values, scale)
    assert q.hypervolume > 0 and 0 < q.expected_utility <= 1
