"""`v2f train` as a user meets it: bad input is one line and exit 2 and touches
nothing; SIGTERM saves a checkpoint and exits 130, at once in the replays; --resume
finishes the run."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import tomllib

import pytest
from learner_helpers import TINY, train
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.config import PPOConfig, TrainConfig, build_config

runner = CliRunner()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["toy", "--algo", "ppo", "--objective", "speed"], "choose one of: target1, target2"),
        (["ant", "--algo", "ppo", "--objective", "fwd"], "ctrl, contact, survive, forward"),
        (["toy", "--steps", "0"], "bad setting 'steps'"),
        (["toy", "--envs", "-1"], "bad setting 'num_envs'"),
        (["nosuchenv"], "unknown env 'nosuchenv'"),
        (["toy", "--algo", "sac"], "bad setting 'algo'"),
        (["toy", "--prefer", "1,2,3"], "--prefer needs 2 finite numbers"),
        ([], "name an environment"),
        (["mo:deep-sea-treasure-v0"], "needs continuous (Box) actions"),
        (["toy", "--engine", "envpool"], "no EnvPool version; use --engine sync"),
        (["toy", "--engine", "gpu"], "bad setting 'engine'"),
        (["toy", "--algo", "ppo", "--warm", "0.5"], "warm_share are for --algo ppo-ccs"),
        (["toy", "--algo", "ppo", "--refine", "0.1"], "warm_share are for --algo ppo-ccs"),
        (["toy", "--objective", "target1"], "--objective is for --algo ppo"),
        (["toy", "--frame-stack", "2"], "pixel_ settings are for --obs pixels"),
        (["toy", "--warm", "0.7", "--refine", "0.3"], "must leave the phases some budget"),
    ],
)
def test_bad_input_is_one_line_and_touches_nothing(args, message, isolated_runs_dir):
    result = runner.invoke(app, ["train", *args])
    assert result.exit_code == 2, result.output
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not isolated_runs_dir.exists() or not any(isolated_runs_dir.iterdir())


@pytest.mark.parametrize(
    ("options", "text", "message"),
    [
        (["--value-by", "training"], "initial_member = true", "initial_member is for"),
        (["--algo", "ppo"], "initial_member = true", "initial_member is for"),
        (["--warm", "0"], "warm_members = 2", "warm_members is for"),
        (["--value-by", "training"], "warm_members = 1", "warm_members is for"),
        (["--algo", "ppo"], "warm_share = 0.65", "warm_share are for --algo ppo-ccs"),
    ],
)
def test_a_contradiction_in_the_settings_is_refused_in_one_line(
    options, text, message, tmp_path, isolated_runs_dir
):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text + "\n")
    result = runner.invoke(app, ["train", "toy", "--config", str(cfg), *options])
    assert result.exit_code == 2, result.output
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("error: contradictory settings: ") and message in line
    assert not isolated_runs_dir.exists() or not any(isolated_runs_dir.iterdir())


def test_config_file_with_unknown_key_names_it(tmp_path, isolated_runs_dir):
    cfg = tmp_path / "c.toml"
    cfg.write_text("num_envs = 2\n[ppo]\nlearning_rate = 0.1\n")
    result = runner.invoke(app, ["train", "toy", "--config", str(cfg)])
    assert result.exit_code == 2
    assert "unknown setting 'ppo.learning_rate'" in result.stderr
    assert "did you mean 'ppo.lr'?" in result.stderr and "--print-config" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    cfg.write_text('{"stepz": 3}')
    cfg = cfg.rename(tmp_path / "c.json")
    result = runner.invoke(app, ["train", "toy", "--config", str(cfg)])
    assert result.exit_code == 2 and "unknown setting 'stepz'" in result.stderr


def test_print_config_is_every_default_as_toml(isolated_runs_dir):
    result = runner.invoke(app, ["train", "--print-config"])
    assert result.exit_code == 0, result.output
    data = tomllib.loads(result.stdout)
    assert build_config(data) == TrainConfig()
    assert "\n[ppo]\n" in result.stdout
    for name in [*(n for n in TrainConfig.model_fields if n != "ppo"), *PPOConfig.model_fields]:
        assert re.search(rf"^(# )?{name} =", result.stdout, re.MULTILINE), name
    assert not isolated_runs_dir.exists()


def test_print_config_resolves_the_options_and_config_reads_it_back(tmp_path, isolated_runs_dir):
    first = tmp_path / "a.toml"
    first.write_text("seed = 3\n[ppo]\nlr = 0.001\n")
    args = ["ant", "--steps", "5000", "--algo", "ppo", "--config", str(first), "--print-config"]
    result = runner.invoke(app, ["train", *args])
    assert result.exit_code == 0, result.output
    printed = tmp_path / "b.toml"
    printed.write_text(result.stdout)
    cfg = build_config(tomllib.loads(result.stdout))
    assert (cfg.env, cfg.steps, cfg.algo, cfg.objective) == ("ant", 5000, "ppo", "env")
    assert (cfg.seed, cfg.ppo.lr) == (3, 0.001)
    again = runner.invoke(app, ["train", "ant", "--config", str(printed), "--print-config"])
    assert again.exit_code == 0, again.output
    assert again.stdout == result.stdout
    assert not isolated_runs_dir.exists()


def test_print_config_checks_the_values():
    result = runner.invoke(app, ["train", "toy", "--steps", "0", "--print-config"])
    assert result.exit_code == 2 and "bad setting 'steps'" in result.stderr
    result = runner.invoke(app, ["train", "--resume", "x", "--print-config"])
    assert result.exit_code == 2 and "give no other options" in result.stderr


def test_help_shows_the_config_defaults():
    result = runner.invoke(app, ["train", "--help"], env={"COLUMNS": "300"})
    assert result.exit_code == 0
    help_text = " ".join(result.stdout.split())
    options = {"algo": "algo", "weights": "weights", "steps": "steps", "envs": "num_envs"}
    options |= {"num-steps": "num_steps", "seed": "seed", "engine": "engine", "prefer": "prefer"}
    for flag, name in options.items():
        field = TrainConfig.model_fields[name]
        assert f"--{flag}" in help_text
        assert f"{field.description} [default: {field.default}]" in help_text, flag


def test_config_file_and_options_are_recorded(tmp_path, isolated_runs_dir):
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({k: v for k, v in TINY.items() if k != "env"} | {"seed": 5}))
    result = runner.invoke(app, ["train", "toy", "--config", str(cfg), "--seed", "7"])
    assert result.exit_code == 0, result.output
    (run,) = list(isolated_runs_dir.iterdir())
    record = json.loads((run / "run.json").read_text())
    assert record["config"]["seed"] == 7 and record["config"]["num_steps"] == 32
    assert record["status"] == "finished" and record["summary"]["selected"]
    assert record["id"] in result.stdout.splitlines()[0]


def test_resume_refuses_finished_and_foreign_folders(tmp_path, isolated_runs_dir):
    folder, _, _ = train(TINY, isolated_runs_dir)
    result = runner.invoke(app, ["train", "--resume", str(folder.path)])
    assert result.exit_code == 2 and "already finished" in result.stderr
    result = runner.invoke(app, ["train", "--resume", str(tmp_path)])
    assert result.exit_code == 2 and "not a run folder" in result.stderr
    result = runner.invoke(app, ["train", "--resume", str(folder.path), "--steps", "5"])
    assert result.exit_code == 2 and "give no other options" in result.stderr


def test_sigterm_checkpoints_exits_130_and_resume_finishes(tmp_path):
    env = dict(os.environ, V2F_RUNS_DIR=str(tmp_path / "runs"))
    settings = TINY | {"steps": 200_000}
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({k: v for k, v in settings.items() if k != "env"}))
    cmd = [sys.executable, "-m", "v2f_cli", "train", "toy", "--config", str(cfg)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in proc.stdout:
        if line.startswith("iter 3/"):
            break
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    (run,) = list((tmp_path / "runs").iterdir())
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "interrupted"
    assert (run / "checkpoints" / "last.pt").is_file()
    assert "--resume" in out
    # Resume with a smaller remaining budget is not possible (settings are the run's),
    # so check the resumed process continues from the checkpoint, then stop it again.
    proc = subprocess.Popen(
        [sys.executable, "-m", "v2f_cli", "train", "--resume", str(run)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    first = ""
    for line in proc.stdout:
        if line.startswith("iter "):
            first = line
            break
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    done = int(first.split()[1].split("/")[0])
    assert done > record["totals"]["iterations"] >= 3


def test_sigterm_in_the_selection_replays_stops_at_once_and_resume_finishes(tmp_path):
    """After the last iteration a run only replays (the selection: ~40,000 steps here,
    seconds of them); SIGTERM there stops it within a few seconds with the resume line,
    the replays dropped and not counted, and --resume plays and counts them once."""
    env = dict(os.environ, V2F_RUNS_DIR=str(tmp_path / "runs"))
    settings = TINY | {"steps": 1024, "select_episodes": 5000}
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({k: v for k, v in settings.items() if k != "env"}))
    cmd = [sys.executable, "-m", "v2f_cli", "train", "toy", "--config", str(cfg)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith("iter 8/8"):
            break
    time.sleep(0.5)  # into the replays
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    took = time.monotonic() - sent
    assert proc.returncode == 130, err
    assert took < 4, took
    assert "stopping now" in err and "continue with: v2f train --resume" in out
    (run,) = list((tmp_path / "runs").iterdir())
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "interrupted" and record["totals"]["iterations"] == 8
    assert record["totals"]["replay_steps"] == 0  # value_by = training: the selection only
    resumed = subprocess.run(
        [sys.executable, "-m", "v2f_cli", "train", "--resume", str(run)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "finished"
    members = len(record["summary"]["ccs"])
    assert record["totals"]["replays"]["selection"] == {
        "episodes": members * 5000,
        "steps": members * 5000 * 8,  # the toy task's episodes: its horizon, 8 steps
    }
