"""The preference refinement (``refine_share``): its plan and weight by hand, that it
trains the selected member outside S, and that runs with it stay seeded and resumable."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch
from learner_helpers import TINY, assert_seeded_and_resumes, train

from v2f_cli.config import build_config
from v2f_cli.envs.presets import get_preset
from v2f_cli.errors import UserError
from v2f_cli.learn import records as rec
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.schedule import plan_segments, refine_weight
from v2f_cli.registry.checkpoints import load_checkpoint
from v2f_cli.registry.mcap_log import read_log
from v2f_cli.registry.schema import SNAPSHOT

REFINE = TINY | {"refine_share": 0.25}  # 16 iterations: 12 for AOLS, 4 refining


def test_the_refinement_is_a_last_segment_of_its_share():
    segments = plan_segments(16, [0, 1], [1, 1], 2, refine_share=0.25)
    assert [(s.kind, s.phase, s.objective, s.iterations) for s in segments] == [
        ("phase", 0, 0, 3),
        ("phase", 0, 0, 3),
        ("phase", 1, 1, 3),
        ("phase", 1, 1, 3),
        ("refine", 2, None, 4),
    ]
    assert sum(s.iterations for s in segments) == 16
    # a tiny share still gets an iteration, and every phase keeps one: of 4 iterations,
    # 0.99 rounds to all 4, and the refinement yields the phases their 2
    assert plan_segments(16, [0, 1], [1, 1], 2, 0.01)[-1].iterations == 1
    nearly_all = plan_segments(4, [0, 1], [1, 1], 2, 0.99)
    assert [(s.kind, s.objective, s.iterations) for s in nearly_all] == [
        ("phase", 0, 1),
        ("phase", 1, 1),
        ("refine", None, 2),
    ]
    assert all(s.kind == "phase" for s in plan_segments(16, [0, 1], [1, 1], 2))


def test_the_refinement_weight_is_the_preference_on_normalised_objectives():
    # p.r = 1 * 2 * (r0 / 2) + 1 * 6 * (r1 / 6): w ~ (2, 6), scaled to sum 1
    assert np.allclose(refine_weight(np.array([1.0, 1.0]), np.array([2.0, 6.0])), [0.25, 0.75])
    # a cost weighted negatively keeps its sign; the absolute values sum to 1
    assert np.allclose(refine_weight(np.array([1.0, -1.0]), np.array([1.0, 3.0])), [0.25, -0.75])
    with pytest.raises(ValueError):
        refine_weight(np.zeros(2), np.ones(2))


def test_refine_share_is_for_ppo_ccs():
    with pytest.raises(UserError, match="refine_share"):
        build_config({"env": "toy", "algo": "ppo", "refine_share": 0.5})
    with pytest.raises(UserError, match="refine_share"):
        build_config({"env": "toy", "refine_share": 1.0})
    # 0.3 by default for PPO_CCS, unsaid in its label; PPO takes none
    assert build_config({"env": "toy"}).refine_share == 0.3
    assert build_config({"env": "toy", "algo": "ppo"}).refine_share == 0.0
    preset = get_preset("toy")
    ccs = method_of("ppo-ccs")
    label = {
        share: ccs.label(build_config({"env": "toy", "refine_share": share}), preset)
        for share in (0.3, 0.0, 0.25)
    }
    assert label == {0.3: "PPO_CCS", 0.0: "PPO_CCS (no refine)", 0.25: "PPO_CCS (refine 0.25)"}


def test_the_refinement_trains_the_selected_member_outside_the_ccs(tmp_path):
    folder, trainer, result = train(REFINE, tmp_path / "refine")
    assert result.status == "finished"
    record = folder.load()
    summary = record.summary
    assert record.label == "PPO_CCS (value training) (no warm) (refine 0.25) (segments 2)"
    refined = summary.refined
    assert refined is not None and refined.snapshot == "final"
    assert refined.steps == 4 * 128
    # it began from the member ranked best, by the same replays the summary reports
    best = max(summary.ccs, key=lambda m: m.utility)
    assert refined.start == best.snapshot
    assert refined.utility_selection is not None
    # and it is selected exactly when it scores higher on those replays
    expected = "final" if refined.utility > best.utility else best.snapshot
    assert summary.selected == expected
    assert "final" in summary.offered and "final" not in summary.ccs_snapshots
    # its weight is the preference (env: the plain sum) on the normalised objectives
    scales = np.asarray(record.objective_scales)
    assert np.allclose(refined.weight, scales / scales.sum())
    # AOLS added nothing while it ran: every CCS record comes before its first update,
    # and no IORM row is logged for it
    updates = [m.data for m in read_log(folder.log_path, [rec.TOPIC_UPDATE])]
    first_refine = next(u["step"] for u in updates if u["segment"] == 4)
    ccs_steps = [m.step for m in read_log(folder.log_path, [rec.TOPIC_CCS])]
    assert len(ccs_steps) == 4 and max(ccs_steps) < first_refine
    iorm_steps = [m.step for m in read_log(folder.log_path, [rec.TOPIC_IORM])]
    assert max(iorm_steps) < first_refine
    # the final policy trained on from the member: it differs from it
    start, _ = load_checkpoint(folder.policies / f"{best.snapshot}.pt", SNAPSHOT)
    final, _ = load_checkpoint(folder.policies / "final.pt", SNAPSHOT)
    assert start["model"].keys() == final["model"].keys()
    assert not all(torch.equal(start["model"][k], final["model"][k]) for k in start["model"])
    without, _, _ = train(TINY | {"steps": 12 * 128}, tmp_path / "without")
    assert without.load().summary.refined is None


def test_runs_with_a_refinement_are_seeded_and_resume_exactly(tmp_path):
    # stop where the refinement starts (after iteration 12) and inside it
    assert_seeded_and_resumes(REFINE, tmp_path, stops=(12, 14))


def test_explain_ccs_and_compare_name_the_refined_policy(tmp_path):
    from outputs_runs import cli_json
    from test_outputs_explain import check_truth
    from typer.testing import CliRunner

    from v2f_cli.cli import app

    runs = tmp_path / "runs"
    result = CliRunner().invoke(
        app,
        ["train", "toy", "--steps", "2048", "--envs", "4", "--num-steps", "64", "--refine", "0.25"]
        + ["--runs-dir", str(runs)],
    )
    assert result.exit_code == 0, result.output
    assert re.search(
        r"│ refined( \(selected\))? +│ final: (seg\d{3}|init)", result.output
    )  # its row
    (run,) = [p.name for p in runs.iterdir()]
    summary = json.loads((runs / run / "run.json").read_text())["summary"]
    refined = summary["refined"]
    data = cli_json("explain", run, "--runs-dir", str(runs))
    check_truth(runs, run, data)
    assert "final" in {e["policy"] for e in data["evaluations"]}
    (note,) = [n for n in data["notes"] if "preference refinement" in n]
    assert refined["start"] in note and f"{refined['steps']:,} more steps" in note
    ccs = cli_json("ccs", run, "--runs-dir", str(runs))
    assert ccs["refined"] == refined and "final" in ccs["front"]["evaluated"]
    assert "final" not in {m["snapshot"] for m in ccs["members"]}
    text = CliRunner().invoke(app, ["ccs", run, "--runs-dir", str(runs)]).output
    assert "refined policy final" in text
    table = cli_json("compare", "PPO_CCS (refine 0.25)", "--runs-dir", str(runs))
    assert table["columns"][0]["label"] == "PPO_CCS (refine 0.25)"
