"""Per-objective GAE against hand-computed numbers and the definition itself."""

from __future__ import annotations

import math

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from v2f_cli.learn.gae import per_objective_gae, scalarize


def brute_force_gae(rewards, values, next_values, terminated, done, gamma, lam):
    """GAE straight from its definition: A_t = sum_l (gamma lam)^l delta_{t+l}
    over the steps of t's episode that lie in the rollout (a done step is the
    last one included)."""
    r, v, nv = (np.asarray(x, dtype=np.float64) for x in (rewards, values, next_values))
    term, dn = np.asarray(terminated, bool), np.asarray(done, bool)
    T, N, n_obj = r.shape
    delta = r + gamma * np.where(term[..., None], 0.0, nv) - v
    adv = np.zeros_like(r)
    for n in range(N):
        for t in range(T):
            for k in range(t, T):
                adv[t, n] += (gamma * lam) ** (k - t) * delta[k, n]
                if dn[k, n]:
                    break
    return adv, adv + v


def as_tensors(*xs):
    return [torch.as_tensor(np.asarray(x)) for x in xs]


def test_hand_computed_termination_and_truncation():
    # One env, one objective, gamma = lam = 0.5.
    # t=0 ordinary, t=1 terminated (its next value 9 must be ignored),
    # t=2 truncated by a time limit with the final observation worth 4.
    rewards = [[[1.0]], [[2.0]], [[3.0]]]
    values = [[[0.5]], [[1.0]], [[1.5]]]
    next_values = [[[1.0]], [[9.0]], [[4.0]]]
    terminated = [[False], [True], [False]]
    done = [[False], [True], [True]]
    # delta0 = 1 + 0.5*1 - 0.5 = 1.0; delta1 = 2 - 1 = 1.0; delta2 = 3 + 0.5*4 - 1.5 = 3.5
    # A2 = 3.5, A1 = 1.0 (trace cut), A0 = 1.0 + 0.25*1.0 = 1.25
    adv, ret = per_objective_gae(
        *as_tensors(rewards, values, next_values, terminated, done), gamma=0.5, lam=0.5
    )
    assert adv.flatten().tolist() == pytest.approx([1.25, 1.0, 3.5])
    assert ret.flatten().tolist() == pytest.approx([1.75, 2.0, 5.0])
    # Treating the truncation as a termination would have given A2 = 3 - 1.5 = 1.5.
    assert adv[2, 0, 0].item() != pytest.approx(1.5)


def test_termination_and_truncation_match_brute_force_over_envs_and_objectives():
    rng = np.random.default_rng(0)
    T, N, n_obj = 9, 3, 4
    rewards, values, next_values = (rng.normal(size=(T, N, n_obj)) for _ in range(3))
    terminated = np.zeros((T, N), bool)
    truncated = np.zeros((T, N), bool)
    terminated[2, 0] = truncated[5, 0] = True  # both kinds in env 0's rollout
    truncated[1, 1] = terminated[6, 1] = True
    truncated[8, 2] = True  # env 2 ends by time limit on the last row
    done = terminated | truncated
    for gamma, lam in [(0.99, 0.95), (0.9, 0.0), (0.5, 1.0)]:
        adv, ret = per_objective_gae(
            *as_tensors(rewards, values, next_values, terminated, done), gamma=gamma, lam=lam
        )
        exp_adv, exp_ret = brute_force_gae(
            rewards, values, next_values, terminated, done, gamma, lam
        )
        np.testing.assert_allclose(adv.numpy(), exp_adv, atol=1e-12)
        np.testing.assert_allclose(ret.numpy(), exp_ret, atol=1e-12)


@pytest.mark.parametrize("gamma", [0.0, 0.5, 0.9, 0.99, 1.0])
@pytest.mark.parametrize("lam", [0.0, 0.5, 0.95, 1.0])
@pytest.mark.parametrize("n_episodes", [1, 3])
@pytest.mark.parametrize("value", [0.0, 2.0])
def test_constant_value_reward_only_at_last_step(gamma, lam, n_episodes, value):
    # Episodes of length L that terminate; reward 1 only on the last step,
    # every value the constant c. Then delta = (gamma - 1) c before the end
    # and 1 - c on the terminal step, and A_t is a geometric sum.
    L = 5
    T = L * n_episodes
    rewards = torch.zeros(T, 1, 2, dtype=torch.float64)
    terminated = torch.zeros(T, 1, dtype=torch.bool)
    rewards[L - 1 :: L, 0, :] = 1.0
    terminated[L - 1 :: L, 0] = True
    values = torch.full_like(rewards, value)
    adv, ret = per_objective_gae(
        rewards, values, values.clone(), terminated, terminated, gamma=gamma, lam=lam
    )
    gl = gamma * lam
    expected = []
    for t in range(L):
        steps_left = L - 1 - t  # ordinary steps before the terminal one
        geometric = sum(gl**k for k in range(steps_left))
        expected.append((gamma - 1) * value * geometric + gl**steps_left * (1 - value))
    expected = torch.tensor(expected * n_episodes, dtype=torch.float64)
    for i in range(2):
        torch.testing.assert_close(adv[:, 0, i], expected)
        torch.testing.assert_close(ret[:, 0, i], expected + value)


@pytest.mark.parametrize("gamma", [0.9, 0.99])
@pytest.mark.parametrize("lam", [0.0, 0.95, 1.0])
def test_infinite_horizon(gamma, lam):
    # A never-ending task with reward 1 has value 1 / (1 - gamma) everywhere,
    # so every delta and advantage is 0, also across time-limit truncations
    # (which bootstrap) and at the end of the rollout.
    T, N = 200, 2
    v = 1.0 / (1.0 - gamma)
    rewards = torch.ones(T, N, 1, dtype=torch.float64)
    values = torch.full_like(rewards, v)
    terminated = torch.zeros(T, N, dtype=torch.bool)
    truncated = torch.zeros(T, N, dtype=torch.bool)
    truncated[49::50, 1] = True  # env 1 hits a time limit every 50 steps
    adv, ret = per_objective_gae(
        rewards, values, values.clone(), terminated, terminated | truncated, gamma, lam
    )
    assert adv.abs().max().item() < 1e-9
    torch.testing.assert_close(ret, values)
    # The bug this guards against: truncation treated as termination.
    adv_bad, _ = per_objective_gae(
        rewards, values, values.clone(), truncated, truncated, gamma, lam
    )
    assert adv_bad[49, 1, 0].item() == pytest.approx(1.0 - v)


@st.composite
def rollouts(draw):
    T = draw(st.integers(1, 12))
    N = draw(st.integers(1, 3))
    n_obj = draw(st.integers(1, 4))
    floats = st.floats(-10, 10, allow_nan=False, width=64)
    arr = lambda shape, elems: draw(hnp.arrays(np.float64, shape, elements=elems))  # noqa: E731
    rewards, values, next_values = (arr((T, N, n_obj), floats) for _ in range(3))
    terminated = draw(hnp.arrays(np.bool_, (T, N)))
    truncated = draw(hnp.arrays(np.bool_, (T, N)))
    raw_w = arr((n_obj,), st.floats(0.01, 1.0, width=64))
    gamma = draw(st.floats(0.0, 1.0))
    lam = draw(st.floats(0.0, 1.0))
    return (
        rewards,
        values,
        next_values,
        terminated,
        terminated | truncated,
        raw_w / raw_w.sum(),
        gamma,
        lam,
    )


@settings(max_examples=60, deadline=None)
@given(rollouts())
def test_scalarized_advantages_equal_gae_of_scalarized_reward_and_value(case):
    rewards, values, next_values, terminated, done, w, gamma, lam = case
    r, v, nv, term, dn, wt = as_tensors(rewards, values, next_values, terminated, done, w)
    adv, _ = per_objective_gae(r, v, nv, term, dn, gamma, lam)
    adv_w, ret_w = per_objective_gae(
        (r @ wt)[..., None], (v @ wt)[..., None], (nv @ wt)[..., None], term, dn, gamma, lam
    )
    torch.testing.assert_close(scalarize(adv, wt), adv_w[..., 0], atol=1e-9, rtol=1e-9)
    # The same rollout also agrees with the definition.
    exp_adv, _ = brute_force_gae(rewards, values, next_values, terminated, done, gamma, lam)
    np.testing.assert_allclose(adv.numpy(), exp_adv, atol=1e-8)


def test_lambda_one_gives_monte_carlo_returns():
    rng = np.random.default_rng(1)
    T, N, n_obj, gamma = 12, 2, 3, 0.9
    rewards, values, next_values = (rng.normal(size=(T, N, n_obj)) for _ in range(3))
    terminated = np.zeros((T, N), bool)
    truncated = np.zeros((T, N), bool)
    terminated[3, 0] = True
    truncated[7, 0] = True
    truncated[5, 1] = True
    done = terminated | truncated
    # Inside an episode V(s_{t+1}) is the next row's value, as in a real rollout;
    # that is what makes the lambda = 1 sum telescope.
    inside = ~done[:-1]
    next_values[:-1][inside] = values[1:][inside]
    adv, ret = per_objective_gae(
        *as_tensors(rewards, values, next_values, terminated, done), gamma=gamma, lam=1.0
    )
    # Discounted sum of rewards to the episode's end inside the rollout, plus
    # the discounted bootstrap where the episode was cut (truncation, rollout end).
    mc = np.zeros_like(rewards)
    for n in range(N):
        for t in range(T):
            g, k = 0.0, t
            while True:
                g += gamma ** (k - t) * rewards[k, n]
                if terminated[k, n]:
                    break
                if done[k, n] or k == T - 1:
                    g = g + gamma ** (k - t + 1) * next_values[k, n]
                    break
                k += 1
            mc[t, n] = g
    np.testing.assert_allclose(ret.numpy(), mc, atol=1e-10)
    np.testing.assert_allclose(adv.numpy(), mc - values, atol=1e-10)


def test_scalarize_shapes_and_errors():
    adv = torch.arange(24.0).reshape(2, 3, 4)
    w = torch.tensor([0.25, 0.25, 0.5, 0.0])
    assert scalarize(adv, w).shape == (2, 3)
    assert scalarize(adv.reshape(6, 4), w).shape == (6,)
    assert scalarize(adv, w)[0, 0].item() == pytest.approx(0.25 * 1 + 0.5 * 2)
    with pytest.raises(ValueError, match="weight"):
        scalarize(adv, torch.ones(3) / 3)


def test_shape_errors():
    x = torch.zeros(4, 2, 3)
    m = torch.zeros(4, 2, dtype=torch.bool)
    with pytest.raises(ValueError, match="next_values"):
        per_objective_gae(x, x, x[:, :1], m, m, 0.99, 0.95)
    with pytest.raises(ValueError, match="done"):
        per_objective_gae(x, x, x, m, m[:3], 0.99, 0.95)
    assert math.isfinite(per_objective_gae(x, x, x, m, m, 0.99, 0.95)[0].sum().item())
