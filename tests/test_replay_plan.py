"""At its defaults a PPO_CCS run's replays cost at most a quarter of its budget: the
counts are lowered (then the selection, then the values go to training returns) until
their worst case fits; counts the user gave are kept; a big budget is left alone."""

from __future__ import annotations

import pytest

from v2f_cli.config import build_config
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.replay_plan import (
    MAX_REPLAY_SHARE,
    fit_replays,
    replay_load,
    replay_plan_text,
)
from v2f_cli.learn.schedule import warm_member_points
from v2f_cli.learn.session import start_run

#: Ant's episodes end at 1000 steps.
ANT_LIMIT = 1000


def plan(settings: dict):
    cfg = build_config({"env": "ant"} | settings)
    return cfg, method_of(cfg.algo).schedule(cfg, get_preset("ant")).segments


def test_the_load_counts_every_valued_policy_and_the_refined_one():
    cfg, segments = plan({"steps": 1_000_000})
    warm = segments[0]
    phase_ends = sum(s.kind == "phase" for s in segments)
    part_way = len(warm_member_points(warm.iterations, cfg.warm_members))
    assert part_way == 3 and phase_ends > 0
    # the untrained policy, the warm start's end, each phase segment's, the part-way three
    load = replay_load(cfg, segments)
    assert load.valued == 1 + 1 + phase_ends + 3
    assert load.ranked == load.valued + 1  # and the refined policy
    # 5 replays per valued policy, 10 per ranked one, 1000 steps each at most
    assert load.worst_steps(cfg, ANT_LIMIT) == (5 * load.valued + 10 * load.ranked) * 1000


def test_a_budget_that_affords_the_defaults_keeps_them():
    cfg, segments = plan({"steps": 4_000_000})
    assert replay_load(cfg, segments).worst_steps(cfg, ANT_LIMIT) <= 0.25 * 4_000_000
    assert fit_replays(cfg, segments, ANT_LIMIT) is cfg


@pytest.mark.parametrize("steps", [400_000, 200_000, 100_000, 40_000, 24_576])
def test_at_the_defaults_the_worst_case_fits_a_quarter_of_any_budget(steps):
    cfg, segments = plan({"steps": steps})
    fitted = fit_replays(cfg, segments, ANT_LIMIT)
    budget = fitted.iterations * fitted.batch_size
    worst = replay_load(fitted, segments).worst_steps(fitted, ANT_LIMIT)
    assert worst <= MAX_REPLAY_SHARE * budget
    # and it gave up no more than it had to: one replay more per valued policy, were
    # there any, would not fit
    if fitted.value_by == "eval" and fitted.select_by == "training":
        more = fitted.model_copy(update={"value_episodes": fitted.value_episodes + 1})
        assert replay_load(more, segments).worst_steps(more, ANT_LIMIT) > 0.25 * budget or (
            fitted.value_episodes == 5
        )


def test_the_counts_are_lowered_in_proportion_before_anything_is_dropped():
    # 400k on Ant (98 iterations of 4096): 1 + 1 + 5 + 3 = 10 valued, 11 ranked:
    # (5 x 10 + 10 x 11) x 1000 = 160,000 steps against 100,352 allowed (a quarter of
    # 401,408): x 0.627 -> 3 and 6 replays, (30 + 66) x 1000 = 96,000
    cfg, segments = plan({"steps": 400_000})
    load = replay_load(cfg, segments)
    assert (load.valued, load.ranked) == (10, 11)
    fitted = fit_replays(cfg, segments, ANT_LIMIT)
    assert (fitted.value_episodes, fitted.select_episodes) == (3, 6)
    assert (fitted.value_by, fitted.select_by) == ("eval", "eval")
    assert fitted.initial_member and fitted.warm_members == 3


def test_a_tiny_budget_measures_by_training_returns_and_replays_nothing():
    cfg, segments = plan({"steps": 1536, "num_envs": 2, "num_steps": 128, "obs": "pixels"})
    fitted = fit_replays(cfg, segments, ANT_LIMIT)
    assert (fitted.value_by, fitted.select_by) == ("training", "training")
    # the untrained and part-way members need replayed values: left out with them
    assert not fitted.initial_member and fitted.warm_members == 0
    assert replay_load(fitted, segments).worst_steps(fitted, ANT_LIMIT) == 0
    assert replay_plan_text(fitted, segments, ANT_LIMIT).startswith("replays: none")


def test_counts_the_user_gave_are_kept_whatever_they_cost():
    cfg, segments = plan({"steps": 40_000, "value_episodes": 5, "select_episodes": 10})
    fitted = fit_replays(cfg, segments, ANT_LIMIT)
    assert (fitted.value_episodes, fitted.select_episodes) == (5, 10)
    # the user asked for the untrained member, which only replays measure: kept too
    cfg, segments = plan({"steps": 40_000, "initial_member": True})
    fitted = fit_replays(cfg, segments, ANT_LIMIT)
    assert fitted.value_by == "eval" and fitted.initial_member


def test_a_task_without_a_time_limit_keeps_its_counts():
    cfg = build_config({"env": "toy", "steps": 2048, "num_envs": 4, "num_steps": 32})
    segments = method_of(cfg.algo).schedule(cfg, get_preset("toy")).segments
    assert fit_replays(cfg, segments, None) is cfg


def test_a_run_records_the_fitted_counts_and_says_them(tmp_path):
    cfg = build_config({"env": "ant", "steps": 40_000, "num_envs": 2, "num_steps": 512})
    folder, trainer = start_run(cfg, tmp_path)
    recorded = folder.load().config
    assert recorded["value_episodes"] == trainer.cfg.value_episodes
    assert recorded["select_by"] == trainer.cfg.select_by == "training"
    text = replay_plan_text(trainer.cfg, trainer.segments, ANT_LIMIT)
    assert text.startswith(f"replays: {trainer.cfg.value_episodes} per valued policy")
    worst = replay_load(trainer.cfg, trainer.segments).worst_steps(trainer.cfg, ANT_LIMIT)
    assert f"at most {worst:,} env steps" in text
    trainer.close()
