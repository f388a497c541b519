"""``initial_member``: S starts with the untrained policy, valued by its replays before
any training, without exploring a weight; the training up to the first segment's end
is untouched, and runs stay seeded and resumable."""

from __future__ import annotations

import numpy as np
import pytest
from learner_helpers import (
    TINY,
    assert_seeded_and_resumes,
    ccs_records,
    log_without_timing,
    train,
    train_toy_with_config,
)

from v2f_cli.config import build_config
from v2f_cli.envs.presets import get_preset
from v2f_cli.errors import UserError
from v2f_cli.learn import records as rec
from v2f_cli.learn.episodes import run_episodes
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.schedule import AolsSchedule, Segment, plan_segments
from v2f_cli.learn.selection import VALUE_SEED
from v2f_cli.learn.snapshots import load_snapshot
from v2f_cli.report.ccs_report import ccs_run_data, members_table

EVAL = TINY | {"value_by": "eval", "value_episodes": 3, "initial_member": False}
INIT = EVAL | {"initial_member": True}


def test_the_untrained_policy_is_measured_by_replays_and_joins_s_unexplored(tmp_path):
    folder, _, result = train(INIT, tmp_path)
    assert result.status == "finished"
    init = load_snapshot(folder.policies / "init.pt")
    assert init.meta["step"] == 0 and init.meta["weight"] is None
    assert init.meta["measured_by"] == "eval"
    replay = run_episodes(get_preset("toy"), init, 3, VALUE_SEED)
    assert init.meta["measured_raw"] == np.mean([e.returns for e in replay], axis=0).tolist()
    records = ccs_records(folder)
    # in S from the first segment's end on, and never an explored weight: one /ccs
    # record per segment, as without it
    assert len(records) == 4
    assert any(m["label"]["snapshot"] == "init" for m in records[0]["members"])
    assert all(r["snapshot"] != "init" for r in records)
    members = {m.snapshot: m for m in folder.load().summary.ccs}
    assert members["init"].weight is None
    assert members["init"].raw == init.meta["measured_raw"]
    caption = str(members_table(ccs_run_data(folder, folder.load())).caption)
    assert "init: the untrained policy, before training" in caption


def test_the_untrained_policy_goes_on_only_where_it_is_strictly_best():
    # S: the stander (0, 1), untrained, and a runner (3, -2) trained under e_1. At
    # e_2 the stander is best; at their corner w = (0.5, 0.5), where both score 0.5,
    # the runner goes on (a stander does not learn to run in a few iterations); a
    # trained member tied with another keeps the first of equals, as without it.
    schedule = AolsSchedule(
        plan_segments(8, [0, 1], [1, 1], 4), ["a", "b"], "marginal", 1e-3, "best"
    )
    stander, runner = np.array([0.0, 1.0]), np.array([3.0, -2.0])
    assert schedule.add_member("init", stander, stander, None).snapshot == "init"
    schedule.end_segment(
        Segment("phase", 1, 0, 1, objective=0), np.array([1.0, 0.0]), runner, runner
    )
    corner = np.array([0.5, 0.5])
    assert float(corner @ stander) == float(corner @ runner)
    assert schedule.start_policy(np.array([0.0, 1.0])) == "init"
    assert schedule.start_policy(corner) == "seg000"
    assert schedule.start_policy(np.array([1.0, 0.0])) == "seg000"
    assert schedule.start_policy(np.array([0.49, 0.51])) == "init"  # best by 0.04
    # without the untrained policy: (1, 0) and (0, 1) tie at the centre, first kept
    plain = AolsSchedule(plan_segments(8, [0, 1], [1, 1], 4), ["a", "b"], "marginal", 1e-3, "best")
    for k, v in enumerate([[1.0, 0.0], [0.0, 1.0]]):
        plain.end_segment(
            Segment("phase", 1, k, 1, objective=k), np.eye(2)[k], np.array(v), np.array(v)
        )
    assert plain.start_policy(corner) == "seg000"


def test_the_first_segment_trains_as_without_it(tmp_path):
    # The first segment starts from the untrained policy either way (with reuse best,
    # S's best member for its weight is that policy itself): the same updates up to its
    # end, after which S differs.
    a, _, _ = train(EVAL, tmp_path / "a")
    b, _, _ = train(INIT, tmp_path / "b")

    def first_segment(folder):
        log = log_without_timing(folder.log_path)
        updates = [d for t, d in log if t == rec.TOPIC_UPDATE and d["segment"] == 0]
        end = max(d["step"] for d in updates)
        topics = (rec.TOPIC_UPDATE, rec.TOPIC_EPISODE)
        return [(t, d) for t, d in log if t in topics and d["step"] <= end]

    assert len(first_segment(a)) >= 4
    assert first_segment(a) == first_segment(b)
    assert [r["members"] for r in ccs_records(a)] != [r["members"] for r in ccs_records(b)]


def test_runs_with_the_initial_member_are_seeded_and_resume_exactly(tmp_path):
    assert_seeded_and_resumes(INIT, tmp_path, stops=(1, 4, 9))


def test_the_label_says_so_and_training_values_refuse_it(tmp_path):
    preset = get_preset("toy")
    assert method_of("ppo-ccs").label(build_config(INIT), preset) == (
        "PPO_CCS (no warm) (no refine) (segments 2)"
    )
    assert method_of("ppo-ccs").label(build_config(EVAL), preset) == (
        "PPO_CCS (no init) (no warm) (no refine) (segments 2)"
    )
    # the default, and left out where it cannot be: training values, single-objective PPO
    assert build_config({"env": "toy"}).initial_member is True
    assert build_config(TINY).initial_member is False
    assert build_config({"env": "toy", "algo": "ppo"}).initial_member is False
    with pytest.raises(UserError, match="initial_member is for --algo ppo-ccs with value_by"):
        build_config(TINY | {"initial_member": True})
    result = train_toy_with_config(tmp_path, 'value_by = "training"\ninitial_member = true\n')
    assert result.exit_code == 2
    assert "initial_member is for --algo ppo-ccs with value_by = eval" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())
