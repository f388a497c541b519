"""The final bound held against measurement: the claim, the units, the verdict, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from outputs_runs import TINY, one_error_line
from typer.testing import CliRunner

from v2f_cli.ccs.aols import AOLS
from v2f_cli.cli import app
from v2f_cli.envs.presets import FrontSpec, get_preset
from v2f_cli.number_text import vector
from v2f_cli.registry.eval_cache import EvalResult
from v2f_cli.registry.runs import RunFolder
from v2f_cli.report import bound_check as bc
from v2f_cli.report.front import front_test_weights

runner = CliRunner()


def three_point_aols(epsilon: float, mid_value: tuple[float, float]) -> AOLS:
    """e1 reached (1, 0), e2 (0, 1), (0.5, 0.5) reached ``mid_value``; no caps."""
    aols = AOLS(2, epsilon=epsilon)
    aols.add_solution(np.array([1.0, 0.0]), np.array([1.0, 0.0]))
    aols.add_solution(np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    aols.add_solution(np.array([0.5, 0.5]), np.array(mid_value))
    return aols


def test_claim_on_a_hand_made_state():
    # S = {(1,0), (0,1), (0.6,0.6)}; u' = 1, 1, 0.6, all reached, so each constraint has
    # slack epsilon = 0.05: v1 <= 1.05, v2 <= 1.05, v1 + v2 <= 1.3. At w = (0.75, 0.25)
    # the LP puts v1 = 1.05, v2 = 0.25: V_US = 0.7875 + 0.0625 = 0.85; S's best is 0.75.
    aols = three_point_aols(0.05, (0.6, 0.6))
    (claim,) = bc.claims_at(aols, np.array([0.75, 0.25]))
    assert claim.best_s == pytest.approx(0.75)
    assert claim.bound == pytest.approx(0.85)
    # a cap v1 <= 1 moves the optimum to (1, 0.3): 0.75 + 0.075
    aols.set_v_max(np.array([1.0, np.inf]))
    (capped,) = bc.claims_at(aols, np.array([0.75, 0.25]))
    assert capped.bound == pytest.approx(0.825)


def test_claim_keeps_the_solvers_shortfall_as_slack():
    # (0.5, 0.5) reached only (0.3, 0.3), w.v = 0.3, where S already reaches 0.5: its
    # constraint has slack 0.2, v1 + v2 <= 1.4; with epsilon 0 the others are v <= 1.
    # At (0.5, 0.5): V_US = 0.7 (v1 + v2 = 1.4), S's best 0.5.
    aols = three_point_aols(0.0, (0.3, 0.3))
    (claim,) = bc.claims_at(aols, np.array([0.5, 0.5]))
    assert (claim.best_s, claim.bound) == pytest.approx((0.5, 0.7))


def test_claims_at_the_corners_are_aols_own_bounds():
    aols = three_point_aols(0.05, (0.6, 0.6))
    claims = bc.claims_at(aols, aols.corner_weights)
    assert [c.bound for c in claims] == pytest.approx(aols.bounds.tolist())


def test_unbounded_claim_is_infinite():
    aols = AOLS(2, epsilon=0.0)
    aols.add_solution(np.array([1.0, 0.0]), np.array([1.0, 0.0]))  # e2 never explored
    (claim,) = bc.claims_at(aols, np.array([0.5, 0.5]))
    assert claim.bound == np.inf


def test_front_weight_in_run_units_by_hand():
    # reference (-10, 0), span (20, 5), scales (2, 1), w = (0.2, 0.8):
    # a = w * scale / span = (0.02, 0.16): factor 0.18, weight (1/9, 8/9);
    # constant = -(0.2 * -10 / 20 + 0.8 * 0 / 5) = 0.1.
    units = bc.to_run_units(
        np.array([0.2, 0.8]), np.array([-10.0, 0.0]), np.array([20.0, 5.0]), np.array([2.0, 1.0])
    )
    assert units.factor == pytest.approx(0.18)
    assert units.weight == pytest.approx([1 / 9, 8 / 9])
    assert units.constant == pytest.approx(0.1)
    # raw v = (4, 2): z = (0.7, 0.4), w.z = 0.46; x = v / scale = (2, 2), 0.18 * 2 + 0.1
    v = np.array([4.0, 2.0])
    assert units.factor * float(units.weight @ (v / [2.0, 1.0])) + units.constant == (
        pytest.approx(0.46)
    )
    with pytest.raises(ValueError):
        bc.to_run_units(np.array([-0.1, 1.1]), np.zeros(2), np.ones(2), np.ones(2))


def fake_eval(run: str, policy: str, returns: list[list[float]]) -> EvalResult:
    return EvalResult.model_construct(run=run, policy=policy, returns=returns)


UNIT = FrontSpec(reference=[0.0, 0.0], span=[1.0, 1.0])


def test_measured_utility_and_its_standard_error_by_hand():
    # at w = (0.5, 0.5) the episodes give 1.0, 2.0, 3.0: mean 2, sample std 1, SE 1/sqrt 3
    result = fake_eval("r", "p", [[1.0, 1.0], [2.0, 2.0], [4.0, 2.0]])
    m = bc.measured_at(np.array([0.5, 0.5]), result, UNIT)
    assert (m.utility, m.se) == pytest.approx((2.0, 1 / np.sqrt(3)))
    with pytest.raises(ValueError):
        bc.measured_at(np.array([0.5, 0.5]), fake_eval("r", "p", [[1.0, 1.0]]), UNIT)


def test_verdict_is_false_only_beyond_two_standard_errors():
    def m(utility, se):
        return bc.Measured("r", "p", utility, se)

    assert bc.verdict(1.0, m(1.05, 0.03)) == "holds"  # 0.05 above, 2 SE = 0.06
    assert bc.verdict(1.0, m(1.05, 0.02)) == "FALSE BOUND"  # 0.05 above, 2 SE = 0.04
    assert bc.verdict(1.0, m(0.9, 0.0)) == "holds"
    assert bc.verdict(np.inf, m(1e9, 0.0)) == "holds"


def test_rows_pick_the_best_policy_and_flag_it():
    # the state of test_claim_on_a_hand_made_state, identity units: at (0.75, 0.25) the
    # claim is 0.85. Policy "hi" scores 0.9 (episodes 0.8, 1.0: SE 0.1, 2 SE 0.2: holds);
    # "sure" scores 0.88 with SE 0.005: the best by mean is "hi", and it holds.
    aols = three_point_aols(0.05, (0.6, 0.6))
    hi = fake_eval("a", "hi", [[0.8, 0.8], [1.0, 1.0]])
    sure = fake_eval("b", "sure", [[0.89, 0.85], [0.88, 0.84]])
    w = np.array([[0.75, 0.25]])
    (row,) = bc.bound_rows(aols, np.ones(2), UNIT, w, [sure, hi])
    assert (row.run, row.policy) == ("a", "hi")
    assert (row.best_s, row.claim, row.delta) == pytest.approx((0.75, 0.85, 0.10))
    assert (row.utility, row.se, row.verdict) == (pytest.approx(0.9), pytest.approx(0.1), "holds")
    (row,) = bc.bound_rows(aols, np.ones(2), UNIT, w, [sure])  # 0.8775 - 0.85 > 0.01
    assert row.verdict == "FALSE BOUND"


@pytest.fixture
def toy_with_front(tmp_path, monkeypatch):
    """The toy preset with a front block (the built-in one has none)."""
    preset = get_preset("toy").model_dump(mode="json")
    preset["front"] = {"reference": [-40.0, -40.0], "span": [40.0, 40.0]}
    (tmp_path / "presets").mkdir()
    (tmp_path / "presets" / "toy.json").write_text(json.dumps(preset))
    monkeypatch.setenv("V2F_PRESETS_PATH", str(tmp_path / "presets"))
    return FrontSpec.model_validate(preset["front"])


def test_cli_holds_a_toy_run_against_a_toy_ppo(runs, toy_with_front):
    root, ccs, ppo = runs
    result = runner.invoke(app, ["ccs", ccs, "--against", ppo, "--format", "json"])
    assert result.exit_code == 0, result.output
    check = json.loads(result.stdout)["bound_check"]
    front = toy_with_front
    ref, span = np.array(front.reference), np.array(front.span)
    weights = front_test_weights(front)
    assert [r["weight"] for r in check["rows"]] == weights.tolist()
    assert check["runs"] == [ccs, ppo]
    record = RunFolder(root / ccs).load()
    members = np.array([m.raw for m in record.summary.ccs])
    evals = {
        (run, path.name.split("-n10-s0")[0]): np.array(json.loads(path.read_text())["returns"])
        for run in (ccs, ppo)
        for path in (root / run / "eval").glob("*-n10-s0.json")
    }
    for w, row in zip(weights, check["rows"], strict=True):
        # S's best: the members' raw values as the run measured them, on z
        assert row["best_s"] == pytest.approx(float(np.max(((members - ref) / span) @ w)))
        assert row["claim"] >= row["best_s"] - 1e-9
        means = {k: float(np.mean(((r - ref) / span) @ w)) for k, r in evals.items()}
        best = max(means, key=means.__getitem__)
        assert row["utility"] == pytest.approx(means[best])
        assert means[(row["run"], row["policy"])] == pytest.approx(means[best])
        above = row["utility"] - row["claim"] > 2 * row["se"]
        assert row["verdict"] == ("FALSE BOUND" if above else "holds")
    table = runner.invoke(app, ["ccs", ccs, "--against", ppo])
    assert table.exit_code == 0, table.output
    cells = [ln.split("│")[1:-1] for ln in table.output.splitlines() if ln.startswith("│")]
    rows = [c for c in cells if c and c[-1].strip() in ("holds", "FALSE BOUND")]
    assert len(rows) == len(weights)
    for w, line, row in zip(weights, rows, check["rows"], strict=True):
        assert line[0].strip() == vector(w, 2) and line[-1].strip() == row["verdict"]
        assert line[4].strip() == f"{row['run']}, {row['policy']}"


def assert_final_bound_is_the_records(folder: RunFolder) -> None:
    record = folder.load()
    aols = bc.final_aols(folder, record)
    summary, final = record.summary, record.summary.final_bound
    assert final is not None and aols.region is None
    assert sorted(m.label["snapshot"] for m in aols.members) == sorted(summary.ccs_snapshots)
    assert np.allclose(aols.corner_weights, final.corner_weights)
    assert aols.summary().improvements == pytest.approx(final.improvements)
    assert aols.delta_max == pytest.approx(summary.delta_max)


def test_final_aols_is_the_bound_the_run_reported(runs, tmp_path):
    root, ccs, _ = runs
    assert_final_bound_is_the_records(RunFolder(root / ccs))  # a refinement ended it
    # without a refinement the checkpoint precedes the finish, and the warm start's
    # part-way policies still wait in it to be offered to S
    trained = runner.invoke(
        app, ["train", "toy", "--steps", "2048", "--refine", "0", *TINY, "--runs-dir", str(root)]
    )
    assert trained.exit_code == 0, trained.output
    (new,) = [p for p in root.iterdir() if p.name not in (ccs, runs[2])]
    from v2f_cli.learn.trainer_state import load_trainer_checkpoint

    _, state = load_trainer_checkpoint(RunFolder(new).last_checkpoint)
    assert state.waiting
    assert_final_bound_is_the_records(RunFolder(new))


def test_cli_refuses_a_run_of_another_env(runs, toy_with_front):
    root, ccs, _ = runs
    trained = runner.invoke(
        app,
        ["train", "toy3", "--algo", "ppo", "--steps", "512", *TINY, "--runs-dir", str(root)],
    )
    assert trained.exit_code == 0, trained.output
    (other,) = [p.name for p in root.iterdir() if "toy3" in p.name]
    line = one_error_line(runner.invoke(app, ["ccs", ccs, "--against", other]))
    assert "toy3" in line and "same task" in line


def test_cli_refuses_a_preset_without_a_front_block(runs):
    _, ccs, ppo = runs
    line = one_error_line(runner.invoke(app, ["ccs", ccs, "--against", ppo]))
    assert "front block" in line


def test_cli_refuses_too_few_episodes_for_a_standard_error(runs, toy_with_front):
    _, ccs, ppo = runs
    line = one_error_line(runner.invoke(app, ["ccs", ccs, "--against", ppo, "--episodes", "1"]))
    assert "--episodes 2" in line


def test_compare_shows_each_ppo_ccs_columns_bound_check_against_the_table(runs, toy_with_front):
    root, ccs, ppo = runs
    checked = runner.invoke(app, ["ccs", ccs, "--against", ppo, "--format", "json"])
    assert checked.exit_code == 0, checked.output
    rows = json.loads(checked.stdout)["bound_check"]["rows"]
    compared = runner.invoke(app, ["compare", ccs, ppo, "--format", "json"])
    assert compared.exit_code == 0, compared.output
    columns = {c["runs"][0]["run"]: c for c in json.loads(compared.stdout)["columns"]}
    # the same claims against the same policies (both runs' offered ones) as --against
    bound = columns[ccs]["bound"]
    assert bound["checked"] == len(rows) == len(front_test_weights(toy_with_front))
    assert bound["false"] == sum(r["verdict"] == "FALSE BOUND" for r in rows)
    excess = [r["utility"] - r["claim"] for r in rows if r["claim"] is not None]
    assert bound["worst_excess"] == pytest.approx(max(excess))
    assert columns[ppo]["bound"] is None  # PPO claims no bound
    table = runner.invoke(app, ["compare", ccs, ppo])
    assert table.exit_code == 0, table.output
    (line,) = [ln for ln in table.output.splitlines() if ln.startswith("│ bound false at")]
    assert f"{bound['false']} of {bound['checked']}" in line and line.count(" - ") >= 1
    csv_text = runner.invoke(app, ["compare", ccs, ppo, "--format", "csv"]).stdout
    assert f"bound false at (test weights),{columns[ccs]['label']},{bound['false']}" in csv_text


def test_compare_without_a_front_block_checks_no_bound(runs):
    _, ccs, ppo = runs
    compared = runner.invoke(app, ["compare", ccs, ppo, "--format", "json"])
    assert compared.exit_code == 0, compared.output
    assert all(c["bound"] is None for c in json.loads(compared.stdout)["columns"])
    lines = runner.invoke(app, ["compare", ccs, ppo]).output.splitlines()
    assert not [ln for ln in lines if ln.startswith("│ bound false at")]
