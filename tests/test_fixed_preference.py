"""PPO at a fixed preference: `v2f train ENV --algo ppo --objective 0.5,0.5` trains on
weights over the objectives normalised as the front figures are (the preset's front
block), is labelled by them, and refuses bad weights in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.config import build_config
from v2f_cli.envs.preference import objective_preference
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn.gae import scalarize
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.records import TOPIC_UPDATE
from v2f_cli.learn.schedule import Segment, refine_weight
from v2f_cli.registry.mcap_log import read_log
from v2f_cli.registry.runs import open_run

runner = CliRunner()

#: The toy task with a front block of our choosing: objective 1 normalised by a span
#: of 4, objective 2 by 10 (the references drop out of training).
SPANS = [4.0, 10.0]
REFERENCE = [-30.0, -20.0]
SEG = Segment("phase", 0, 0, 5)


@pytest.fixture
def toyfront(tmp_path, monkeypatch) -> str:
    """A preset file ``toyfront``: the toy task plus a front block, on V2F_PRESETS_PATH."""
    folder = tmp_path / "presets"
    folder.mkdir()
    data = get_preset("toy").model_dump() | {
        "name": "toyfront",
        "front": {"reference": REFERENCE, "span": SPANS},
    }
    (folder / "toyfront.json").write_text(json.dumps(data))
    monkeypatch.setenv("V2F_PRESETS_PATH", str(folder))
    return "toyfront"


def test_env_reward_and_an_objective_are_raw_preferences_as_for_prefer():
    preset = get_preset("toy")
    assert objective_preference(preset, "env").tolist() == [1.0, 1.0]
    assert objective_preference(preset, "target2").tolist() == [0.0, 1.0]


def test_training_weight_is_the_hand_computed_one(toyfront):
    """w = (0.5, 0.5) on spans (4, 10): raw preference p = (0.125, 0.05). With objective
    scales s = (2, 8), training sees r_i / s_i and its weight is p * s = (0.25, 0.4),
    over its sum 0.65: (5/13, 8/13)."""
    preset = get_preset(toyfront)
    cfg = build_config({"env": toyfront, "algo": "ppo", "objective": "0.5,0.5"})
    method = method_of("ppo")
    method.validate(cfg, preset)
    schedule = method.schedule(cfg, preset)
    np.testing.assert_allclose(objective_preference(preset, "0.5,0.5"), [0.125, 0.05])
    weight = schedule.start_segment(SEG, np.array([2.0, 8.0]))
    np.testing.assert_allclose(weight, [5 / 13, 8 / 13])
    assert method.label(cfg, preset) == "PPO (w 0.5,0.5)"
    assert schedule.describe(SEG) == "w 0.5,0.5"


def test_scalarised_advantage_is_the_weighted_normalised_sum(toyfront):
    """Whatever the scales, the advantage PPO follows, t . (A / s), is
    sum_i w_i A_i / span_i times one positive factor (1 / sum_i p_i s_i)."""
    preset = get_preset(toyfront)
    w = np.array([0.3, 0.7])
    rng = np.random.default_rng(0)
    raw = rng.normal(size=(50, 2)) * np.array([5.0, 40.0])  # raw-unit advantages
    by_hand = raw @ (w / np.array(SPANS))  # sum_i w_i A_i / span_i
    for scales in (np.array([2.0, 8.0]), np.array([0.1, 30.0])):
        t = refine_weight(objective_preference(preset, "0.3,0.7"), scales)
        trained = scalarize(torch.from_numpy(raw / scales), torch.from_numpy(t)).numpy()
        factor = 1 / float(np.sum(w / np.array(SPANS) * scales))
        assert factor > 0
        np.testing.assert_allclose(trained, factor * by_hand)


def test_the_reference_does_not_change_the_training_weight(toyfront):
    """The reference shifts w.z by a constant per episode: only the spans matter."""
    preset = get_preset(toyfront)
    assert preset.front is not None
    moved = preset.model_copy(
        update={"front": preset.front.model_copy(update={"reference": [0.0, 0.0]})}
    )
    same = objective_preference(moved, "1,3").tolist()
    assert same == objective_preference(preset, "1,3").tolist() == [0.25, 0.3]


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        ("0.5,0.2,0.3", "--objective needs 2 weights for toyfront (target1, target2), got 3"),
        ("1", "--objective needs 2 weights for toyfront"),
        ("0.5,-0.1", "--objective weights must not be negative"),
        ("0,0", "--objective weights are all zero"),
        ("0.5,abc", "--objective '0.5,abc' is not a list of numbers"),
        ("0.5,", "is not a list of numbers"),
        ("nan,1", "--objective weights must be finite numbers"),
        ("1,inf", "--objective weights must be finite numbers"),
    ],
)
def test_bad_weights_are_one_line_and_exit_2(weights, message, toyfront, isolated_runs_dir):
    result = runner.invoke(app, ["train", toyfront, "--algo", "ppo", "--objective", weights])
    assert result.exit_code == 2, result.output
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not isolated_runs_dir.exists() or not any(isolated_runs_dir.iterdir())


def test_a_preset_without_a_front_block_refuses_weights(isolated_runs_dir):
    """The toy tasks have no front block, so no spans to normalise weights by."""
    result = runner.invoke(app, ["train", "toy", "--algo", "ppo", "--objective", "0.5,0.5"])
    assert result.exit_code == 2, result.output
    assert "toy has none: name an objective or 'env'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not isolated_runs_dir.exists() or not any(isolated_runs_dir.iterdir())


def test_a_weighted_run_trains_under_them_and_is_labelled_by_them(toyfront, isolated_runs_dir):
    tiny = ["--steps", "1024", "--envs", "4", "--num-steps", "64"]
    for objective in ("0.25,0.75", "env"):
        args = ["train", toyfront, "--algo", "ppo", "--objective", objective, *tiny]
        result = runner.invoke(app, args)
        assert result.exit_code == 0, result.output
    records = {
        r.label: (folder, r)
        for folder in (open_run(p.name, isolated_runs_dir) for p in isolated_runs_dir.iterdir())
        for r in [folder.load()]
    }
    assert set(records) == {"PPO (w 0.25,0.75)", "PPO (env reward)"}
    folder, record = records["PPO (w 0.25,0.75)"]
    assert record.status == "finished"
    expected = refine_weight(np.array([0.25, 0.75]) / SPANS, np.array(record.objective_scales))
    updates = [m.data for m in read_log(folder.log_path, [TOPIC_UPDATE])]
    assert updates
    for u in updates:
        np.testing.assert_allclose(u["weight"], expected, rtol=1e-6)
    # compare gives the weighted run a column of its own
    result = runner.invoke(app, ["compare", "--env", toyfront, "--format", "json"])
    assert result.exit_code == 0, result.output
    columns = [c["label"] for c in json.loads(result.stdout)["columns"]]
    assert sorted(columns) == ["PPO (env reward)", "PPO (w 0.25,0.75)"]
