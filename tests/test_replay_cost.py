"""The replays that steer training are part of its cost: counted by purpose as they
complete, kept in the checkpoint, so a resumed run counts as the whole one; and a stop
in any of them drops it at once, the resumed run then training and counting exactly as
the uninterrupted one (the initial member's, before the first checkpoint, starts over)."""

from __future__ import annotations

import signal

import pytest
from learner_helpers import TINY, log_without_timing, train
from rich.console import Console

from v2f_cli.commands.train import summary_table
from v2f_cli.config import build_config
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn import replays, trainer
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.schedule import warm_member_points
from v2f_cli.learn.selection import SELECTION_SEED, VALUE_SEED
from v2f_cli.learn.session import StopFlag, reopen_run, run_training, start_run
from v2f_cli.learn.trainer_state import load_trainer_checkpoint

#: Every kind of replay, each count different, so a purpose counted as another shows.
COSTED = TINY | {
    "value_by": "eval",
    "value_episodes": 3,
    "select_episodes": 2,
    "initial_member": True,
    "warm_share": 0.5,
    "warm_members": 2,
    "refine_share": 0.25,
    "checkpoint_every": 4,  # a stop in the replays checkpoints off the period
}
#: The toy task's episodes end after its horizon, replays' too.
LENGTH = get_preset("toy").kwargs["horizon"]


def expected_counts(summary) -> dict[str, dict[str, int]]:
    """The replays COSTED's run plays, worked out from its settings and plan."""
    cfg, preset = build_config(COSTED), get_preset("toy")
    segments = method_of(cfg.algo).schedule(cfg, preset).segments
    ends = sum(1 for s in segments if s.kind != "refine")  # each valued by replays
    part_way = len(warm_member_points(segments[0].iterations, cfg.warm_members))
    # S ranked as the refinement begins (it does not change after), then the refined policy
    ranked = len(summary.ccs) + 1
    episodes = {
        "values": ends * cfg.value_episodes,
        "initial": cfg.value_episodes,
        "warm": part_way * cfg.value_episodes,
        "selection": ranked * cfg.select_episodes,
    }
    assert ends >= 3 and part_way == 2 and ranked >= 3  # every purpose is there to count
    return {k: {"episodes": n, "steps": n * LENGTH} for k, n in episodes.items()}


def test_the_replays_are_counted_by_purpose_and_a_resume_counts_the_same(tmp_path):
    whole, _, _ = train(COSTED, tmp_path / "whole")
    record = whole.load()
    counts = record.totals.replays.model_dump()
    assert counts == expected_counts(record.summary)
    assert record.totals.replay_steps == sum(c["steps"] for c in counts.values())
    assert record.totals.replay_episodes == sum(c["episodes"] for c in counts.values())
    cut, _, result = train(COSTED, tmp_path / "cut", stop_after=10)
    assert result.status == "interrupted"
    _, state = load_trainer_checkpoint(cut.last_checkpoint)
    assert 0 < state.replays.values.steps < counts["values"]["steps"]  # counted so far
    assert cut.load().totals.replays == state.replays
    run_training(cut, reopen_run(cut), None, StopFlag(), resumed=True)
    assert cut.load().totals == record.totals.model_copy(
        update={"checkpoint_at": cut.load().totals.checkpoint_at}
    )


def test_a_ppo_run_replays_nothing(tmp_path):
    folder, _, _ = train(TINY | {"algo": "ppo", "objective": "target1"}, tmp_path)
    totals = folder.load().totals
    assert totals.replay_steps == totals.replay_episodes == 0 and totals.steps == 2048


def test_the_summary_says_what_the_replays_cost_beside_the_training_steps(tmp_path):
    folder, _, _ = train(COSTED, tmp_path)
    record = folder.load()
    console = Console(record=True, width=400)
    console.print(summary_table(record, folder.path))
    (row,) = [line for line in console.export_text().splitlines() if "│ replays" in line]
    c = expected_counts(record.summary)
    values = c["values"]["steps"] + c["initial"]["steps"] + c["warm"]["steps"]
    total = values + c["selection"]["steps"]
    episodes = sum(v["episodes"] for v in c.values())
    assert (
        f"{total:,} env steps ({100 * total / 2048:.1f}% of the training steps), "
        f"{episodes:,} episodes: values {values:,} (segment ends {c['values']['steps']:,}, "
        f"untrained {c['initial']['steps']:,}, part-way {c['warm']['steps']:,}), "
        f"selection {c['selection']['steps']:,}"
    ) in row


class ReplaySignal:
    """Stands in for ``run_episodes`` where the trainer and the selection call it: notes
    each call (the trainer's iteration, the seed), and at call ``cut`` sends the stop
    signal's handler in after the first episode, as Python runs it when SIGTERM comes."""

    def __init__(self, real, cut: int | None = None):
        self.real, self.cut = real, cut
        self.calls: list[tuple[int, int]] = []
        self.trainer: trainer.Trainer | None = None
        self.stop: StopFlag | None = None
        self.cut_short = False

    def __call__(self, preset, policy, episodes, seed, on_episode=None):
        assert self.trainer is not None and self.stop is not None
        self.calls.append((self.trainer.iteration, seed))
        if len(self.calls) != self.cut:
            return self.real(preset, policy, episodes, seed, on_episode)
        stop = self.stop

        def then_signal(episode):
            if on_episode is not None:
                on_episode(episode)
            stop.handle(signal.SIGTERM, None)

        try:
            return self.real(preset, policy, episodes, seed, then_signal)
        except KeyboardInterrupt:
            self.cut_short = True
            raise


def train_through(hook: ReplaySignal, runs_dir):
    folder, trained = start_run(build_config(COSTED), runs_dir)
    hook.trainer, hook.stop = trained, StopFlag()
    return folder, run_training(folder, trained, None, hook.stop)


def replay_site(call: tuple[int, int], iterations: int, part_way: list[int]) -> str:
    iteration, seed = call
    if seed == SELECTION_SEED:
        return "finish" if iteration == iterations else "refine start"
    assert seed == VALUE_SEED
    if iteration == 0:
        return "initial"
    return "part-way" if iteration in part_way else "segment end"


@pytest.fixture(scope="module")
def whole_run(tmp_path_factory):
    """COSTED trained whole, and which replay each call of ``run_episodes`` was."""
    mp = pytest.MonkeyPatch()
    hook = ReplaySignal(trainer.run_episodes)
    mp.setattr(trainer, "run_episodes", hook)
    mp.setattr(replays, "run_episodes", hook)
    try:
        folder, result = train_through(hook, tmp_path_factory.mktemp("whole"))
    finally:
        mp.undo()
    assert result.status == "finished"
    cfg = build_config(COSTED)
    warm = method_of(cfg.algo).schedule(cfg, get_preset("toy")).segments[0]
    part_way = warm_member_points(warm.iterations, cfg.warm_members)
    sites = [replay_site(c, cfg.iterations, part_way) for c in hook.calls]
    return folder, sites


@pytest.mark.parametrize("site", ["initial", "part-way", "segment end", "refine start", "finish"])
def test_a_stop_in_a_replay_drops_it_and_the_resumed_run_is_the_whole_one(
    tmp_path, monkeypatch, whole_run, site
):
    whole, sites = whole_run
    hook = ReplaySignal(trainer.run_episodes, cut=sites.index(site) + 1)
    monkeypatch.setattr(trainer, "run_episodes", hook)
    monkeypatch.setattr(replays, "run_episodes", hook)
    cut, result = train_through(hook, tmp_path)
    assert result.status == "interrupted" and hook.cut_short
    assert len(hook.calls) == hook.cut  # nothing played after it
    record = cut.load()
    assert record.status == "interrupted"
    if site == "initial":  # before the first iteration: nothing to keep, it starts over
        assert not cut.last_checkpoint.is_file()
    else:
        _, state = load_trainer_checkpoint(cut.last_checkpoint)
        assert state.replays_due == (site in ("part-way", "segment end"))
        assert state.iteration == hook.calls[-1][0]  # no iteration lost or redone
        assert record.totals.replays == state.replays  # the dropped replay: not counted
    monkeypatch.undo()
    assert run_training(cut, reopen_run(cut), None, StopFlag(), resumed=True).status == "finished"
    assert log_without_timing(cut.log_path) == log_without_timing(whole.log_path)
    assert cut.load().summary == whole.load().summary
    assert cut.load().totals.replays == whole.load().totals.replays
