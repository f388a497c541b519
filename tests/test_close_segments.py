"""Once the phases have ended AOLS looks at the whole simplex: ``close_segments`` train at
its marginal weight there, and a run's final Delta_r bounds all of it, not the last
phase's region."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from learner_helpers import (
    TINY,
    assert_seeded_and_resumes,
    ccs_records,
    toy_label,
    train,
    train_toy_with_config,
)

from v2f_cli.ccs.aols import AOLS
from v2f_cli.config import build_config
from v2f_cli.envs.toy import toy_optimal_action, toy_value_vector
from v2f_cli.errors import UserError
from v2f_cli.learn import records as rec
from v2f_cli.learn.schedule import AolsSchedule, Segment, plan_segments
from v2f_cli.learn.trainer_state import load_trainer_checkpoint
from v2f_cli.registry.mcap_log import read_log
from v2f_cli.report.ccs_report import ccs_run_data, corners_table, summary_lines

NAMES = ["target1", "target2"]
# TINY: 16 iterations of 128 steps and no refinement, so the 2 closing iterations come
# out of the phases: 7 each, in segments of 4 and 3, then 2 closing segments of 1.
CLOSE = TINY | {"close_segments": 2}
# with a refinement, so a run's last checkpoint holds its final AOLS (the bench's tests)
REFINED = TINY | {"refine_share": 0.25, "value_by": "eval", "value_episodes": 2}


def test_the_plan_takes_them_from_the_refinement_or_else_the_phases():
    # 20 iterations: a warm start of 10, a refinement of 6 less the 2 closing ones
    plan = plan_segments(20, [0, 1], [1.0, 1.0], 2, 0.3, warm_share=0.5, close_segments=2)
    shape = [(s.phase, s.objective, s.iterations, s.warm, s.close, s.refine) for s in plan]
    assert shape == [
        (0, -1, 10, True, False, False),
        (1, 0, 1, False, False, False),
        (1, 0, 1, False, False, False),
        (2, 1, 1, False, False, False),
        (2, 1, 1, False, False, False),
        (3, -1, 1, False, True, False),
        (3, -1, 1, False, True, False),
        (4, -1, 4, False, False, True),
    ]
    assert [s.index for s in plan] == list(range(8))
    # without a refinement, out of the phases
    plan = plan_segments(16, [0, 1], [1.0, 1.0], 2, close_segments=2)
    assert [(s.phase, s.iterations, s.close) for s in plan] == [
        (0, 4, False),
        (0, 3, False),
        (1, 4, False),
        (1, 3, False),
        (2, 1, True),
        (2, 1, True),
    ]
    # the refinement keeps one iteration
    short = plan_segments(20, [0, 1], [1.0, 1.0], 2, 0.15, close_segments=5)
    assert [s.iterations for s in short if s.close] == [1, 1] and short[-1].iterations == 1
    assert sum(s.iterations for s in short) == 20
    # or out of the phases, which keep one iteration each: the refinement as without them
    plan = plan_segments(
        20, [0, 1], [1.0, 1.0], 2, 0.3, warm_share=0.5, close_segments=3, close_from="phases"
    )
    assert [(s.phase, s.iterations, s.close, s.refine) for s in plan[1:]] == [
        (1, 1, False, False),
        (2, 1, False, False),
        (3, 1, True, False),
        (3, 1, True, False),
        (4, 6, False, True),
    ]
    # or out of the warm start, which keeps one iteration: the phases and the
    # refinement as without them
    plan = plan_segments(
        20, [0, 1], [1.0, 1.0], 2, 0.3, warm_share=0.5, close_segments=3, close_from="warm_start"
    )
    assert [(s.phase, s.iterations, s.warm, s.close, s.refine) for s in plan] == [
        (0, 7, True, False, False),
        (1, 1, False, False, False),
        (1, 1, False, False, False),
        (2, 1, False, False, False),
        (2, 1, False, False, False),
        (3, 1, False, True, False),
        (3, 1, False, True, False),
        (3, 1, False, True, False),
        (4, 6, False, False, True),
    ]
    tight = plan_segments(
        8, [0, 1], [1.0, 1.0], 1, warm_share=0.5, close_segments=9, close_from="warm_start"
    )
    assert [(s.iterations, s.warm, s.close) for s in tight][:1] == [(1, True, False)]
    assert sum(s.close for s in tight) == 3 and sum(s.iterations for s in tight) == 8
    # without a warm start, out of the phases (which keep one iteration)
    assert plan_segments(16, [0, 1], [1.0, 1.0], 2, close_segments=2, close_from="warm_start") == (
        plan_segments(16, [0, 1], [1.0, 1.0], 2, close_segments=2)
    )
    # and none without: the plan before
    assert plan_segments(20, [0, 1], [1.0, 1.0], 2, 0.3, close_segments=0) == plan_segments(
        20, [0, 1], [1.0, 1.0], 2, 0.3
    )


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


def test_closing_segments_train_at_the_marginal_weight_of_the_whole_simplex():
    # one segment per phase: each phase trains its extreme only
    plan = plan_segments(8, [0, 1], [1.0, 1.0], 1, 0.5, close_segments=3)
    schedule = AolsSchedule(plan, NAMES, "marginal", 1e-3, "best", np.ones(2))
    phases = [s for s in plan if not (s.close or s.refine)]
    assert [w.tolist() for w in play(schedule, phases)] == [[1.0, 0.0], [0.0, 1.0]]
    in_region = schedule.front()  # the last phase's region, R_2 (w_2 >= w_1)
    assert all(w[1] >= w[0] for w in in_region.bound.corner_weights)
    W = schedule.W.copy()
    open_before = whole_simplex(schedule).delta_max
    for seg in (s for s in plan if s.close):
        expected = whole_simplex(schedule).next_weight()
        (w,) = play(schedule, [seg])
        np.testing.assert_array_equal(w, expected)
    np.testing.assert_array_equal(schedule.W, W)  # they set no row of the IORM
    assert schedule.describe(plan[-2]) == "close"
    # the perfect solver's closing segments tighten the bound of the whole simplex
    assert whole_simplex(schedule).delta_max < open_before
    assert len(schedule.front().members) >= 3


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


@pytest.mark.parametrize("settings", [TINY, CLOSE], ids=["phases", "closing"])
def test_a_run_reports_the_bound_of_the_whole_simplex(tmp_path, settings):
    folder, _, result = train(settings, tmp_path / "runs")
    assert result.status == "finished"
    summary = folder.load().summary
    aols = aols_at_the_end(folder)  # the last checkpoint: before the finish
    assert (aols.region is None) == (settings is CLOSE)  # the phases ended before it
    aols.set_region(None)
    expected = aols.summary()
    assert summary.final_bound.corner_weights == expected.corner_weights
    assert summary.final_bound.improvements == expected.improvements
    assert (summary.delta_max, summary.delta_r) == (expected.delta_max, expected.delta_r)
    data = ccs_run_data(folder, folder.load())
    assert data["corner_weights"] == expected.corner_weights and data["bound_over"] == "simplex"
    assert "over the whole simplex" in str(corners_table(data).title)
    assert summary_lines(data)[0].startswith("over the whole simplex: marginal weight")


def test_a_runs_closing_segments_in_its_log(tmp_path):
    folder, _, _ = train(CLOSE, tmp_path / "runs")
    records = ccs_records(folder)
    closing = [r for r in records if r["phase"] == 2]
    assert [r["segment"] for r in closing] == [4, 5]
    # each closing weight is the marginal weight of AOLS's state before it: the second
    # one's is the first's record (over the whole simplex already)
    assert closing[1]["weight"] == records[records.index(closing[1]) - 1]["marginal_weight"]
    iorm_segments = {m.data["phase"] for m in read_log(folder.log_path, [rec.TOPIC_IORM])}
    assert iorm_segments == {0, 1}  # no IORM row for a closing segment
    updates = [m.data for m in read_log(folder.log_path, [rec.TOPIC_UPDATE])]
    assert len(updates) == 16 and [u["segment"] for u in updates[-2:]] == [4, 5]


def test_runs_with_closing_segments_are_seeded_and_resume_exactly(tmp_path):
    # stopped as the phases end, and between the closing segments
    assert_seeded_and_resumes(CLOSE, tmp_path, stops=(14, 15))


def test_closing_segments_out_of_the_warm_start_train_after_the_phases(tmp_path):
    # 16 iterations: a warm start of 8 less the 2 closing ones, the phases' 8 (2 segments
    # of 2 per objective) as without them, then the closing segments
    warm = TINY | {"warm_share": 0.5, "close_segments": 2, "close_from": "warm_start"}
    folder, _, _ = train(warm, tmp_path / "runs")
    updates = [m.data["segment"] for m in read_log(folder.log_path, [rec.TOPIC_UPDATE])]
    assert updates == [0] * 6 + [1, 1, 2, 2, 3, 3, 4, 4, 5, 6]
    closing = [r for r in ccs_records(folder) if r["segment"] in (5, 6)]
    assert [r["phase"] for r in closing] == [3, 3]  # the phase after the phases
    # stopped inside the warm start, and between the closing segments
    assert_seeded_and_resumes(warm, tmp_path / "resumed", stops=(3, 15))


def test_the_label_says_so_and_other_setups_refuse_it(tmp_path):
    label = toy_label
    assert "close" not in label(TINY)  # the default
    assert "(close 2)" in label(CLOSE)
    assert "(close 2) (close from the phases)" in label(CLOSE | {"close_from": "phases"})
    warm = CLOSE | {"close_from": "warm_start"}
    assert "(close 2) (close from the warm start)" in label(warm)
    assert build_config({"env": "toy", "algo": "ppo"}).close_segments == 0
    for wrong in (CLOSE | {"algo": "ppo"}, CLOSE | {"weights": "fixed"}):
        with pytest.raises(UserError, match="close_segments is for --algo ppo-ccs"):
            build_config(wrong)
    result = train_toy_with_config(tmp_path, "close_segments = 2\nweights = 'fixed'\n")
    assert result.exit_code == 2
    assert "close_segments is for --algo ppo-ccs" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_the_bench_counts_the_explorations_a_bound_needs_with_a_confirming_solver(tmp_path):
    """bench.closing_need: from a run's final AOLS, S's best member answers every next
    weight until AOLS converges; the counts follow the trace."""
    from bench.closing_need import _first, _stays, confirm_until_converged
    from bench.front_grid import final_aols

    assert _first(np.array([False, True, False, True])) == 1
    assert _stays(np.array([False, True, False, True, True])) == 3
    assert _stays(np.array([True, True])) == 0 and _stays(np.array([True, False])) is None
    folder, _, _ = train(REFINED, tmp_path / "runs")
    record = folder.load()
    aols = final_aols(folder)
    members = aols.values.copy()
    out = confirm_until_converged(aols, target=0.05, gap=1.0, limit=50)
    assert (out["delta_max"], out["delta_r"]) == (record.summary.delta_max, record.summary.delta_r)
    assert out["converged"] and np.array_equal(aols.values, members)  # no member added
    assert out["explored"] >= 1 and out["explored"] == len(out["trace"]) - 1
    assert out["last"]["delta_r"] == 0.0
    ratios = [t["delta_r"] for t in out["trace"]]
    assert all(r <= 0.05 for r in ratios[out["stays_at_target_from"] :])
