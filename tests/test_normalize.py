"""Running statistics, observation normalisation and per-objective reward scaling."""

from __future__ import annotations

import json

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from v2f_cli.learn.normalize import ObsNormalizer, RewardScaler, RunningMeanStd

finite = st.floats(-1e3, 1e3, allow_nan=False, width=64)


@st.composite
def batch_lists(draw):
    dim = draw(st.integers(1, 4))
    sizes = draw(st.lists(st.integers(0, 20), min_size=1, max_size=6))
    return dim, [draw(hnp.arrays(np.float64, (n, dim), elements=finite)) for n in sizes]


@settings(max_examples=80, deadline=None)
@given(batch_lists())
def test_running_moments_match_numpy(case):
    dim, batches = case
    rms = RunningMeanStd(dim)
    for b in batches:
        rms.update(b)
    data = np.concatenate(batches)
    assert rms.count == len(data)
    if len(data) == 0:
        np.testing.assert_array_equal(rms.mean, 0.0)
        np.testing.assert_array_equal(rms.var, 1.0)
        return
    np.testing.assert_allclose(rms.mean, data.mean(axis=0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(rms.var, data.var(axis=0), rtol=1e-7, atol=1e-7)


def test_running_moments_scalar_shape_and_large_offset():
    # Far from zero, a naive sum-of-squares variance loses every digit.
    rng = np.random.default_rng(0)
    data = 1e8 + rng.normal(size=10_000)
    rms = RunningMeanStd()
    for chunk in np.array_split(data, 37):
        rms.update(chunk)
    assert rms.mean.shape == ()
    np.testing.assert_allclose(rms.var, data.var(), rtol=1e-6)


def test_state_round_trip_is_plain_data(tmp_path):
    rng = np.random.default_rng(1)
    rms = RunningMeanStd((2, 3))
    rms.update(rng.normal(size=(5, 2, 3)))
    state = rms.state_dict()
    # JSON-able and loadable with weights_only=True.
    json.dumps(state)
    torch.save(state, tmp_path / "s.pt")
    loaded = torch.load(tmp_path / "s.pt", weights_only=True)
    other = RunningMeanStd((2, 3))
    other.load_state_dict(loaded)
    np.testing.assert_array_equal(other.mean, rms.mean)
    np.testing.assert_array_equal(other.var, rms.var)
    assert other.count == rms.count
    with pytest.raises(ValueError, match="shape"):
        RunningMeanStd(6).load_state_dict(state)


def test_obs_normalizer_normalizes_clips_and_freezes():
    rng = np.random.default_rng(2)
    norm = ObsNormalizer(3, clip=10.0)
    obs = rng.normal(loc=[5.0, -2.0, 0.0], scale=[2.0, 0.1, 10.0], size=(4000, 3))
    z = norm.normalize(obs, update=True)
    assert z.dtype == np.float32
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=1e-5)
    np.testing.assert_allclose(z.std(axis=0), 1.0, atol=1e-4)
    far = norm.normalize(np.array([1e6, 0.0, 0.0]), update=False)
    assert far[0] == 10.0
    norm.freeze()
    before = norm.state_dict()
    norm.normalize(obs + 100.0, update=True)
    assert norm.state_dict() == before
    restored = ObsNormalizer(3)
    restored.load_state_dict(json.loads(json.dumps(before)))
    assert restored.frozen
    np.testing.assert_array_equal(
        restored.normalize(obs[:5], update=False), norm.normalize(obs[:5], update=False)
    )


def _run_scaler(rewards, dones, gamma=0.9):
    scaler = RewardScaler(rewards.shape[-1], gamma=gamma)
    out = np.stack([scaler.scale(r, d) for r, d in zip(rewards, dones, strict=True)])
    return scaler, out


def test_reward_scaler_objectives_are_independent():
    rng = np.random.default_rng(3)
    T, N = 300, 4
    rewards = rng.normal(size=(T, N, 3))
    dones = rng.random((T, N)) < 0.05
    _, base = _run_scaler(rewards, dones)
    # Objective 1 on a thousand times the scale: objectives 0 and 2 are scaled
    # exactly as before, and objective 1 lands where it was (scale invariance).
    changed = rewards.copy()
    changed[..., 1] = 1000.0 * rewards[..., 1]
    _, out = _run_scaler(changed, dones)
    np.testing.assert_array_equal(out[..., [0, 2]], base[..., [0, 2]])
    np.testing.assert_allclose(out[..., 1], base[..., 1], rtol=1e-4)
    # A different objective 1 stream altogether still leaves the others alone.
    changed[..., 1] = rng.normal(size=(T, N)) * 5 + 3
    _, out = _run_scaler(changed, dones)
    np.testing.assert_array_equal(out[..., [0, 2]], base[..., [0, 2]])


def test_reward_scaler_tracks_discounted_return_and_resets_at_done():
    gamma = 0.5
    scaler = RewardScaler(1, gamma=gamma)
    r = np.ones((1, 1))
    for done in [False, False, True, False]:
        scaler.scale(r, np.array([done]))
    # Returns 1, 1.5, 1.75 (then reset), 1: the statistics saw exactly those.
    np.testing.assert_allclose(scaler.rms.mean, np.mean([1, 1.5, 1.75, 1]))
    np.testing.assert_allclose(scaler.rms.var, np.var([1, 1.5, 1.75, 1]))
    assert scaler.returns[0, 0] == 1.0


def test_reward_scaler_state_round_trip_and_frozen_scaling(tmp_path):
    rng = np.random.default_rng(4)
    scaler, _ = _run_scaler(rng.normal(size=(50, 2, 2)), rng.random((50, 2)) < 0.1)
    torch.save(scaler.state_dict(), tmp_path / "r.pt")
    other = RewardScaler(2, gamma=0.1)
    other.load_state_dict(torch.load(tmp_path / "r.pt", weights_only=True))
    step = rng.normal(size=(2, 2))
    no = np.zeros(2, bool)
    np.testing.assert_array_equal(other.scale(step, no), scaler.scale(step, no))
    other.freeze()
    before = other.state_dict()
    other.scale(step * 100, no)
    assert other.state_dict() == before
    with pytest.raises(ValueError, match="objectives"):
        RewardScaler(3, gamma=0.9).load_state_dict(before)
    with pytest.raises(ValueError, match="envs"):
        scaler.scale(np.zeros((3, 2)), np.zeros(3, bool))
