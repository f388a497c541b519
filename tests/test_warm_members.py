"""``warm_members``: S is offered the warm start's policy part-way, valued by replays
like a segment's end and exploring no weight; the warm start trains as without them,
and runs stay seeded and resumable."""

from __future__ import annotations

import numpy as np
import pytest
from learner_helpers import (
    TINY,
    assert_seeded_and_resumes,
    ccs_records,
    log_without_timing,
    toy_label,
    train,
    train_toy_with_config,
)

from v2f_cli.config import build_config
from v2f_cli.envs.presets import get_preset
from v2f_cli.errors import UserError
from v2f_cli.learn import records as rec
from v2f_cli.learn.episodes import run_episodes
from v2f_cli.learn.schedule import (
    AolsSchedule,
    is_warm_snapshot,
    plan_segments,
    warm_member_points,
)
from v2f_cli.learn.selection import VALUE_SEED
from v2f_cli.learn.snapshots import load_snapshot
from v2f_cli.report.ccs_report import ccs_run_data, members_table

# 16 iterations of 128 steps: a warm start of 8, then 4 phase segments of 2
WARM = TINY | {
    "value_by": "eval",
    "value_episodes": 3,
    "initial_member": False,
    "warm_share": 0.5,
    "steps": 2048,
    "warm_members": 0,
}
PART_WAY = WARM | {"warm_members": 3}  # joining S after the phases


def test_the_points_are_evenly_spaced_before_the_end():
    assert warm_member_points(8, 3) == [2, 4, 6]
    assert warm_member_points(159, 3) == [40, 80, 119]  # HalfCheetah's 1M-step warm start
    assert warm_member_points(2, 3) == [1]  # too short for 3: rounding merges them
    assert warm_member_points(1, 2) == []
    assert warm_member_points(10, 0) == []
    assert is_warm_snapshot("warm2") and not is_warm_snapshot("warm")
    assert not is_warm_snapshot("seg000") and not is_warm_snapshot("init")


def test_a_part_way_member_joins_s_without_exploring_a_weight():
    # S: a runner (3, -2) explored at e_1; the warm start part-way (2, 0.5) is above
    # the line from it to nothing else, so it enters, and the explored weights stay one
    schedule = AolsSchedule(
        plan_segments(8, [0, 1], [1, 1], 4), ["a", "b"], "marginal", 1e-3, "best"
    )
    runner, part_way = np.array([3.0, -2.0]), np.array([2.0, 0.5])
    seg = plan_segments(8, [0, 1], [1, 1], 4)[0]
    schedule.end_segment(seg, np.array([1.0, 0.0]), runner, runner)
    result = schedule.add_member("warm1", part_way, part_way, np.array([0.5, 0.5]))
    assert result.snapshot == "warm1"
    assert len(schedule.aols.explored) == 1
    members = {m.snapshot: m for m in schedule.front().members}
    assert members["warm1"].weight == [0.5, 0.5]
    assert schedule.start_policy(np.array([0.0, 1.0])) == "warm1"
    # a dominated one does not enter
    assert schedule.add_member("warm2", part_way - 1, part_way - 1, None).snapshot is None


def test_the_warm_start_part_way_is_measured_by_replays_and_offered_to_s(tmp_path):
    folder, trainer, result = train(PART_WAY, tmp_path)
    assert result.status == "finished"
    batch = trainer.cfg.batch_size
    record = folder.load()
    snapshots = [s for s in record.summary.snapshots if is_warm_snapshot(s)]
    assert snapshots, "the toy's warm start part-way entered S at least once"
    preset = get_preset("toy")
    records = ccs_records(folder)
    for name in snapshots:
        k = int(name[4:])
        policy = load_snapshot(folder.policies / f"{name}.pt")
        assert policy.meta["step"] == [2, 4, 6][k - 1] * batch
        assert policy.meta["measured_by"] == "eval"
        replay = run_episodes(preset, policy, 3, VALUE_SEED)
        assert policy.meta["measured_raw"] == np.mean([e.returns for e in replay], axis=0).tolist()
        # trained under the warm start's weight
        assert policy.meta["weight"] == records[0]["weight"]
    # never an explored weight: one segment record per segment (the warm start's end
    # and 4 phase segments); after the phases, one more per part-way policy offered
    segments = [r for r in records if r.get("offered") is None]
    assert len(segments) == 5
    assert all(not is_warm_snapshot(str(r["snapshot"])) for r in segments)
    offered = [r for r in records if r.get("offered") is not None]
    assert [r["offered"] for r in offered] == ["warm1", "warm2", "warm3"]
    assert records[-3:] == offered  # once the phases have ended
    for r in offered:  # a snapshot only for those that entered
        assert r["entered"] == (folder.policies / f"{r['offered']}.pt").is_file()
        assert r["entered"] == (r["offered"] in snapshots)
    if any(is_warm_snapshot(m.snapshot) for m in record.summary.ccs):
        data = ccs_run_data(folder, record)
        assert "the warm start part-way, no weight explored" in str(members_table(data).caption)


def test_the_warm_start_and_the_phases_train_as_without_them(tmp_path):
    a, _, _ = train(WARM, tmp_path / "a")
    b, _, _ = train(PART_WAY, tmp_path / "b")

    def updates(folder, segments):
        log = log_without_timing(folder.log_path)
        return [(t, d) for t, d in log if t == rec.TOPIC_UPDATE and d["segment"] in segments]

    assert len(updates(a, {0})) == 8
    # the phases too, which see S as without them
    assert updates(a, range(5)) == updates(b, range(5))
    segments = [r for r in ccs_records(b) if r.get("offered") is None]
    assert ccs_records(a) == segments


def test_after_the_phases_they_join_before_the_refinement_starts(tmp_path):
    refine = {"refine_share": 0.25, "steps": 2560}  # 20 iterations: the last 5 refine
    a, _, _ = train(WARM | refine, tmp_path / "a")
    b, _, _ = train(PART_WAY | refine, tmp_path / "b")
    log = log_without_timing(b.log_path)
    refine_steps = [d["step"] for t, d in log if t == rec.TOPIC_UPDATE and d["segment"] == 5]
    offered = [r for r in ccs_records(b) if r.get("offered") is not None]
    assert len(offered) == 3 and len(refine_steps) == 5
    assert all(r["step"] < min(refine_steps) for r in offered)
    phases = [(t, d) for t, d in log_without_timing(a.log_path) if t == rec.TOPIC_UPDATE]
    assert phases[:15] == [(t, d) for t, d in log if t == rec.TOPIC_UPDATE][:15]


def test_runs_with_warm_members_are_seeded_and_resume_exactly(tmp_path):
    assert_seeded_and_resumes(PART_WAY, tmp_path, stops=(3, 9, 15))


def test_the_label_says_so_and_other_setups_refuse_it(tmp_path):
    label = toy_label
    assert "warm members" not in label(PART_WAY)  # the defaults
    assert "(no warm members)" in label(WARM)
    assert "(warm members 2)" in label(WARM | {"warm_members": 2})
    # the default, and left out where it cannot be: training values, no warm start, PPO
    assert build_config({"env": "toy"}).warm_members == 3
    assert build_config(TINY).warm_members == 0
    assert build_config({"env": "toy", "warm_share": 0.0}).warm_members == 0
    assert build_config({"env": "toy", "algo": "ppo"}).warm_members == 0
    for wrong in (
        TINY | {"warm_members": 2},  # training values
        WARM | {"warm_members": 2, "warm_share": 0.0},  # no warm start
    ):
        with pytest.raises(UserError, match="warm_members is for --algo ppo-ccs"):
            build_config(wrong)
    result = train_toy_with_config(tmp_path, "warm_members = 2\nwarm_share = 0.0\n")
    assert result.exit_code == 2
    assert "warm_members is for --algo ppo-ccs with value_by = eval and warm_share > 0" in (
        result.stderr
    )
    assert len(result.stderr.strip().splitlines()) == 1
