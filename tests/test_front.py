"""Front quality figures: hand-computed cases, the preset's reference, the fallback, raw
hypervolume, the test preferences and the utility loss at them."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from v2f_cli.envs.presets import EnvPreset, FrontSpec, get_preset
from v2f_cli.report.front import (
    FrontScale,
    env_reward_weight,
    front_quality,
    front_scale,
    front_test_weights,
    normalised,
    raw_hypervolume,
    utilities_at,
    utility_loss,
)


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


# ---------------------------------------------------------------- raw hypervolume


def test_raw_hypervolume_of_a_hand_made_front():
    scale = FrontScale(reference=[0.0, -1500.0], span=[5000.0, 1500.0], source="preset")
    # above the reference: boxes 4000 x 900 and 2000 x 1200, overlapping in 2000 x 900
    raw = np.array([[4000.0, -600.0], [2000.0, -300.0]])
    q = front_quality(raw, scale)
    area = 4000 * 900 + 2000 * (1200 - 900)  # 4.2M
    assert q.raw_hypervolume == pytest.approx(area)
    assert q.hypervolume == pytest.approx(area / (5000 * 1500))  # 0.56
    assert raw_hypervolume(raw, 0.5, scale) == pytest.approx(0.5 * 7.5e6)


def test_raw_hypervolume_at_a_literature_reference_point():
    """mo-halfcheetah's raw figure is at PGMORL's (-100, -6000), not its own reference."""
    scale = front_scale(get_preset("mo:mo-halfcheetah-v5"), np.zeros((1, 2)))
    assert scale.raw_reference == [-100.0, -6000.0]
    raw = np.array([[4768.0, -1227.0], [1839.0, -420.0]])
    # boxes from (-100, -6000): 4868 x 4773, and the second adds 1939 x (5580 - 4773)
    area = 4868 * 4773 + 1939 * (5580 - 4773)
    assert front_quality(raw, scale).raw_hypervolume == pytest.approx(area)
    # the normalised figure still uses the block's own reference and spans
    assert front_quality(raw, scale).hypervolume == pytest.approx(
        (4768 / 5000) * (273 / 1500) + (1839 / 5000) * ((1080 - 273) / 1500)
    )


# ---------------------------------------------------------------- test preferences


def test_two_objectives_get_five_evenly_spaced_test_weights():
    spec = FrontSpec(reference=[0.0, -1500.0], span=[5000.0, 1500.0])
    expected = [[0.0, 1.0], [0.25, 0.75], [0.5, 0.5], [0.75, 0.25], [1.0, 0.0]]
    np.testing.assert_allclose(front_test_weights(spec), expected)


def test_four_objectives_get_the_env_weight_and_halfway_to_each_corner():
    spec = FrontSpec(reference=[0.0] * 4, span=[2.0, 1.0, 1.0, 4.0])
    # the env reward on z weighs each objective by its span: (2, 1, 1, 4) / 8
    env = [0.25, 0.125, 0.125, 0.5]
    expected = [
        env,
        [0.625, 0.0625, 0.0625, 0.25],  # halfway to e_1: (env + e_1) / 2
        [0.125, 0.5625, 0.0625, 0.25],
        [0.125, 0.0625, 0.5625, 0.25],
        [0.125, 0.0625, 0.0625, 0.75],
    ]
    np.testing.assert_allclose(front_test_weights(spec), expected)


def test_the_env_weight_ranks_like_the_env_reward():
    """On z, env_reward_weight is the env reward (the plain sum of raw objectives, the
    'env' preference) up to a positive factor and a constant."""
    front = get_preset("ant").front
    assert front is not None
    scale = FrontScale(reference=front.reference, span=front.span, source="preset")
    raw = np.random.default_rng(0).normal(0, 1000, size=(6, 4))
    on_z = normalised(raw, scale) @ env_reward_weight(front.span)
    np.testing.assert_allclose(on_z * sum(front.span) + sum(front.reference), raw.sum(axis=1))


def test_explicit_test_weights_are_used_and_checked():
    spec = FrontSpec(reference=[0.0, 0.0], span=[1.0, 1.0], test_weights=[[0.3, 0.7]])
    np.testing.assert_allclose(front_test_weights(spec), [[0.3, 0.7]])
    for bad, match in (
        ([[0.5, 0.6]], "not on the simplex"),
        ([[1.5, -0.5]], "not on the simplex"),
        ([[float("nan"), 1.0]], "not on the simplex"),
        ([], "empty"),
    ):
        with pytest.raises(ValidationError, match=match):
            FrontSpec(reference=[0.0, 0.0], span=[1.0, 1.0], test_weights=bad)
    data = get_preset("halfcheetah").model_dump()
    data["front"]["test_weights"] = [[0.2, 0.3, 0.5]]
    with pytest.raises(ValidationError, match="test_weights need 2 numbers"):
        EnvPreset.model_validate(data)


def test_mo_halfcheetah_has_a_front_block_and_the_others_none():
    pytest.importorskip("mo_gymnasium")
    front = get_preset("mo:mo-halfcheetah-v5").front
    assert front is not None
    assert (front.reference, front.span) == ([0.0, -1500.0], [5000.0, 1500.0])
    assert get_preset("mo:mo-hopper-v5").front is None


# ---------------------------------------------------------------- utility loss


def test_utilities_and_losses_of_two_hand_made_columns():
    from v2f_cli.report.compare_table import column_preferences

    scale = FrontScale(reference=[0.0, -10.0], span=[10.0, 10.0], source="preset")
    w = front_test_weights(FrontSpec(reference=[0.0, -10.0], span=[10.0, 10.0]))
    a = np.array([[10.0, -10.0], [5.0, -5.0]])  # z: (1, 0), (0.5, 0.5)
    b = np.array([[0.0, 0.0], [8.0, -8.0]])  # z: (0, 1), (0.8, 0.2)
    # at w = (t, 1 - t), t = 0, .25, .5, .75, 1:
    # a: max(t, 0.5); b: max(1 - t, 0.2 + 0.6 t)
    ua = [0.5, 0.5, 0.5, 0.75, 1.0]
    ub = [1.0, 0.75, 0.5, 0.65, 0.8]
    np.testing.assert_allclose(utilities_at(a, scale, w), ua)
    np.testing.assert_allclose(utilities_at(b, scale, w), ub)
    # the best at each weight: 1, .75, .5, .75, 1
    loss_a, loss_b = [0.5, 0.25, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.1, 0.2]
    np.testing.assert_allclose(utility_loss(np.array([ua, ub])), [loss_a, loss_b], atol=1e-12)
    pa, pb = column_preferences([a, b], scale, w)
    np.testing.assert_allclose(pa.utilities, ua)
    np.testing.assert_allclose(pb.loss, loss_b, atol=1e-12)
    assert (pa.loss_max, pa.loss_mean) == pytest.approx((0.5, 0.15))
    assert (pb.loss_max, pb.loss_mean) == pytest.approx((0.2, 0.06))
