"""Running statistics, observation normalisation and per-objective reward scaling."""

from __future__ import annotations

import json

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from v2f_cli.learn.normalize import ObsNormalizer, RunningMeanStd, discounted_return_std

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


def test_return_std_objectives_are_independent_and_scale_invariant():
    rng = np.random.default_rng(3)
    T, N = 300, 4
    rewards = rng.normal(size=(T, N, 3))
    dones = rng.random((T, N)) < 0.05
    base = discounted_return_std(rewards, dones, 0.9)
    # Objective 1 on a thousand times the scale: objectives 0 and 2 keep their figure
    # exactly, and objective 1's is a thousand times larger (to the eps under the root).
    changed = rewards.copy()
    changed[..., 1] = 1000.0 * rewards[..., 1]
    out = discounted_return_std(changed, dones, 0.9)
    np.testing.assert_array_equal(out[[0, 2]], base[[0, 2]])
    np.testing.assert_allclose(out[1], 1000.0 * base[1], rtol=1e-6)
    changed[..., 1] = rng.normal(size=(T, N)) * 5 + 3
    np.testing.assert_array_equal(discounted_return_std(changed, dones, 0.9)[[0, 2]], base[[0, 2]])


def test_return_std_tracks_the_discounted_return_and_resets_at_done():
    # One copy, reward 1 each step, done after the third: returns 1, 1.5, 1.75, then 1.
    done = np.array([[False], [False], [True], [False]])
    std = discounted_return_std(np.ones((4, 1, 1)), done, 0.5, eps=0.0)
    np.testing.assert_allclose(std, [np.std([1, 1.5, 1.75, 1])])
    # Two copies pool into one figure: brute force over every (step, copy) return.
    rng = np.random.default_rng(5)
    r, d = rng.normal(size=(40, 2, 2)), rng.random((40, 2)) < 0.2
    g, seen = np.zeros((2, 2)), []
    for t in range(40):
        g = 0.8 * g + r[t]
        seen.append(g.copy())
        g[d[t]] = 0.0
    np.testing.assert_allclose(
        discounted_return_std(r, d, 0.8, eps=0.0), np.concatenate(seen).std(axis=0)
    )
    with pytest.raises(ValueError, match="gamma"):
        discounted_return_std(r, d, 1.5)
    with pytest.raises(ValueError, match="T, N, I"):
        discounted_return_std(r[0], d, 0.9)
