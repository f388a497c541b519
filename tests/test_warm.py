"""The warm start (``warm_share``): its plan by hand, that its segment trains under the
preference and offers its value to S, and that runs with it stay seeded and
resumable."""

from __future__ import annotations

import numpy as np
import pytest
from learner_helpers import TINY, assert_seeded_and_resumes, train

from v2f_cli.config import build_config
from v2f_cli.envs.presets import get_preset
from v2f_cli.errors import UserError
from v2f_cli.learn import records as rec
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.schedule import plan_segments
from v2f_cli.registry.mcap_log import read_log

WARM = TINY | {
    "warm_share": 0.25
}  # on the paper start, with a warm start  # 16 iterations: 4 under the preference, 12 for AOLS


def test_the_warm_start_is_a_first_segment_of_its_share():
    segments = plan_segments(16, [0, 1], [1, 1], 2, warm_share=0.25)
    assert [(s.kind, s.phase, s.objective, s.iterations) for s in segments] == [
        ("warm", 0, None, 4),
        ("phase", 1, 0, 3),
        ("phase", 1, 0, 3),
        ("phase", 2, 1, 3),
        ("phase", 2, 1, 3),
    ]
    assert [s.index for s in segments] == list(range(5))
    # with a refinement too: warm first, refine last, the phases between keep the rest
    both = plan_segments(16, [0, 1], [1, 1], 2, refine_share=0.25, warm_share=0.25)
    assert [(s.kind, s.phase, s.iterations) for s in both] == [
        ("warm", 0, 4),
        ("phase", 1, 2),
        ("phase", 1, 2),
        ("phase", 2, 2),
        ("phase", 2, 2),
        ("refine", 3, 4),
    ]
    # a tiny share still gets an iteration, and every phase keeps one: of 4 iterations,
    # 0.99 rounds to all 4, and the warm start yields the phases their 2
    assert plan_segments(16, [0, 1], [1, 1], 2, warm_share=0.01)[0].iterations == 1
    nearly_all = plan_segments(4, [0, 1], [1, 1], 2, warm_share=0.99)
    assert [(s.kind, s.objective, s.iterations) for s in nearly_all] == [
        ("warm", None, 2),
        ("phase", 0, 1),
        ("phase", 1, 1),
    ]
    assert all(s.kind == "phase" for s in plan_segments(16, [0, 1], [1, 1], 2))


def test_warm_share_is_for_ppo_ccs_leaves_the_phases_a_budget_and_is_labelled():
    with pytest.raises(UserError, match="warm_share"):
        build_config({"env": "toy", "algo": "ppo", "warm_share": 0.5})
    with pytest.raises(UserError, match="leave the phases"):
        build_config({"env": "toy", "warm_share": 0.5, "refine_share": 0.5})
    # a label says when the warm start is not the default's
    preset = get_preset("toy")
    label = {
        share: method_of("ppo-ccs").label(build_config({"env": "toy", "warm_share": share}), preset)
        for share in (0.65, 0.6, 0.0, 0.25)
    }
    assert label == {
        0.65: "PPO_CCS",
        0.6: "PPO_CCS (warm 0.6)",  # the default before 0.65
        0.0: "PPO_CCS (no warm)",
        0.25: "PPO_CCS (warm 0.25)",
    }
    # 0.65 of the budget by default for PPO_CCS; PPO takes none
    assert build_config({"env": "toy"}).warm_share == 0.65
    assert build_config({"env": "toy", "algo": "ppo"}).warm_share == 0.0


def test_the_warm_segment_trains_under_the_preference_and_enters_s(tmp_path):
    folder, _, result = train(WARM, tmp_path)
    assert result.status == "finished"
    record = folder.load()
    # TINY: the paper's values, 2 segments per phase
    assert record.label == "PPO_CCS (value training) (warm 0.25) (no refine) (segments 2)"
    scales = np.asarray(record.objective_scales)
    updates = [m.data for m in read_log(folder.log_path, [rec.TOPIC_UPDATE])]
    warm = [u for u in updates if u["segment"] == 0]
    assert len(warm) == 4
    # --prefer env: the plain sum of the raw objectives, on the normalised ones
    for u in warm:
        assert np.allclose(u["weight"], scales / scales.sum())
    # then the first phase begins with its extreme weight, as without a warm start
    assert next(u["weight"] for u in updates if u["segment"] == 1) == [1.0, 0.0]
    ccs = [m.data for m in read_log(folder.log_path, [rec.TOPIC_CCS])]
    assert ccs[0]["segment"] == 0 and ccs[0]["entered"]
    assert np.allclose(ccs[0]["weight"], scales / scales.sum())
    # the warm segment sets no row of the IORM: every IORM record is a phase's
    iorm = [m.data for m in read_log(folder.log_path, [rec.TOPIC_IORM])]
    assert iorm and all(r["row"] in (0, 1) for r in iorm)
    assert min(r["step"] for r in iorm) > max(u["step"] for u in warm)
    assert (folder.policies / "seg000.pt").is_file()  # a member like any other


def test_runs_with_a_warm_start_are_seeded_and_resume_exactly(tmp_path):
    # stop inside the warm start and where the first phase starts
    assert_seeded_and_resumes(WARM, tmp_path, stops=(2, 4))
