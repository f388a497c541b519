"""Segment values from replays (``value_by = "eval"``): AOLS receives what `v2f eval`
measures of the segment's policy, the training itself is untouched, and runs stay
seeded and resumable."""

from __future__ import annotations

import numpy as np
from learner_helpers import TINY, assert_seeded_and_resumes, ccs_records, log_without_timing, train

from v2f_cli.config import build_config
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn import records as rec
from v2f_cli.learn.episodes import run_episodes
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.selection import VALUE_SEED
from v2f_cli.learn.snapshots import load_snapshot
from v2f_cli.report.ccs_report import ccs_run_data, members_table

EVAL = TINY | {"value_by": "eval", "value_episodes": 3, "initial_member": False}


def test_eval_values_are_the_replays_of_each_segments_snapshot(tmp_path):
    folder, _, result = train(EVAL, tmp_path)
    assert result.status == "finished"
    records = ccs_records(folder)
    assert len(records) == 4 and all(r["measured_by"] == "eval" for r in records)
    entered = [r for r in records if r["entered"]]
    assert entered
    preset = get_preset("toy")
    scales = np.asarray(load_snapshot(folder.policies / "seg000.pt").meta["objective_scales"])
    for r in entered:
        policy = load_snapshot(folder.policies / f"{r['snapshot']}.pt")
        replay = run_episodes(preset, policy, 3, VALUE_SEED)
        mean = np.mean([e.returns for e in replay], axis=0)
        assert r["measured_raw"] == mean.tolist()  # exactly: the same policy, same seeds
        assert np.allclose(r["measured"], mean / scales)
        assert policy.meta["measured_raw"] == mean.tolist()
        assert policy.meta["measured_by"] == "eval"
    # S keeps the replayed values, and the training returns stay on record beside them
    members = {m.snapshot: m.raw for m in folder.load().summary.ccs}
    for r in entered:
        if r["snapshot"] in members:
            assert members[r["snapshot"]] == r["measured_raw"]
    assert any(r["training_raw"] != r["measured_raw"] for r in records)
    # `v2f ccs` says what measured the values it shows
    data = ccs_run_data(folder, folder.load())
    assert data["value_by"] == "eval"
    assert "of 3 deterministic replays from seed 20000" in str(members_table(data).caption)


def test_eval_values_are_the_default_and_training_values_are_the_papers(tmp_path):
    assert build_config({"env": "toy"}).value_by == "eval"
    assert TINY["value_by"] == "training"  # the mechanism tests' learner is the paper's
    folder, _, _ = train(TINY, tmp_path)
    records = ccs_records(folder)
    assert records and all(r["measured_by"] == "training" for r in records)
    assert all(r["measured_raw"] == r["training_raw"] for r in records)
    caption = str(members_table(ccs_run_data(folder, folder.load())).caption)
    assert "of the training episodes that ended in its last iteration" in caption


def test_replays_draw_on_no_random_state_of_the_training(tmp_path):
    # Under fixed W and the one actor carried over, nothing the training does depends
    # on the values S receives: the updates must be the same numbers either way.
    fixed = {"weights": "fixed", "reuse": "last"}
    a, _, _ = train(TINY | fixed, tmp_path / "a")
    b, _, _ = train(EVAL | fixed, tmp_path / "b")

    def updates(folder):
        topics = [rec.TOPIC_UPDATE, rec.TOPIC_EPISODE]
        return [x for x in log_without_timing(folder.log_path) if x[0] in topics]

    assert len(updates(a)) > 16
    assert updates(a) == updates(b)
    assert [r["measured_raw"] for r in ccs_records(a)] != [
        r["measured_raw"] for r in ccs_records(b)
    ]


def test_runs_with_eval_values_are_seeded_and_resume_exactly(tmp_path):
    # TINY's segments end after iterations 4, 8 and 12: inside one and at an end
    assert_seeded_and_resumes(EVAL, tmp_path, stops=(3, 4, 9))


def test_single_objective_ppo_replays_nothing_and_the_label_names_eval_values(
    tmp_path, monkeypatch
):
    preset = get_preset("toy")
    assert (
        method_of("ppo-ccs").label(build_config(EVAL), preset)
        == "PPO_CCS (no init) (no warm) (no refine) (segments 2)"
    )
    ppo = EVAL | {"algo": "ppo", "objective": "target1"}
    assert method_of("ppo").label(build_config(ppo), preset) == "PPO (R1)"

    def no_replays(*args, **kwargs):
        raise AssertionError("a run without a CCS replayed a segment")

    monkeypatch.setattr("v2f_cli.learn.trainer.run_episodes", no_replays)
    _, _, result = train(ppo, tmp_path)
    assert result.status == "finished"
