"""The plan at any budget: every objective's phase gets a segment, the warm start and the
refinement yield what the phases lack, and a budget too small even for that is refused
with the smallest that works."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.config import build_config
from v2f_cli.envs.presets import get_preset
from v2f_cli.errors import UserError
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.schedule import phase_iterations, plan_segments, smallest_plan

runner = CliRunner()


def shape(segments) -> list[tuple[str, int | None, int]]:
    """A plan as (kind, objective, iterations) per segment."""
    return [(s.kind, s.objective, s.iterations) for s in segments]


def test_the_refinement_yields_first_so_each_phase_gets_a_segment():
    # 32 iterations (toy at --steps 8192 --num-steps 64 --envs 4): warm round(20.8) = 21,
    # refine round(9.6) = 10, which leaves 1 for 2 phases; the refinement gives one.
    plan = plan_segments(32, [0, 1], [1, 1], 5, refine_share=0.3, warm_share=0.65)
    assert shape(plan) == [
        ("warm", None, 21),
        ("phase", 0, 1),
        ("phase", 1, 1),
        ("refine", None, 9),
    ]
    # 16 iterations, 4 phases (ant at --steps 16384 --envs 2): warm round(10.4) = 10,
    # refine round(4.8) = 5, 1 left for 4 phases; the refinement gives 3 and keeps 2.
    plan = plan_segments(16, [3, 0, 1, 2], [1] * 4, 5, refine_share=0.3, warm_share=0.65)
    assert shape(plan) == [
        ("warm", None, 10),
        ("phase", 3, 1),
        ("phase", 0, 1),
        ("phase", 1, 1),
        ("phase", 2, 1),
        ("refine", None, 2),
    ]


def test_the_warm_start_yields_once_the_refinement_is_down_to_one():
    # 7 iterations, 4 phases: warm round(4.55) = 5, refine round(2.1) = 2, none left; the
    # refinement gives 1 (keeping 1), then the warm start gives the other 3 (keeping 2).
    plan = plan_segments(7, [0, 1, 2, 3], [1] * 4, 2, refine_share=0.3, warm_share=0.65)
    assert shape(plan) == [("warm", None, 2)] + [("phase", i, 1) for i in range(4)] + [
        ("refine", None, 1)
    ]
    # At the smallest plan, one iteration each; one fewer is no plan.
    assert smallest_plan(4, 0.65, 0.3) == 6
    plan = plan_segments(6, [0, 1, 2, 3], [1] * 4, 2, refine_share=0.3, warm_share=0.65)
    assert [s.iterations for s in plan] == [1] * 6
    with pytest.raises(ValueError, match="5 iterations, and the plan needs 6"):
        plan_segments(5, [0, 1, 2, 3], [1] * 4, 2, refine_share=0.3, warm_share=0.65)
    # Without a warm start or a refinement, the phases alone.
    assert smallest_plan(3) == 3 and smallest_plan(3, 0.5) == 4 and smallest_plan(3, 0, 0.2) == 4
    assert shape(plan_segments(2, [1, 0], [1, 1], 3)) == [("phase", 1, 1), ("phase", 0, 1)]


def test_phase_shares_never_round_a_phase_to_nothing():
    # [1, 9] of 4: 0.4 and 3.6; the first would round to 0, so it gets 1, the other 3.
    assert phase_iterations(4, [1, 9]) == [1, 3]
    # [2, 5, 5] of 4: 0.67 gets 1; 3 left for 5:5 is 1.5 each, the first remainder wins.
    assert phase_iterations(4, [2, 5, 5]) == [1, 2, 1]
    # [1, 2.6, 6.4] of 4: 0.4 gets 1; then 3 * 2.6 / 9 = 0.87 is under one too, so it gets
    # 1 and the last phase the remaining 2.
    assert phase_iterations(4, [1, 2.6, 6.4]) == [1, 1, 2]
    # Every part at least one: plain proportional rounding, as before.
    assert phase_iterations(12, [1, 1, 1, 3]) == [2, 2, 2, 6]
    assert phase_iterations(7, [1, 1, 1]) == [3, 2, 2]
    with pytest.raises(ValueError, match="cannot give 3 phases one each"):
        phase_iterations(2, [1, 1, 1])


def ant_plan(steps: int) -> list[tuple[str, int | None, int]]:
    cfg = build_config({"env": "ant", "steps": steps, "num_envs": 8, "num_steps": 512})
    preset = get_preset("ant")
    method_of("ppo-ccs").validate(cfg, preset)
    return shape(method_of("ppo-ccs").schedule(cfg, preset).segments)


def test_make_run_and_the_default_budget_keep_their_plans():
    # make run: 400000 / 4096 -> 98 iterations; warm round(63.7) = 64, refine round(29.4)
    # = 29, 5 for the 4 phases (ctrl, contact, survive, forward: 2, 1, 1, 1), 1 iteration
    # per segment.
    assert ant_plan(400_000) == [
        ("warm", None, 64),
        ("phase", 0, 1),
        ("phase", 0, 1),
        ("phase", 1, 1),
        ("phase", 2, 1),
        ("phase", 3, 1),
        ("refine", None, 29),
    ]
    # 1M: 245 iterations; warm round(159.25) = 159, refine round(73.5) = 74, 12 for the
    # phases: 3 each, 3 segments of 1.
    plan = ant_plan(1_000_000)
    assert plan[0] == ("warm", None, 159) and plan[-1] == ("refine", None, 74)
    assert plan[1:-1] == [("phase", i, 1) for i in range(4) for _ in range(3)]


@pytest.mark.parametrize(
    ("steps", "shares", "iterations", "needs", "smallest"),
    [
        # toy, batch 256: 2 phases + a warm start + a refinement = 4 iterations, 1024 steps
        ("768", {}, "3 iterations", "2 phases, a warm start and a refinement need 4", 1024),
        ("700", {}, "3 iterations", "2 phases, a warm start and a refinement need 4", 1024),
        ("256", {"warm": 0}, "1 iteration", "2 phases and a refinement need 3", 768),
        ("256", {"warm": 0, "refine": 0}, "1 iteration", "2 phases need 2", 512),
    ],
)
def test_a_budget_too_small_for_every_phase_is_refused_with_the_smallest_that_works(
    steps, shares, iterations, needs, smallest, isolated_runs_dir
):
    options = ["--envs", "4", "--num-steps", "64"]
    options += [text for name, share in shares.items() for text in (f"--{name}", str(share))]
    result = runner.invoke(app, ["train", "toy", "--steps", steps, *options])
    assert result.exit_code == 2, result.output
    assert result.stderr.strip() == (
        f"error: --steps {steps} is too small for PPO_CCS on toy at --envs 4 --num-steps 64 "
        f"({iterations}; {needs}, one each): the smallest budget that works is --steps "
        f"{smallest}"
    )
    assert not isolated_runs_dir.exists() or not any(isolated_runs_dir.iterdir())
    # The smallest budget plans a segment per phase; one batch less is refused.
    settings = {"env": "toy", "num_envs": 4, "num_steps": 64}
    settings |= {f"{name}_share": share for name, share in shares.items()}
    preset = get_preset("toy")
    ok = build_config(settings | {"steps": smallest})
    method_of("ppo-ccs").validate(ok, preset)
    segments = method_of("ppo-ccs").schedule(ok, preset).segments
    assert {s.objective for s in segments if s.kind == "phase"} == {0, 1}
    with pytest.raises(UserError, match=f"works is --steps {smallest}$"):
        method_of("ppo-ccs").validate(build_config(settings | {"steps": smallest - 256}), preset)


def test_the_smallest_budget_counts_the_phase_order_and_the_shape():
    # ant at --envs 2 --num-steps 512 (batch 1024): 4 phases + 2 shares = 6 iterations.
    preset = get_preset("ant")
    settings = {"env": "ant", "num_envs": 2, "num_steps": 512}
    method_of("ppo-ccs").validate(build_config(settings | {"steps": 6144}), preset)
    with pytest.raises(UserError, match=r"\(5 iterations; 4 phases, .*works is --steps 6144$"):
        method_of("ppo-ccs").validate(build_config(settings | {"steps": 5120}), preset)
    # Two phases named in phase_order: 4 iterations.
    two = settings | {"phase_order": ["forward", "survive"], "steps": 3072}
    with pytest.raises(UserError, match=r"2 phases, .* need 4, .*works is --steps 4096$"):
        method_of("ppo-ccs").validate(build_config(two), preset)


def test_the_label_names_the_segments_per_phase_where_they_differ_from_the_default():
    # two runs that explore different numbers of weights are different columns in compare
    preset = get_preset("toy")
    ccs = method_of("ppo-ccs")
    assert ccs.label(build_config({"env": "toy", "segments_per_phase": 2}), preset) == (
        "PPO_CCS (segments 2)"
    )
    assert ccs.label(build_config({"env": "toy", "segments_per_phase": 5}), preset) == "PPO_CCS"
