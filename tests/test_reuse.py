"""Policy reuse (``reuse = "best"``): which member a segment starts from, that the
switch restores it exactly, and that runs with it stay seeded and resumable."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from learner_helpers import TINY, TOY_SOLVING, log_without_timing, train
from test_learner import max_utility_loss

from v2f_cli.learn import records as rec
from v2f_cli.learn.schedule import AolsSchedule, Segment, plan_segments
from v2f_cli.learn.session import StopFlag, reopen_run, run_training
from v2f_cli.registry.checkpoints import load_checkpoint
from v2f_cli.registry.mcap_log import read_log
from v2f_cli.registry.schema import SNAPSHOT

REUSE = TINY | {"reuse": "best"}  # the default, stated: these tests are about it


def schedule_with(values: list[list[float]], reuse: str) -> AolsSchedule:
    """A schedule whose S holds these (normalised) values, as seg000, seg001, ..."""
    schedule = AolsSchedule(
        plan_segments(8, [0, 1], [1, 1], 4), ["a", "b"], "marginal", 1e-3, reuse
    )
    for k, v in enumerate(values):
        w = np.eye(2)[k % 2] if k < 2 else np.array([0.5, 0.5])
        schedule.end_segment(
            Segment("phase", 0, k, 1, objective=0), w, np.asarray(v), np.asarray(v)
        )
    return schedule


def test_best_reuse_starts_from_the_member_with_the_highest_w_dot_v():
    # S: (10, 0), (0, 10), (6, 6). Under w = (0.9, 0.1) the first is best (9 > 6 > 1),
    # under (0.5, 0.5) the third (6 > 5), under (0.2, 0.8) the second (8 > 6 > 2).
    schedule = schedule_with([[10, 0], [0, 10], [6, 6]], "best")
    assert [m.label["snapshot"] for m in schedule.aols.members] == ["seg000", "seg001", "seg002"]
    assert schedule.start_policy(np.array([0.9, 0.1])) == "seg000"
    assert schedule.start_policy(np.array([0.5, 0.5])) == "seg002"
    assert schedule.start_policy(np.array([0.2, 0.8])) == "seg001"
    # the paper's reading continues from the policy as it is; an empty S has nothing
    assert schedule_with([[10, 0], [0, 10]], "last").start_policy(np.array([0.9, 0.1])) is None
    assert schedule_with([], "best").start_policy(np.array([0.5, 0.5])) is None


def test_reuse_restores_the_members_networks_and_statistics_exactly(tmp_path):
    folder, trainer, result = train(REUSE, tmp_path)
    assert result.status == "finished"
    member = trainer.schedule.front().members[0].snapshot
    tensors, meta = load_checkpoint(folder.policies / f"{member}.pt", SNAPSHOT)
    assert trainer.policy_source != member  # it has trained since: a real switch
    trainer.continue_from(member)
    state = trainer.model.state_dict()
    assert all(torch.equal(state[k], tensors["model"][k]) for k in state)
    assert trainer.obs_norm is not None and trainer.obs_norm.state_dict() == meta["obs_norm"]
    assert trainer.optimizer.state_dict()["state"] == {}  # a fresh optimiser
    assert trainer.policy_source == member


def test_runs_with_reuse_are_seeded_and_resume_exactly(tmp_path):
    whole, trainer, _ = train(REUSE, tmp_path / "whole")
    again, _, _ = train(REUSE, tmp_path / "again")
    assert log_without_timing(whole.log_path) == log_without_timing(again.log_path)
    last, _, _ = train(TINY | {"reuse": "last"}, tmp_path / "last")
    # reuse changed what was trained (the toy run switches policy at least once)
    assert log_without_timing(last.log_path) != log_without_timing(whole.log_path)
    # TINY's segments end after iterations 4, 8 and 12: stop inside one and at the ends,
    # where the next segment's switch happens right after the checkpoint
    for stop_after in (3, 4, 8, 9):
        cut, _, result = train(REUSE, tmp_path / f"cut{stop_after}", stop_after=stop_after)
        assert result.status == "interrupted"
        resumed = reopen_run(cut)
        run_training(cut, resumed, None, StopFlag(), resumed=True)
        assert log_without_timing(cut.log_path) == log_without_timing(whole.log_path)
    # the paper's one actor resumes exactly too, at a segment's end and inside one
    for stop_after in (4, 9):
        cut, _, _ = train(TINY | {"reuse": "last"}, tmp_path / f"last{stop_after}", stop_after)
        run_training(cut, reopen_run(cut), None, StopFlag(), resumed=True)
        assert log_without_timing(cut.log_path) == log_without_timing(last.log_path)


@pytest.mark.slow
def test_reuse_recovers_the_toy_front_at_least_as_well(tmp_path):
    losses = {}
    for reuse in ("last", "best"):
        folder, _, _ = train(TOY_SOLVING | {"reuse": reuse}, tmp_path / reuse)
        values = np.array([m.raw for m in folder.load().summary.ccs])
        losses[reuse] = max_utility_loss(values, 2, 8)
        first = [m.data["returns"] for m in read_log(folder.log_path, [rec.TOPIC_EPISODE])]
        assert max_utility_loss(np.array(first[:32]), 2, 8) > losses[reuse]
    # measured, seeds 0, 1, 2: best 0.899, 0.804, 0.896; last 3.886, 3.466, 2.535 (before
    # AOLS's solver slack, last had 0.920, 0.804, 1.362)
    assert losses["best"] <= losses["last"] + 0.05, losses
    assert losses["best"] < 2.0
