"""The weight-schedule seam: the schedules alone, the methods, and the trainer driving
any schedule through the same loop."""

from __future__ import annotations

import json

import numpy as np
import pytest
from learner_helpers import TINY

from v2f_cli.config import build_config
from v2f_cli.envs.presets import get_preset
from v2f_cli.envs.toy import toy_optimal_action, toy_value_vector
from v2f_cli.errors import UserError
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.records import TOPIC_CCS, TOPIC_IORM, TOPIC_UPDATE
from v2f_cli.learn.schedule import AolsSchedule, FixedWeight, Segment, plan_segments
from v2f_cli.learn.session import StopFlag, run_training, start_run
from v2f_cli.registry.mcap_log import read_log


def test_fixed_weight_is_e_k_or_the_env_rewards_weight():
    """FixedWeight takes a raw-value preference: e_k for objective k, ones for the env."""
    scales = np.array([2.0, 6.0])
    seg = Segment("phase", 0, 0, 5)
    assert FixedWeight(5, np.array([0.0, 1.0]), "target2").start_segment(seg, scales).tolist() == [
        0.0,
        1.0,
    ]
    # sum_i r_i = sum_i s_i (r_i / s_i): the env reward is w proportional to the scales
    env = FixedWeight(5, np.ones(2), "env")
    assert env.start_segment(seg, scales).tolist() == [0.25, 0.75]
    assert env.segments == [seg] and env.describe(seg) == "env"
    assert env.end_segment(seg, np.ones(2) / 2, np.ones(2), np.ones(2)) is None
    assert env.iorm() is None and env.front().members == []


def play_toy(schedule: AolsSchedule, horizon: int = 8) -> list[str]:
    """Drive a schedule with the toy task's exact optimum for each weight (a perfect
    solver); return the snapshots that entered S."""
    entered = []
    for seg in schedule.segments:
        w = schedule.start_segment(seg, np.ones(2))
        raw = toy_value_vector(toy_optimal_action(w, 2), 2, horizon)
        result = schedule.end_segment(seg, w, raw, raw)
        assert result is not None
        if result.snapshot is not None:
            assert result.snapshot == f"seg{seg.index:03d}"
            entered.append(result.snapshot)
    return entered


def test_aols_schedule_finds_the_toy_front_and_round_trips():
    segments = plan_segments(8, [0, 1], [1.0, 1.0], 4)
    schedule = AolsSchedule(segments, ["target1", "target2"], "marginal", 1e-3, "best")
    entered = play_toy(schedule)
    front = schedule.front()
    # First e_1 and e_2, then the marginal weights between: at least 3 optimal points.
    assert len(front.members) >= 3 and {m.snapshot for m in front.members} <= set(entered)
    for m in front.members:  # each member's raw value is the optimum for its weight
        w = np.asarray(m.weight)
        expected = toy_value_vector(toy_optimal_action(w, 2), 2, 8)
        np.testing.assert_allclose(m.raw, expected)
    assert front.W is not None and np.allclose(front.W.sum(axis=1), 1.0)
    # Row i of W stays in R_i (w_i is its largest entry).
    assert all(front.W[i, i] == front.W[i].max() for i in range(2))
    state = json.loads(json.dumps(schedule.state_dict()))
    other = AolsSchedule(segments, ["target1", "target2"], "marginal", 1e-3, "best")
    other.load_state_dict(state)
    again = other.front()
    assert again.members == front.members and (again.delta_max, again.delta_r) == (
        front.delta_max,
        front.delta_r,
    )
    np.testing.assert_array_equal(again.W, front.W)
    seg = Segment("phase", 1, 8, 1, objective=1)
    np.testing.assert_array_equal(
        other.start_segment(seg, np.ones(2)), schedule.start_segment(seg, np.ones(2))
    )


def test_fixed_w_mode_keeps_the_identity():
    segments = plan_segments(4, [0, 1], [1.0, 1.0], 2)
    schedule = AolsSchedule(segments, ["a", "b"], "fixed", 1e-3, "last")
    weights = [schedule.start_segment(s, np.ones(2)).tolist() for s in segments]
    assert weights == [[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]]


def test_methods_name_their_schedule_label_and_ccs():
    preset = get_preset("toy")
    ppo = build_config({"env": "toy", "algo": "ppo", "objective": "target2"})
    ccs = build_config({"env": "toy", "weights": "corner"})
    assert not method_of("ppo").has_ccs and method_of("ppo-ccs").has_ccs
    assert method_of("ppo").label(ppo, preset) == "PPO (R2)"
    assert method_of("ppo-ccs").label(ccs, preset) == "PPO_CCS (corner)"
    assert isinstance(method_of("ppo").schedule(ppo, preset), FixedWeight)
    assert isinstance(method_of("ppo-ccs").schedule(ccs, preset), AolsSchedule)
    with pytest.raises(UserError, match="known: ppo, ppo-ccs"):
        method_of("sac")
    bad = build_config({"env": "toy", "phase_shares": [1.0, 1.0, 1.0]})
    with pytest.raises(UserError, match="phase_shares has 3 entries for 2 phases"):
        method_of("ppo-ccs").validate(bad, preset)


class RecordingSchedule(FixedWeight):
    """A schedule of its own: two segments under [0.5, 0.5], each end recorded."""

    def __init__(self, iterations: int):
        super().__init__(iterations, np.ones(2), "half")
        half = iterations // 2
        self.segments = [Segment("phase", 0, 0, half), Segment("phase", 0, 1, iterations - half)]
        self.calls: list[tuple] = []

    def start_segment(self, seg, scales):
        self.calls.append(("start", seg.index))
        return np.array([0.5, 0.5])

    def end_segment(self, seg, weight, raw, value):
        self.calls.append(("end", seg.index, weight.tolist()))
        return None


def test_the_trainer_drives_any_schedule(tmp_path):
    cfg = build_config(TINY)  # 16 iterations of the toy task
    folder, trainer = start_run(cfg, tmp_path)
    trainer.schedule = RecordingSchedule(cfg.iterations)
    result = run_training(folder, trainer, None, StopFlag())
    assert result.status == "finished"
    assert trainer.schedule.calls == [
        ("start", 0),
        ("end", 0, [0.5, 0.5]),
        ("start", 1),
        ("end", 1, [0.5, 0.5]),
    ]
    updates = [m.data for m in read_log(folder.log_path, [TOPIC_UPDATE])]
    assert len(updates) == cfg.iterations
    assert {tuple(u["weight"]) for u in updates} == {(0.5, 0.5)}
    assert [u["segment"] for u in updates] == [0] * 8 + [1] * 8
    # no IORM and no CCS from a schedule that keeps none; the final policy is reported
    assert not list(read_log(folder.log_path, [TOPIC_IORM, TOPIC_CCS]))
    assert folder.load().summary.selected == "final"
