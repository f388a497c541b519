"""config.py: the TOML that --print-config writes, and the unknown-key suggestions."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from v2f_cli.config import PPOConfig, TrainConfig, build_config, config_toml, toml_value
from v2f_cli.errors import UserError


def written_keys(text: str) -> set[str]:
    """Keys as written: ``name = ...`` lines, commented-out or not."""
    return set(re.findall(r"^(?:# )?([a-z_]+) =", text, flags=re.MULTILINE))


def test_defaults_parse_and_rebuild_the_same_config():
    text = config_toml(TrainConfig())
    data = tomllib.loads(text)
    assert build_config(data) == TrainConfig()
    assert data["steps"] == TrainConfig.model_fields["steps"].default
    assert data["ppo"]["lr"] == PPOConfig.model_fields["lr"].default


def test_every_field_appears_with_its_description():
    text = config_toml(TrainConfig())
    keys = written_keys(text)
    top = {n for n, f in TrainConfig.model_fields.items() if n != "ppo"}
    assert top | set(PPOConfig.model_fields) <= keys
    assert "[ppo]" in text
    flat = " ".join(line.removeprefix("# ") for line in text.splitlines())
    for model in (TrainConfig, PPOConfig):
        for name, field in model.model_fields.items():
            if field.description:
                assert field.description in flat, name


def test_none_defaults_are_commented_out():
    text = config_toml(TrainConfig())
    for name in ("objective", "phase_order", "phase_shares", "objective_scales", "target_kl"):
        (line,) = [x for x in text.splitlines() if x.startswith(f"# {name} =")]
        assert "None" in line
        assert name not in tomllib.loads(text) and name not in tomllib.loads(text)["ppo"]


def test_resolved_values_round_trip():
    cfg = build_config(
        {
            "env": 'to"y\\ü\t',
            "algo": "ppo",
            "steps": 5000,
            "hidden": [32, 16],
            "phase_shares": [0.25, 0.75],
            "aols_epsilon": 1e-12,
            "obs_norm": False,
            "ppo": {"lr": 1, "target_kl": 0.02, "gamma": 1.0},
        }
    )
    text = config_toml(cfg)
    assert build_config(tomllib.loads(text)) == cfg
    assert "steps = 5000  # default: 1000000" in text
    assert 'objective = "env"  # default\n' in text  # --algo ppo's


def test_a_none_that_is_not_the_default_says_toml_cannot_hold_it():
    cfg = build_config({"ppo": {"max_grad_norm": None}})
    (line,) = [x for x in config_toml(cfg).splitlines() if x.startswith("# max_grad_norm =")]
    assert "JSON" in line


@pytest.mark.parametrize(
    ("value", "text"),
    [(True, "true"), (3, "3"), (0.5, "0.5"), (float("inf"), "inf"), ([1, 2.5], "[1, 2.5]")],
)
def test_toml_values(value, text):
    assert toml_value(value) == text
    assert tomllib.loads(f"x = {text}")["x"] == value


def message(values: dict) -> str:
    with pytest.raises(UserError) as err:
        build_config(values)
    return str(err.value)


def test_unknown_key_suggests_by_description():
    msg = message({"ppo": {"learning_rate": 0.001}})
    assert msg.startswith("unknown setting 'ppo.learning_rate' in the config")
    assert "did you mean 'ppo.lr'?" in msg
    assert "v2f train --print-config" in msg


def test_unknown_key_suggests_by_spelling():
    assert "did you mean 'steps'?" in message({"stesp": 5})
    assert "'ppo.gae_lambda'" in message({"ppo": {"gae_lamda": 0.9}})


def test_unknown_key_in_the_wrong_table():
    assert "did you mean 'ppo.lr'?" in message({"lr": 0.1})
    assert "did you mean 'steps'?" in message({"ppo": {"steps": 5}})


def test_unknown_key_without_a_guess_points_to_the_list():
    msg = message({"xyzzy": 1})
    assert "did you mean" not in msg and "'v2f train --print-config' lists" in msg


def test_the_shipped_paper_config_is_one_option_away(tmp_path, monkeypatch):
    from v2f_cli.config import load_config_file, shipped_configs

    assert "paper" in shipped_configs()
    monkeypatch.chdir(tmp_path)  # no file called "paper" here: the shipped one is read
    cfg = build_config(load_config_file(Path("paper")) | {"env": "ant"})
    assert cfg.reuse == "last" and cfg.reuse != TrainConfig().reuse
    assert (cfg.num_envs, cfg.num_steps, cfg.ppo.clip, cfg.ppo.lr) == (8, 2048, 0.2, 3e-4)
    assert cfg.ppo.num_minibatches == 32  # the paper's shape, not the default's
    assert (cfg.num_steps, cfg.ppo.num_minibatches) != (
        TrainConfig().num_steps,
        TrainConfig().ppo.num_minibatches,
    )
    (tmp_path / "paper").write_text('{"seed": 7}')  # a file of that name wins
    assert load_config_file(Path("paper")) == {"seed": 7}
    with pytest.raises(UserError, match="shipped configs: paper"):
        load_config_file(Path("no-such-config"))


def test_the_shipped_short_rollouts_config_is_the_measured_shape(tmp_path, monkeypatch):
    from v2f_cli.config import load_config_file

    monkeypatch.chdir(tmp_path)
    cfg = build_config(load_config_file(Path("short-rollouts")) | {"env": "ant", "algo": "ppo"})
    paper = build_config(load_config_file(Path("paper")) | {"env": "ant", "algo": "ppo"})
    default = TrainConfig()
    # 4096 samples per update in minibatches of 512: the paper's minibatch size and
    # optimiser steps per 1M env steps, with 4x the updates; it is the default shape
    assert (cfg.batch_size, cfg.batch_size // cfg.ppo.num_minibatches) == (4096, 512)
    assert cfg.batch_size // cfg.ppo.num_minibatches == (
        paper.batch_size // paper.ppo.num_minibatches
    )
    assert paper.batch_size == 4 * cfg.batch_size
    assert (cfg.batch_size, cfg.ppo.num_minibatches) == (
        default.batch_size,
        default.ppo.num_minibatches,
    )
    assert cfg.ppo.epochs == default.ppo.epochs == paper.ppo.epochs


def test_the_shipped_zoo_refine_config_is_the_measured_setup(tmp_path, monkeypatch):
    from v2f_cli.config import load_config_file

    monkeypatch.chdir(tmp_path)
    cfg = build_config(load_config_file(Path("zoo-refine")) | {"env": "ant"})
    # RL Zoo's shape: 2048 samples per update in minibatches of 64, and the refinement
    assert (cfg.num_envs, cfg.num_steps, cfg.batch_size // cfg.ppo.num_minibatches) == (1, 2048, 64)
    assert cfg.refine_share == 0.5 and cfg.reuse == "best"
    assert cfg.refine_share != TrainConfig().refine_share  # not the default
    # and the rest of what it was measured with, whatever today's defaults are
    assert (cfg.warm_share, cfg.log_std_init, cfg.select_episodes) == (0.0, 0.0, 5)


def test_a_default_that_does_not_apply_is_the_methods_and_given_values_stay():
    ppo = build_config({"algo": "ppo"})
    assert (ppo.objective, ppo.warm_share, ppo.refine_share) == ("env", 0.0, 0.0)
    assert (ppo.initial_member, ppo.warm_members) == (False, 0)
    training = build_config({"value_by": "training"})
    assert (training.initial_member, training.warm_members) == (False, 0)
    assert training.warm_share == TrainConfig().warm_share  # it still applies
    assert build_config({"warm_share": 0.0}).warm_members == 0
    assert build_config({"warm_share": 0.0}).initial_member  # replayed values: it applies
    # what a user gives is never changed: every resolved config rebuilds as itself
    for given in ({}, {"algo": "ppo"}, {"value_by": "training"}, {"warm_share": 0.0}):
        cfg = build_config(given)
        assert build_config(cfg.model_dump()) == cfg
    # and a given value that contradicts the method is refused, not replaced
    with pytest.raises(UserError, match="initial_member is for --algo ppo-ccs"):
        build_config(TrainConfig().model_dump() | {"value_by": "training"})


def test_print_config_marks_the_methods_defaults():
    text = config_toml(build_config({"algo": "ppo"}))
    assert "warm_share = 0.0  # default\n" in text
    assert "initial_member = false  # default\n" in text
    text = config_toml(build_config({"algo": "ppo-ccs", "warm_share": 0.0}))
    assert "warm_share = 0.0  # default: 0.65\n" in text
    assert "warm_members = 0  # default\n" in text
