"""Small configs and log readers shared by the learner tests."""

from __future__ import annotations

from v2f_cli.config import build_config
from v2f_cli.learn.records import TIMING_FIELDS
from v2f_cli.learn.session import StopFlag, reopen_run, run_training, start_run
from v2f_cli.registry.mcap_log import read_log

#: The learner as the paper sets it up (no warm start, no refinement, std 1 at the
#: start, S valued by the training episodes): the tests of one mechanism each (the
#: plan, reuse, replays, resume) compare against it; tests/test_warm.py,
#: tests/test_refine.py, tests/test_segment_values.py and tests/test_initial_member.py
#: cover the defaults' warm start, refinement, replayed values and untrained member.
PAPER_START = {"warm_share": 0.0, "refine_share": 0.0, "log_std_init": 0.0, "value_by": "training"}

#: A toy setup PPO_CCS solves in ~15 s on one core (measured: max utility loss 0.89
#: against the closed-form front, whose spread is 20.48).
TOY_SOLVING = PAPER_START | {
    "env": "toy",
    "steps": 40960,
    "num_envs": 8,
    "num_steps": 32,
    "segments_per_phase": 4,
    "ppo": {"num_minibatches": 2, "lr": 0.003, "clip": 0.3},
}

TINY = PAPER_START | {
    "env": "toy",
    "steps": 2048,
    "num_envs": 4,
    "num_steps": 32,
    "segments_per_phase": 2,
    "checkpoint_every": 1,
    "ppo": {"num_minibatches": 2, "epochs": 2},
}


def train(settings: dict, runs_dir, stop_after: int | None = None):
    cfg = build_config(settings)
    folder, trainer = start_run(cfg, runs_dir)
    stop = StopFlag()

    def on_progress(p):
        if stop_after is not None and p.iteration >= stop_after:
            stop.requested = True

    result = run_training(folder, trainer, on_progress, stop)
    return folder, trainer, result


def toy_label(settings: dict) -> str:
    """The label a PPO_CCS run of ``settings`` gets on the toy task."""
    from v2f_cli.envs.presets import get_preset
    from v2f_cli.learn.methods import method_of

    return method_of("ppo-ccs").label(build_config(settings), get_preset("toy"))


def train_toy_with_config(tmp_path, text: str):
    """`v2f train toy --config FILE` with ``text`` as the file, into ``tmp_path/runs``:
    the CLI's result."""
    from typer.testing import CliRunner

    from v2f_cli.cli import app

    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    return CliRunner().invoke(
        app, ["train", "toy", "--config", str(cfg), "--runs-dir", str(tmp_path / "runs")]
    )


def ccs_records(folder) -> list[dict]:
    """The ``/ccs`` records of a run's log, as data."""
    from v2f_cli.learn.records import TOPIC_CCS

    return [m.data for m in read_log(folder.log_path, [TOPIC_CCS])]


def log_without_timing(path) -> list[tuple[str, dict]]:
    out = []
    for m in read_log(path):
        data = {k: v for k, v in m.data.items() if k not in TIMING_FIELDS}
        out.append((m.topic, data))
    return out


def assert_seeded_and_resumes(settings: dict, runs_dir, stops) -> None:
    """Two runs of ``settings`` log the same; a run stopped after each iteration in
    ``stops`` and resumed logs what the whole run did and ends with its summary."""
    whole, _, _ = train(settings, runs_dir / "whole")
    again, _, _ = train(settings, runs_dir / "again")
    assert log_without_timing(whole.log_path) == log_without_timing(again.log_path)
    for stop_after in stops:
        cut, _, result = train(settings, runs_dir / f"cut{stop_after}", stop_after=stop_after)
        assert result.status == "interrupted"
        run_training(cut, reopen_run(cut), None, StopFlag(), resumed=True)
        assert log_without_timing(cut.log_path) == log_without_timing(whole.log_path)
        assert cut.load().summary == whole.load().summary
