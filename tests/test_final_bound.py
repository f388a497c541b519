"""Once the phases have ended AOLS looks at the whole simplex: a run's final Delta_r
bounds all of it, not the last phase's region."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from learner_helpers import TINY, train

from v2f_cli.ccs.aols import AOLS
from v2f_cli.envs.toy import toy_optimal_action, toy_value_vector
from v2f_cli.learn.schedule import AolsSchedule, Segment, plan_segments
from v2f_cli.learn.trainer_state import load_trainer_checkpoint
from v2f_cli.report.ccs_report import ccs_run_data, corners_table, summary_lines

NAMES = ["target1", "target2"]
# with a refinement, so a run's last checkpoint holds its final AOLS
REFINED = TINY | {"refine_share": 0.25, "value_by": "eval", "value_episodes": 2}


def play(schedule: AolsSchedule, segments: list[Segment]) -> list[np.ndarray]:
    """Train ``segments`` with the toy task's exact optimum for each weight (a perfect
    solver); the weights they trained under."""
    weights = []
    for seg in segments:
        w = schedule.start_segment(seg, np.ones(2))
        raw = toy_value_vector(toy_optimal_action(w, 2), 2, 8)
        schedule.end_segment(seg, w, raw, raw)
        weights.append(w)
    return weights


def whole_simplex(schedule: AolsSchedule) -> AOLS:
    aols = AOLS.from_dict(schedule.aols.to_dict())
    aols.set_region(None)
    return aols


def test_the_final_bound_covers_the_whole_simplex():
    plan = plan_segments(8, [0, 1], [1.0, 1.0], 2)
    schedule = AolsSchedule(plan, NAMES, "marginal", 1e-3, "best")
    play(schedule, plan)
    region = schedule.front()
    schedule.end_phases()
    final = schedule.front()
    simplex = whole_simplex(schedule)
    assert final.bound.corner_weights == simplex.summary().corner_weights
    assert (final.delta_max, final.delta_r) == (simplex.delta_max, simplex.delta_r)
    # the corners of both regions, where the last phase's saw its own only
    assert any(w[0] > w[1] for w in final.bound.corner_weights)
    assert not any(w[0] > w[1] for w in region.bound.corner_weights)
    assert final.delta_max >= region.delta_max


def aols_at_the_end(folder) -> AOLS:
    _, state = load_trainer_checkpoint(Path(folder.last_checkpoint))
    return AOLS.from_dict(state.schedule["aols"])


def test_a_run_reports_the_bound_of_the_whole_simplex(tmp_path):
    folder, _, result = train(TINY, tmp_path / "runs")
    assert result.status == "finished"
    summary = folder.load().summary
    aols = aols_at_the_end(folder)  # the last checkpoint: before the finish
    assert aols.region is not None  # the phases ended after it, at the finish
    aols.set_region(None)
    expected = aols.summary()
    assert summary.final_bound.corner_weights == expected.corner_weights
    assert summary.final_bound.improvements == expected.improvements
    assert (summary.delta_max, summary.delta_r) == (expected.delta_max, expected.delta_r)
    data = ccs_run_data(folder, folder.load())
    assert data["corner_weights"] == expected.corner_weights and data["bound_over"] == "simplex"
    assert "over the whole simplex" in str(corners_table(data).title)
    assert summary_lines(data)[0].startswith("over the whole simplex: marginal weight")
