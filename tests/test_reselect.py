"""bench.reselect ranks a finished run's policies as training's end did: with the run's
own number of selection replays it repeats the run's choice, its utilities and its
refinement's start exactly."""

from __future__ import annotations

import pytest
from outputs_runs import copy_runs

from bench.reselect import candidates, reselect
from v2f_cli.registry.runs import list_runs


@pytest.fixture
def refined_run(tmp_path_factory, tmp_path):
    runs, ccs_id, _ = copy_runs(tmp_path_factory, tmp_path / "runs")
    ((folder, record),) = [(f, r) for f, r in list_runs(runs) if r.id == ccs_id]
    assert record.summary.refined is not None  # PPO_CCS refines by default
    return folder, record


def test_the_runs_own_replays_give_the_runs_own_choice(refined_run):
    folder, record = refined_run
    episodes = record.config["select_episodes"]
    row = reselect(folder, record, episodes, eval_episodes=10, eval_seed=0)
    assert row["reselected"] == row["selected"] == record.summary.selected
    recorded = {m.snapshot: m.utility for m in record.summary.ccs}
    recorded[record.summary.refined.snapshot] = record.summary.refined.utility
    assert row["utilities"] == pytest.approx(recorded, rel=1e-9)
    assert row["selected_env_return"] is None  # nothing evaluated it yet
    # the refinement started from the member these replays rank first among S
    assert row["refine_start"] == record.summary.refined.start
    assert row["refine_start_now"] == row["refine_start"] and row["same_refine_start"]


def test_it_chooses_among_the_members_and_the_refined_policy(refined_run):
    _, record = refined_run
    names = [p.snapshot for p in candidates(record.summary)]
    assert names == [*record.summary.ccs_snapshots, record.summary.refined.snapshot]
