"""`v2f explain RUN`: every number is a cached evaluation, every verb matches its sign."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from outputs_runs import cli_json, one_error_line
from typer.testing import CliRunner

from v2f_cli.cli import app

runner = CliRunner()
MOVE = re.compile(r"(R\d) to (-?\d+\.\d+) \(([+-]\d+\.\d+)\)")


def explain_json(*args):
    return cli_json("explain", *args)


def check_truth(root, run, data):
    """The invariants of an explanation, against the eval cache and run.json."""
    record = json.loads((root / run / "run.json").read_text())
    summary = record["summary"]
    exp = data["explanation"]
    pref = np.asarray(summary["preference"])
    assert exp["preference"] == summary["preference"]
    assert exp["chosen"]["id"] == summary["selected"]
    cached = {}
    for e in data["evaluations"]:
        blob = json.loads(Path(e["cache_file"]).read_text())
        assert blob["policy"] == e["policy"] and blob["episodes"] == data["episodes"]
        assert blob["seed"] == data["seed"] and blob["mean"] == e["mean"]
        cached[e["policy"]] = blob["mean"]
    members = [m["snapshot"] for m in summary["ccs"]]
    assert set(members) <= set(cached) and summary["selected"] in cached
    assert exp["candidates"] == len(cached)
    chosen = np.asarray(cached[exp["chosen"]["id"]])
    assert exp["chosen"]["values"] == cached[exp["chosen"]["id"]]
    assert exp["chosen"]["utility"] == pytest.approx(float(pref @ chosen))
    shorts = [o["short"] for o in exp["objectives"]]
    for alt in exp["alternatives"]:
        assert alt["values"] == cached[alt["id"]]  # a real, evaluated snapshot
        assert (root / run / "policies" / f"{alt['id']}.pt").is_file()
        np.testing.assert_allclose(alt["deltas"], np.asarray(alt["values"]) - chosen)
        assert alt["utility"] == pytest.approx(float(pref @ np.asarray(alt["values"])))
        sentence = alt["sentence"]
        assert MOVE.search(sentence), sentence  # it names the gain it was found for
        improve, _, worsen = sentence.partition("However, this would worsen")
        for part, sign in ((improve, 1), (worsen, -1)):
            for short, value, delta in MOVE.findall(part.split(" I decided")[0]):
                j = shorts.index(short)
                assert np.sign(alt["deltas"][j]) == sign, sentence
                assert float(delta) == pytest.approx(alt["deltas"][j], abs=0.006)
                assert float(value) == pytest.approx(alt["values"][j], abs=0.006)
        if "I decided not to do that" in sentence:
            assert alt["utility"] < exp["chosen"]["utility"]
        if "better choice" in sentence:
            assert alt["utility"] > exp["chosen"]["utility"]
        assert alt["id"] in data["replay"]
    assert exp["sentences"][0].startswith("I aim to")


def test_explanation_is_true(runs):
    root, ccs, _ = runs
    data = explain_json(ccs, "--episodes", "2")
    check_truth(root, ccs, data)
    assert set(data["explanation"]["parameters"]["defaulted"]) == {
        "delta_v",
        "max_v",
        "max_count",
    }
    assert all(not e["cached"] for e in data["evaluations"])
    again = explain_json(ccs, "--episodes", "2")
    assert all(e["cached"] for e in again["evaluations"])
    assert again["explanation"] == data["explanation"]


def test_many_alternatives_stay_true(runs):
    root, ccs, _ = runs
    data = explain_json(ccs, "--delta-v", "0.01", "--max-count", "3", "--max-v", "100,100")
    check_truth(root, ccs, data)
    assert len(data["explanation"]["alternatives"]) >= 2
    params = data["explanation"]["parameters"]
    assert params["delta_v"] == [0.01, 0.01] and params["max_count"] == [3, 3]
    assert params["defaulted"] == []


def test_replayed_alternative_has_the_same_numbers(runs):
    _, ccs, _ = runs
    data = explain_json(ccs, "--delta-v", "0.01", "--max-count", "3", "--episodes", "2")
    for alt in data["explanation"]["alternatives"]:
        result = runner.invoke(
            app, ["eval", ccs, "--policy", alt["id"], "--episodes", "2", "--format", "json"]
        )
        assert json.loads(result.stdout)["results"][0]["mean"] == alt["values"]


def test_text_output_shows_parameters_and_sentences(runs):
    _, ccs, _ = runs
    result = runner.invoke(app, ["explain", ccs, "--episodes", "1"])
    assert result.exit_code == 0, result.output
    for word in ("--delta-v", "--max-v", "--max-count", "default", "I aim to", "chosen"):
        assert word in result.stdout


def test_ppo_run_explains_the_final_policy_alone(runs):
    root, _, ppo = runs
    data = explain_json(ppo, "--episodes", "1")
    assert data["explanation"]["chosen"]["id"] == "final"
    assert data["explanation"]["alternatives"] == []
    assert "no CCS" in data["notes"][0]
    assert "No other policy was evaluated" in data["explanation"]["sentences"][1]


def test_bad_input(runs):
    _, ccs, _ = runs
    assert "no run 'missing'" in one_error_line(runner.invoke(app, ["explain", "missing"]))
    line = one_error_line(runner.invoke(app, ["explain", ccs, "--delta-v", "1,2,3"]))
    assert "one value per objective" in line
    line = one_error_line(runner.invoke(app, ["explain", ccs, "--max-count", "x"]))
    assert "whole numbers" in line
    line = one_error_line(runner.invoke(app, ["explain", ccs, "--delta-v", "0"]))
    assert "delta_v must be > 0" in line


@pytest.mark.parametrize(
    ("selected_by", "value_by", "said", "reason"),
    [
        (
            "eval",
            "training",
            "by deterministic replays of 10 other episodes (from seed 10000)",
            "rank them differently",
        ),
        (
            "training",
            "training",
            "by the returns its stochastic policy measured during training",
            "with deterministic actions",
        ),
        (
            "training",
            "eval",
            "by the values S holds (select_by = training), which are replays on other "
            "episodes (value_by = eval, from seed 20000)",
            "rank them differently",
        ),
    ],
)
def test_a_better_alternative_note_says_how_the_run_selected(
    runs, selected_by, value_by, said, reason
):
    root, ccs, _ = runs
    first = explain_json(ccs, "--episodes", "2")
    means = {e["policy"]: e["mean"] for e in first["evaluations"]}
    worst = min(means, key=lambda p: sum(means[p]))  # toy: the preference is the plain sum
    path = root / ccs / "run.json"
    record = json.loads(path.read_text())
    record["summary"] |= {"selected": worst, "selected_by": selected_by}
    record["config"]["value_by"] = value_by
    path.write_text(json.dumps(record))
    data = explain_json(ccs, "--episodes", "2")
    (note,) = [n for n in data["notes"] if "scores higher" in n or "score higher" in n]
    assert note.startswith(f"The run selected {worst} {said}")
    assert reason in note
    if selected_by == "eval":
        assert "training" not in note
    if value_by == "training":
        assert "held-out" not in note and "value_by" not in note


def test_no_alternative_names_the_count_cap_on_a_real_run(runs):
    """The issue's case: --max-count 0 used to be blamed on the step."""
    _, ccs, _ = runs
    data = explain_json(ccs, "--episodes", "2", "--delta-v", "0.000001", "--max-count", "0")
    exp = data["explanation"]
    assert exp["alternatives"] == []
    missing = exp["no_alternative"]
    if missing["improving"] == 0:
        pytest.skip("no toy member improves on the selected one at all")
    assert "max_count" in missing["causes"].values()
    assert "--max-count is 0" in exp["sentences"][1]
    assert "None of the" not in exp["sentences"][1]


def test_the_plan_is_measured_and_each_evaluation_carries_its_behaviour(runs):
    _, ccs, _ = runs
    data = explain_json(ccs, "--episodes", "2")
    for e in data["evaluations"]:
        b = e["behaviour"]
        assert b["episodes"] == 2 and b["length_mean"] == 8  # the toy task's horizon
        assert b["speed"] is None  # the toy task measures no motion
    chosen = data["explanation"]["chosen"]["id"]
    assert (
        f"I plan to carry out policy {chosen} (episodes of 8 steps)."
        in (data["explanation"]["sentences"][0])
    )
    blob = cli_json("eval", ccs, "--episodes", "2")["results"][0]
    # the toy task ends by termination at its horizon: recorded, but not an early end
    assert blob["terminated"] == [True, True] and blob["time_limit"] is None
    assert blob["motion"] is None and blob["behaviour"]["terminated"] == 0
