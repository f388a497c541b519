"""Pixel observations (``--obs pixels``): Table II's shapes, the frame stacks, the
scaling, the errors, and a tiny real pixel run that trains, evaluates and resumes."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from learner_helpers import log_without_timing, train
from outputs_runs import one_error_line
from typer.testing import CliRunner

from v2f_cli.cli import app
from v2f_cli.envs import pixels, render_probe
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn import cnn
from v2f_cli.learn import records as rec
from v2f_cli.learn.cnn import PixelActorCritic
from v2f_cli.learn.normalize import ObsNormalizer, PixelScaling, normalizer_from_state
from v2f_cli.learn.session import StopFlag, reopen_run, run_training
from v2f_cli.learn.snapshots import load_snapshot

runner = CliRunner()


def test_the_network_has_table_iis_shapes_for_84x84x3_and_8_actions():
    net = PixelActorCritic(3, 84, act_dim=8, n_objectives=4)
    convs = [m for m in net.torso if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == 2
    for conv, channels_in in zip(convs, (3, 32), strict=True):
        assert conv.weight.shape == (32, channels_in, 4, 4)  # 4x4 kernels, 32 channels
        assert conv.stride == (2, 2) and conv.padding == (0, 0)
    # 84 -> 41 -> 19: the heads read 32 x 19 x 19 features
    assert (cnn.conv_size(84), cnn.conv_size(41)) == (41, 19) and net.features == 11552
    assert net.policy_head.weight.shape == (8, 11552)  # FC8
    assert net.value_head.weight.shape == (4, 11552)  # FC4
    assert not [m for m in net.torso if isinstance(m, torch.nn.Linear)]  # nothing between
    obs = torch.rand(5, 3 * 84 * 84)
    logp, entropy, values = net.evaluate(obs, torch.zeros(5, 8))
    assert net.act(obs).shape == (5, 8) and values.shape == (5, 4) and logp.shape == (5,)
    assert torch.allclose(values, net.value(obs)) and entropy.shape == (5,)
    # the torso is shared: the actor's parameters hold it, the critics' only the heads
    torso = {id(p) for p in net.torso.parameters()}
    assert torso <= {id(p) for p in net.actor_parameters()}
    assert not torso & {id(p) for p in net.critic_parameters()}
    assert sum(isinstance(m, torch.nn.ReLU) for m in net.torso) == 2
    hidden = PixelActorCritic(6, 84, 8, 4, hidden=[256], activation="tanh")
    assert hidden.policy_head.weight.shape == (8, 256) and hidden.obs_dim == 6 * 84 * 84
    assert sum(isinstance(m, torch.nn.Tanh) for m in hidden.torso) == 3


def test_passes_without_gradients_are_chunked_to_the_same_numbers(monkeypatch):
    net = PixelActorCritic(3, 84, 8, 4)
    obs = torch.rand(7, 3 * 84 * 84)
    whole = net.value(obs).detach()
    monkeypatch.setattr(cnn, "NO_GRAD_CHUNK", 3)
    with torch.no_grad():
        assert torch.allclose(net.value(obs), whole, atol=1e-6)


def test_frame_stacks_start_repeated_and_shift_by_one_frame():
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (84, 84, 3), dtype=np.uint8) for _ in range(3)]
    size = 3 * 84 * 84
    first = pixels.first_stack(frames[0], 2)
    assert first.shape == (2 * size,) and first.dtype == np.float32
    as_chw = frames[0].transpose(2, 0, 1).ravel()
    assert np.array_equal(first[:size], as_chw) and np.array_equal(first[size:], as_chw)
    second = pixels.next_stack(first, frames[1], 2)
    assert np.array_equal(second[:size], as_chw)  # oldest first, newest last
    assert np.array_equal(second[size:], frames[1].transpose(2, 0, 1).ravel())
    third = pixels.next_stack(second, frames[2], 2)
    assert np.array_equal(third[:size], second[size:])
    single = pixels.next_stack(pixels.first_stack(frames[0], 1), frames[1], 1)
    assert np.array_equal(single, frames[1].transpose(2, 0, 1).ravel())
    assert pixels.frame_dim(4) == 4 * size


def test_pixels_are_scaled_to_unit_range_and_the_scaling_travels():
    scaling = PixelScaling()
    out = scaling.normalize(np.array([[0.0, 127.5, 255.0]]), update=True)
    assert out.dtype == np.float32 and np.allclose(out, [[0.0, 0.5, 1.0]])
    restored = normalizer_from_state(json.loads(json.dumps(scaling.state_dict())), 3)
    assert isinstance(restored, PixelScaling) and restored.scale == scaling.scale
    stats = ObsNormalizer(3)
    assert isinstance(normalizer_from_state(stats.state_dict(), 3), ObsNormalizer)


def test_pixel_mistakes_are_one_line_and_exit_2(tmp_path):
    runs = ["--runs-dir", str(tmp_path)]
    line = one_error_line(runner.invoke(app, ["train", "toy", "--obs", "pixels", *runs]))
    assert "toy task has no camera" in line and "--obs state" in line
    line = one_error_line(
        runner.invoke(app, ["train", "ant", "--obs", "pixels", "--engine", "envpool", *runs])
    )
    assert "sync engine" in line
    line = one_error_line(runner.invoke(app, ["train", "toy", "--frame-stack", "4", *runs]))
    assert "--obs pixels" in line
    line = one_error_line(
        runner.invoke(app, ["train", "mo:mo-mountaincarcontinuous-v0", "--obs", "pixels", *runs])
    )
    assert "is not a MuJoCo env" in line
    if not torch.cuda.is_available():
        line = one_error_line(runner.invoke(app, ["train", "toy", "--device", "cuda", *runs]))
        assert "sees no CUDA device" in line and "--device cpu" in line
    assert not any(tmp_path.iterdir())  # nothing was started


def test_a_failing_renderer_is_one_line_that_names_the_fix(monkeypatch):
    def no_gl(*args, **kwargs):
        raise RuntimeError("eglInitialize failed")

    monkeypatch.setattr(render_probe, "make_single_env", no_gl)
    monkeypatch.setattr(render_probe, "_probed", {})
    problem = render_probe.rendering_problem(get_preset("ant"))
    assert problem is not None and "\n" not in problem
    assert "eglInitialize failed" in problem
    assert "MUJOCO_GL=egl EGL_PLATFORM=surfaceless" in problem and "libegl" in problem


# ---------------------------------------------------------------- a tiny real run

SHORT = "ant-short"  # Ant with 20-step episodes, so that evaluation renders little


@pytest.fixture
def short_ant(tmp_path, monkeypatch):
    preset = json.loads(get_preset("ant").model_dump_json())
    preset |= {"name": SHORT, "kwargs": preset["kwargs"] | {"max_episode_steps": 20}}
    folder = tmp_path / "presets"
    folder.mkdir()
    (folder / f"{SHORT}.json").write_text(json.dumps(preset))
    monkeypatch.setenv("V2F_PRESETS_PATH", str(folder))
    problem = render_probe.rendering_problem(get_preset(SHORT))
    if problem is not None:
        pytest.skip(f"rendering is unavailable here: {problem}")
    return get_preset(SHORT)


TINY_PIXELS = {
    "env": SHORT,
    "obs": "pixels",
    # 6 iterations of 2 copies x 32 steps, the fewest that give a warm start, 4 phases and
    # a refinement one each: each frame costs ~75 ms here
    "steps": 384,
    "num_envs": 2,
    "num_steps": 32,
    "segments_per_phase": 1,
    # replays at this budget would pass the replay plan's quarter: given, so kept
    "value_by": "eval",
    "select_by": "eval",
    "select_episodes": 1,
    "value_episodes": 1,  # each replay renders its frames
    "checkpoint_every": 1,
    "ppo": {"num_minibatches": 2, "epochs": 1},
}


@pytest.mark.slow
def test_replays_in_the_training_process_leave_its_frames_alone(short_ant, tmp_path):
    # Under fixed W and the one actor carried over nothing the training does depends
    # on S's values, so replaying each segment's policy (value_by = eval, in this
    # process: a second renderer that opens and closes its own OpenGL context) must
    # leave every update and training episode as it is without them. Before
    # pixels.render_frame, the copies rendered in whichever context was current.
    fixed = {"weights": "fixed", "reuse": "last"}
    a, _, _ = train(TINY_PIXELS | fixed | {"value_by": "training"}, tmp_path / "a")
    b, _, _ = train(
        TINY_PIXELS | fixed | {"value_by": "eval", "initial_member": False}, tmp_path / "b"
    )

    def training(folder):
        topics = (rec.TOPIC_UPDATE, rec.TOPIC_EPISODE)
        return [x for x in log_without_timing(folder.log_path) if x[0] in topics]

    assert len(training(a)) > 8 and training(a) == training(b)


@pytest.mark.slow
def test_a_tiny_pixel_run_trains_evaluates_and_resumes(short_ant, tmp_path):
    whole, trainer, result = train(TINY_PIXELS, tmp_path / "whole")
    assert result.status == "finished"
    assert isinstance(trainer.model, PixelActorCritic) and trainer.env.obs_dim == 84 * 84 * 3
    record = whole.load()
    assert record.config["obs"] == "pixels" and record.config["device"] in ("cpu", "cuda")
    assert record.config["engine"] == "sync"
    policy = load_snapshot(whole.policies / f"{record.summary.selected}.pt")
    assert policy.pixels and isinstance(policy.obs_norm, PixelScaling)
    assert policy.meta["network"]["kind"] == "cnn"
    cut, _, stopped = train(TINY_PIXELS, tmp_path / "cut", stop_after=1)
    assert stopped.status == "interrupted"
    run_training(cut, reopen_run(cut), None, StopFlag(), resumed=True)
    assert log_without_timing(cut.log_path) == log_without_timing(whole.log_path)
    # eval replays rendered frames: the snapshot's CNN sees 84x84x3 observations
    runs = ["--runs-dir", str(tmp_path / "whole")]
    result = runner.invoke(app, ["eval", record.id, "--episodes", "1", "--format", "json", *runs])
    assert result.exit_code == 0, result.output
    evaluated = json.loads(result.stdout)["results"]
    assert evaluated and all(e["lengths"] == [20] and len(e["mean"]) == 4 for e in evaluated)
    for command in (["explain", record.id], ["ccs", record.id], ["compare", record.label]):
        result = runner.invoke(app, [*command, "--episodes", "1", *runs])
        assert result.exit_code == 0, result.output


def test_rendered_frames_are_the_observations_and_the_stack_shifts_each_step(short_ant):
    """The fast tier's rendering check (the tiny runs above are slow): two copies render
    their own 84x84 frames, stacked two deep, new ones at the end of each stack."""
    from v2f_cli.envs.engine import make_vector_env

    env = make_vector_env(short_ant, 2, obs="pixels", frame_stack=2)
    try:
        size = pixels.frame_dim(1)
        first = env.reset(seed=0)
        assert first.shape == (2, 2 * size) and env.obs_dim == 2 * size
        assert np.array_equal(first[:, :size], first[:, size:])  # a new episode repeats
        assert first.min() >= 0 and first.max() <= 255 and first.std() > 0  # not blank
        res = env.step(np.zeros((2, 8), np.float32))
        assert np.array_equal(res.obs[:, :size], first[:, size:])  # oldest frame first
        assert res.obs.shape == (2, 2 * size) and res.rewards.shape == (2, 4)
    finally:
        env.close()
