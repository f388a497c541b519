"""Measured behaviour: what a replayed policy did, and the phrases chosen by those numbers.

A tiny slider env (registered here with Gymnasium) moves forward at the speed
its action asks for, and "falls" after 250 steps when pushed past 0.9. Policies
that stand, walk forward, move backward and fall are replayed through the same
``run_episodes`` that ``v2f eval`` uses, on the ant preset's phrases.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pydantic import ValidationError

from v2f_cli.envs.behaviour import BehaviourMeter, BehaviourSpec, EpisodeMotion
from v2f_cli.envs.presets import EnvPreset, get_preset
from v2f_cli.envs.vocab import Objective, Vocabulary
from v2f_cli.explain.behaviour import (
    about_steps,
    ending_sentence,
    measured_numbers,
    motion_phrase,
    same_behaviour,
    summarize_behaviour,
)
from v2f_cli.explain.templates import plan_sentence
from v2f_cli.learn.episodes import run_episodes

SLIDER = "V2fTestSlider-v0"
DT = 0.05


class SliderEnv(gym.Env):
    """x moves by action * DT per step; info carries x and the velocity, like MuJoCo's."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.x, self.t = 0.0, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(-0.1, 0.1)), 0
        return np.array([self.x]), {"x_position": self.x}

    def step(self, action):
        v = float(np.asarray(action).reshape(-1)[0])
        self.x += v * DT
        self.t += 1
        info = {"x_position": self.x, "x_velocity": v, "reward_forward": v, "reward_ctrl": -v * v}
        fell = abs(v) > 0.9 and self.t >= 250
        return np.array([self.x]), v - v * v, fell, False, info


if SLIDER not in gym.registry:
    gym.register(SLIDER, entry_point=SliderEnv, max_episode_steps=1000)


class Constant:
    """A policy that always asks for the same speed (from the state vector)."""

    pixels = False
    frame_stack = 1

    def __init__(self, speed: float):
        self.speed = speed

    def act(self, obs):
        return np.full((obs.shape[0], 1), self.speed)


def slider_preset() -> EnvPreset:
    ant = get_preset("ant")
    objectives = [
        Objective(name="ctrl", short="Rctrl", phrase="control cost", direction="minimize"),
        Objective(name="forward", short="Rfor", phrase="forward reward", direction="maximize"),
    ]
    return EnvPreset(
        name="slider",
        source="gymnasium",
        gym_id=SLIDER,
        info_keys=["reward_ctrl", "reward_forward"],
        vocabulary=Vocabulary(objectives=objectives),
        behaviour=ant.behaviour,  # the ant's bands and its "fall" phrase
    )


def measured(speed: float, episodes: int = 3):
    preset = slider_preset()
    played = run_episodes(preset, Constant(speed), episodes, seed=0)  # type: ignore[arg-type]
    summary = summarize_behaviour(
        [e.length for e in played],
        [e.terminated for e in played],
        [e.motion for e in played if e.motion is not None],
        time_limit=1000,
    )
    return preset, played, summary


@pytest.mark.parametrize(
    ("speed", "phrase"),
    [
        (0.0, "stand in place"),
        (0.04, "stand in place"),
        (0.3, "creep forward at 0.30 m/s"),
        (0.8, "walk forward at 0.80 m/s"),
        (-0.5, "move backward at 0.50 m/s"),
        (0.95, "walk forward at 0.95 m/s"),
    ],
)
def test_each_motion_gets_the_phrase_its_numbers_choose(speed, phrase):
    preset, played, summary = measured(speed)
    for e in played:
        assert e.motion is not None
        assert e.motion.speed == pytest.approx(speed)  # mean of info's x_velocity
        assert e.motion.displacement == pytest.approx(speed * DT * e.length)
        assert e.terminated == (speed > 0.9)
        assert e.length == (250 if speed > 0.9 else 1000)
    assert motion_phrase(preset.behaviour, summary) == phrase
    plan = plan_sentence("seg002", preset.behaviour, summary)
    assert plan.startswith(f"I plan to {phrase} (")
    falls = "In every evaluation episode it fell after about 250 steps."
    if speed > 0.9:
        assert plan.endswith(f"by carrying out policy seg002. {falls}")
    else:
        assert plan.endswith("by carrying out policy seg002.") and "fell" not in plan
    if speed < 0.1:
        assert "forward at" not in plan  # a standing or backward policy never moves forward
    if speed < -0.1:
        assert "m backward over" in plan and "m forward" not in plan


def test_plan_sentence_prints_the_numbers_that_chose_the_phrase():
    preset, _, summary = measured(0.04)
    assert plan_sentence("seg002", preset.behaviour, summary) == (
        "I plan to stand in place (0.04 m/s, 2.00 m forward over 1000 steps) by carrying out "
        "policy seg002."
    )
    preset, _, walker = measured(0.8)
    assert measured_numbers(preset.behaviour, walker) == "40.00 m forward over 1000 steps"


def test_some_falls_say_how_many():
    spec = get_preset("ant").behaviour
    motion = [EpisodeMotion(displacement=10.0, speed=1.0)] * 4
    summary = summarize_behaviour([1000, 740, 1000, 760], [False, True, False, True], motion, 1000)
    assert motion_phrase(spec, summary) == "walk forward at 1.00 m/s"
    assert ending_sentence(spec, summary) == (
        "In 2 of 4 evaluation episodes it fell after about 750 steps."
    )
    assert "over 875 steps on average" in measured_numbers(spec, summary)


def test_pooled_speed_is_over_steps_not_episodes():
    """A fast fall of 40 steps does not make 960 standing steps read as walking."""
    spec = get_preset("ant").behaviour
    motion = [EpisodeMotion(displacement=4.0, speed=2.0), EpisodeMotion(displacement=0, speed=0)]
    summary = summarize_behaviour([40, 960], [True, False], motion, 1000)
    assert summary.speed == pytest.approx(2.0 * 40 / 1000)
    assert motion_phrase(spec, summary) == "stand in place"


def test_a_preset_without_behaviour_is_phrased_neutrally():
    summary = summarize_behaviour([8, 8], [False, False], None, 1000)
    assert motion_phrase(None, summary) is None and ending_sentence(None, summary) is None
    assert (
        plan_sentence("p", None, summary) == "I plan to carry out policy p (episodes of 8 steps)."
    )
    early = summarize_behaviour([30, 50], [True, True], None, 1000)
    assert ending_sentence(None, early) == (
        "In every evaluation episode it ended early after about 40 steps."
    )
    # without a time limit, termination is how every episode ends: never "early"
    natural = summarize_behaviour([8, 8], [True, True], None, None)
    assert natural.terminated == 0 and ending_sentence(None, natural) is None


def test_same_behaviour_compares_phrases_not_numbers():
    spec = get_preset("ant").behaviour
    still = summarize_behaviour(
        [1000], [False], [EpisodeMotion(displacement=0.1, speed=0.01)], 1000
    )
    still2 = summarize_behaviour(
        [1000], [False], [EpisodeMotion(displacement=-0.3, speed=-0.05)], 1000
    )
    walker = summarize_behaviour([1000], [False], [EpisodeMotion(displacement=50, speed=1.0)], 1000)
    faller = summarize_behaviour([300], [True], [EpisodeMotion(displacement=0.1, speed=0.01)], 1000)
    assert same_behaviour(spec, still, still2)
    assert not same_behaviour(spec, still, walker)
    assert same_behaviour(spec, still, faller)  # the fall is its own sentence


def test_about_steps_rounds_like_a_person():
    assert [about_steps(x) for x in (7.4, 99, 253, 1000, 746)] == [7, 99, 250, 1000, 750]


def test_bands_must_open_and_rise():
    band = {"at_least": None, "phrase": "x"}
    keys = {"position_key": "x_position", "velocity_key": "x_velocity"}
    with pytest.raises(ValidationError, match="must start"):
        BehaviourSpec(**keys, bands=[{"at_least": 0.0, "phrase": "x"}])
    with pytest.raises(ValidationError, match="may use"):
        BehaviourSpec(**keys, bands=[{"at_least": None, "phrase": "go at {speeed}"}])
    with pytest.raises(ValidationError, match="rising"):
        BehaviourSpec(
            **keys, bands=[band, {"at_least": 1, "phrase": "a"}, {"at_least": 0.5, "phrase": "b"}]
        )
    spec = BehaviourSpec(**keys, bands=[band, {"at_least": 0.5, "phrase": "fast"}])
    assert spec.band(0.49).phrase == "x" and spec.band(0.5).phrase == "fast"


def test_a_missing_info_key_names_the_preset_and_the_keys():
    meter = BehaviourMeter(get_preset("ant").behaviour, "ant")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="reset info has no 'x_position'.*it has y"):
        meter.reset({"y": 1.0})


def test_every_builtin_locomotion_preset_measures_motion_from_its_env():
    """The info keys a preset names are really in its env's reset and step infos."""
    for name in ("ant", "halfcheetah", "hopper", "walker2d", "humanoid", "swimmer"):
        preset = get_preset(name)
        assert preset.behaviour is not None
        env = gym.make(preset.gym_id, **preset.kwargs)
        meter = BehaviourMeter(preset.behaviour, name)
        _, info = env.reset(seed=0)
        meter.reset(info)
        _, _, _, _, info = env.step(env.action_space.sample())
        meter.step(info)
        assert np.isfinite(meter.result().speed)
        env.close()
