"""Environments: reward vectors sum to the scalar reward, and same-step autoreset is right."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from v2f_cli.envs.presets import EnvPreset, all_presets, get_preset
from v2f_cli.envs.toy import toy_optimal_value, toy_targets, toy_value_vector
from v2f_cli.envs.vector import VectorRewardEnv
from v2f_cli.errors import UserError

GYM_PRESETS = [name for name, p in all_presets().items() if p.source == "gymnasium"]


def random_actions(env: VectorRewardEnv, rng: np.random.Generator) -> np.ndarray:
    space = env.single_action_space
    return rng.uniform(space.low, space.high, size=(env.num_envs, *space.shape))


def test_ant_reward_vector_sums_to_scalar_reward():
    env = VectorRewardEnv(get_preset("ant"), 2)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    nonzero = np.zeros(4, dtype=bool)
    for _ in range(300):
        res = env.step(random_actions(env, rng))
        np.testing.assert_allclose(res.rewards.sum(axis=1), res.scalar_rewards, rtol=0, atol=1e-5)
        nonzero |= np.any(res.rewards != 0, axis=0)
    assert nonzero.all(), "every Ant component should move over 300 random steps"


@pytest.mark.parametrize("name", [n for n in GYM_PRESETS if n != "ant"])
def test_other_presets_sum_to_scalar_reward(name):
    env = VectorRewardEnv(get_preset(name), 1)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(100):
        res = env.step(random_actions(env, rng))
        np.testing.assert_allclose(res.rewards.sum(axis=1), res.scalar_rewards, atol=1e-5)


def test_toy_autoreset_has_no_dummy_transition():
    preset = get_preset("toy")
    horizon = preset.kwargs["horizon"]
    env = VectorRewardEnv(preset, 3)
    assert env.pipeline() is None  # a rollout steps every copy together
    obs = env.reset(seed=0)
    assert np.allclose(obs[:, 0], 0.0)
    for t in range(1, 3 * horizon + 1):
        res = env.step(np.zeros((3, 2)))
        # every step pays the real reward: the dummy after a done would pay 0
        assert np.all(res.rewards < 0)
        if t % horizon == 0:
            assert res.terminated.all() and not res.truncated.any()
            assert np.allclose(res.final_obs[:, 0], 1.0)  # the true last observation
            assert np.allclose(res.obs[:, 0], 0.0)  # already the next episode's first
            assert [e.length for e in res.episodes] == [horizon] * 3
        else:
            assert not res.terminated.any() and not res.episodes
            np.testing.assert_array_equal(res.final_obs, res.obs)


def test_truncation_stays_distinct_from_termination():
    base = get_preset("hopper")
    preset = EnvPreset.model_validate(base.model_dump() | {"kwargs": {"max_episode_steps": 5}})
    env = VectorRewardEnv(preset, 1)
    env.reset(seed=0)
    seen_truncation = False
    for _ in range(40):
        res = env.step(np.zeros((1, 3)))
        if res.truncated[0]:
            seen_truncation = True
            assert not res.terminated[0]
            assert res.episodes and not res.episodes[0].terminated
            assert not np.array_equal(res.final_obs, res.obs)
    assert seen_truncation


@pytest.mark.parametrize("name, limit", [("ant", 25), ("humanoid", 40), ("hopper", 30)])
def test_sync_engine_equals_gymnasiums_wrapped_env_through_time_limits(name, limit):
    """The sync engine steps env.unwrapped and keeps the time limit itself: it must give
    what gym.make's TimeLimit-wrapped env gives, step for step, across episode ends
    (Humanoid falls at step 40 under zero actions: terminated and truncated at once)."""
    import gymnasium as gym

    base = get_preset(name)
    kwargs = base.kwargs | {"max_episode_steps": limit}
    preset = EnvPreset.model_validate(base.model_dump() | {"kwargs": kwargs})
    engine = VectorRewardEnv(preset, 1)
    reference = gym.make(preset.gym_id, **kwargs)
    obs, _ = reference.reset(seed=4)
    np.testing.assert_array_equal(engine.reset(seed=4)[0], obs.astype(np.float32))
    space = reference.action_space
    rng = np.random.default_rng(1)
    ends = 0
    for t in range(3 * limit):
        action = (
            np.zeros(space.shape, space.dtype)
            if name == "humanoid"
            else rng.uniform(space.low, space.high).astype(space.dtype)
        )
        res = engine.step(action[None])
        obs, reward, term, trunc, _ = reference.step(action)
        np.testing.assert_array_equal(res.final_obs[0], obs.astype(np.float32))
        assert res.scalar_rewards[0] == reward
        assert (bool(res.terminated[0]), bool(res.truncated[0])) == (term, trunc), t
        if term or trunc:
            ends += 1
            obs, _ = reference.reset()
        np.testing.assert_array_equal(res.obs[0], obs.astype(np.float32))
    reference.close()
    assert ends >= 2, "the case this test is about: episodes end by the limit"


def test_episode_returns_are_sums_of_step_rewards():
    env = VectorRewardEnv(get_preset("toy3"), 2)
    env.reset(seed=0)
    rng = np.random.default_rng(3)
    total = np.zeros((2, 3))
    for _ in range(8):
        res = env.step(rng.uniform(-1, 1, size=(2, 2)))
        total += res.rewards
    np.testing.assert_allclose(np.stack([e.returns for e in res.episodes]), total)


def test_state_round_trip_continues_identically():
    env = VectorRewardEnv(get_preset("ant"), 2)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(random_actions(env, rng))
    state = env.get_state()
    actions = [random_actions(env, rng) for _ in range(30)]
    first = [env.step(a).rewards for a in actions]
    other = VectorRewardEnv(get_preset("ant"), 2)
    other.reset(seed=99)
    other.set_state(state)
    second = [other.step(a).rewards for a in actions]
    np.testing.assert_array_equal(np.stack(first), np.stack(second))


def test_toy_closed_form_matches_brute_force():
    rng = np.random.default_rng(0)
    for n in (2, 3):
        grid = np.stack(np.meshgrid(np.linspace(-1, 1, 201), np.linspace(-1, 1, 201)), -1)
        grid = grid.reshape(-1, 2)
        diffs = grid[:, None, :] - toy_targets(n)[None]
        values = -8 * np.sum(diffs**2, axis=2)  # (points, I)
        for _ in range(5):
            w = rng.dirichlet(np.ones(n))
            assert toy_optimal_value(w, n, 8) == pytest.approx((values @ w).max(), abs=1e-3)
            assert toy_optimal_value(w, n, 8) >= (values @ w).max() - 1e-9
    assert toy_value_vector(np.zeros(2), 2, 8) == pytest.approx([-8 * 0.64, -8 * 0.64])


def test_unknown_env_names_the_presets():
    with pytest.raises(UserError, match="known presets: ant"):
        get_preset("antt")


def test_unknown_objective_lists_valid_ones():
    with pytest.raises(UserError, match="ctrl, contact, survive, forward"):
        get_preset("ant").objective_index("speed")
    assert get_preset("ant").objective_index("Rfor") == 3


def test_mo_without_extra_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "mo_gymnasium", None)  # import now fails
    with pytest.raises(UserError, match="pip install 'v2f\\[mo\\]'"):
        get_preset("mo:deep-sea-treasure-v0")


def test_mo_gymnasium_ids_give_their_reward_vector():
    pytest.importorskip("mo_gymnasium")
    preset = get_preset("mo:mo-hopper-v5")
    assert preset.n_objectives == 3 and preset.source == "mo-gymnasium"
    env = VectorRewardEnv(preset, 2)
    env.reset(seed=0)
    res = env.step(np.zeros((2, 3)))
    assert res.rewards.shape == (2, 3)
    np.testing.assert_allclose(res.scalar_rewards, res.rewards.sum(axis=1))
    with pytest.raises(UserError, match="cannot make"):
        get_preset("mo:no-such-env-v0")


def test_user_preset_folder_extends_vocabulary(tmp_path, monkeypatch):
    preset = get_preset("hopper").model_dump()
    preset["name"] = "myhopper"
    preset["vocabulary"]["objectives"][2]["phrase"] = "speed"
    (tmp_path / "myhopper.json").write_text(__import__("json").dumps(preset))
    monkeypatch.setenv("V2F_PRESETS_PATH", str(tmp_path))
    assert get_preset("myhopper").objectives[2].phrase == "speed"
