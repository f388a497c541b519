"""No figure a user reads prints as a negative zero: the formatting helpers, and the
tables and sentences that use them, fed values that round to zero from below."""

from __future__ import annotations

import re
from types import SimpleNamespace

import pytest
from rich.console import Console

from v2f_cli.envs.behaviour import EpisodeMotion
from v2f_cli.envs.presets import get_preset
from v2f_cli.explain.behaviour import summarize_behaviour
from v2f_cli.explain.templates import plan_sentence
from v2f_cli.number_text import fixed, general, signed, vector

#: "-0", "-0.00", "-0e+00": a minus sign before a number that reads as zero.
NEGATIVE_ZERO = re.compile(r"-0(?:\.0*)?(?:e[+-]?0+)?(?![0-9.a-zA-Z])")
TINY_NEGATIVES = [-0.0, -1e-9, -0.001, -0.0049, -4e-7]


def rendered(table) -> str:
    console = Console(record=True, width=200)
    console.print(table)
    return console.export_text()


def test_the_pattern_finds_negative_zeros_and_nothing_else():
    """The check below can fail: what Python prints for these is caught."""
    for x in TINY_NEGATIVES:
        assert NEGATIVE_ZERO.search(f"({x:.2f} m/s)") and NEGATIVE_ZERO.search(f"{-0.0:g}")
    for text in ("-0.01", "-0.5", "-1e-09", "0.00", "run 20261214-0ade", "-10.24", "x-0a"):
        assert not NEGATIVE_ZERO.search(text), text


@pytest.mark.parametrize("x", TINY_NEGATIVES)
@pytest.mark.parametrize("decimals", [0, 1, 2, 4])
def test_fixed_never_reads_negative_zero(x, decimals):
    if abs(x) < 0.5 * 10**-decimals:  # rounds to zero: reads as zero
        assert fixed(x, decimals) == f"{0:.{decimals}f}"
        assert signed(x, decimals) == f"{0:.{decimals}f}"  # a change of zero has no sign
    else:  # -0.001 at 4 decimals is -0.0010: a negative number, kept
        assert fixed(x, decimals) == signed(x, decimals) == f"{x:.{decimals}f}"
        assert fixed(x, decimals).startswith("-")
    assert not NEGATIVE_ZERO.search(fixed(x, decimals))


def test_fixed_keeps_what_is_not_zero():
    assert fixed(-0.006) == "-0.01" and fixed(1e-9, 9) == "0.000000001"
    assert fixed(-1e-9, 9) == "-0.000000001"  # at enough decimals it is a negative number
    assert fixed(2.345, 1) == "2.3" and fixed(-3.0, 0) == "-3"
    assert signed(0.004, 2) == "0.00" and signed(0.006) == "+0.01" and signed(-0.42) == "-0.42"
    assert fixed(float("inf")) == "inf" and fixed(float("-inf")) == "-inf"


@pytest.mark.parametrize("digits", [1, 4, 6])
def test_general_never_reads_negative_zero(digits):
    assert general(-0.0, digits) == "0" and general(0.0, digits) == "0"
    assert general(-1e-9, digits) == "-1e-09"  # a tiny number, not a zero: kept
    assert general(-0.01172, digits) == f"{-0.01172:.{digits}g}"


def test_vector_formats_each_entry():
    assert vector([-0.0, 1.0, -0.0004], 3) == "[0.000, 1.000, 0.000]"
    assert vector([]) == "[]"


def test_a_standing_robot_reads_zero_speed():
    """The issue's robot: -0.0004 m/s and 0.06 m backward over 1000 steps."""
    spec = get_preset("ant").behaviour
    summary = summarize_behaviour(
        [1000], [False], [EpisodeMotion(displacement=-0.06, speed=-0.0004)], 1000
    )
    assert plan_sentence("init", spec, summary) == (
        "I plan to stand in place (0.00 m/s, 0.06 m backward over 1000 steps) by carrying out "
        "policy init."
    )


def test_tables_print_no_negative_zero():
    from v2f_cli.commands.sweep import trials_table
    from v2f_cli.report.corner_table import corner_weights_table
    from v2f_cli.report.eval_table import pm
    from v2f_cli.report.explain_run import candidates_table

    assert pm(-0.001, 0.0) == "0.00 ± 0.00"
    corners = corner_weights_table("c", ["R1", "R2"], [[-0.0, 1.0]], {"v": ["x"]})
    explanation = {
        "objectives": [{"short": "R1"}, {"short": "R2"}],
        "chosen": {"id": "seg001", "values": [-0.001, 3.0], "utility": -0.0004},
        "alternatives": [
            {
                "id": "init",
                "values": [-0.002, 2.0],
                "deltas": [-0.001, -1.0],
                "utility": -0.003,
                "objective_name": "R1",
            }
        ],
    }
    candidates = candidates_table({"explanation": explanation, "episodes": 2, "seed": 0})
    trial = SimpleNamespace(key="t0", label="PPO", seed=0, status="finished", run="r")
    view = SimpleNamespace(record=trial, steps=512, sps=100, env_return=-0.04)
    trials = trials_table([view], "sweep")
    assert " 0.0 │" in rendered(trials)
    for table in (corners, candidates, trials):
        text = rendered(table)
        assert not NEGATIVE_ZERO.search(text), text
    assert "0.00 (0.00)" in rendered(candidates)  # the value and its change, both zero
