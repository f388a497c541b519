"""Replays shared among worker processes give the per-episode returns of the serial
loop, in the same order, and stay in this process when the job is small."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from v2f_cli.config import TrainConfig
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn.episodes import run_episodes
from v2f_cli.learn.model_spec import build_network, network_spec
from v2f_cli.learn.normalize import ObsNormalizer
from v2f_cli.learn.replays import PARALLEL_FROM_STEPS, WORKERS_ENV, play_policies, replay_workers
from v2f_cli.learn.snapshots import load_snapshot, save_snapshot


def short_ant(limit: int = 60):
    preset = get_preset("ant")
    return preset.model_copy(update={"kwargs": preset.kwargs | {"max_episode_steps": limit}})


def snapshots(tmp_path, count: int) -> list:
    paths = []
    for k in range(count):
        torch.manual_seed(k)
        spec = network_spec(TrainConfig(env="ant"), 27, 8, 4)
        model = build_network(spec)
        with torch.no_grad():  # a policy that moves, so that episodes differ
            model.actor_mean[-1].weight.mul_(100)
        norm = ObsNormalizer(27)
        norm.rms.update(np.random.default_rng(k).normal(size=(50, 27)))
        path = tmp_path / f"seg{k:03d}.pt"
        save_snapshot(path, model, norm, {"hidden": spec["hidden"]}, spec)
        paths.append(path)
    return paths


def as_numbers(results) -> list:
    return [[(e.returns, e.scalar_return, e.length, e.terminated) for e in r] for r in results]


def test_worker_processes_replay_exactly_what_the_serial_loop_does(tmp_path):
    preset = short_ant()
    paths = snapshots(tmp_path, 3)
    serial = [run_episodes(preset, load_snapshot(p), 3, 10_000) for p in paths]
    seen: list[tuple[int, int]] = []
    done: list[int] = []
    parallel = play_policies(
        preset,
        paths,
        3,
        10_000,
        on_episode=lambda i, e: seen.append((i, e.length)),
        on_policy=lambda i, r: done.append(i),
        workers=2,
    )
    assert as_numbers(parallel) == as_numbers(serial)
    assert done == [0, 1, 2]
    assert [i for i, _ in seen] == [0, 0, 0, 1, 1, 1, 2, 2, 2]
    assert len({tuple(map(tuple, (e.returns for e in r))) for r in parallel}) == 3


def test_small_jobs_and_pixels_stay_in_this_process(monkeypatch):
    monkeypatch.delenv(WORKERS_ENV, raising=False)
    ant, toy = get_preset("ant"), get_preset("toy")
    assert replay_workers(toy, 20, 5) == 1  # no time limit: episodes end at the horizon
    assert replay_workers(ant, 1, 5) == 1
    few = PARALLEL_FROM_STEPS // 1000 - 1
    assert replay_workers(ant, few, 1) == 1
    assert replay_workers(ant, 20, 5) == min(20, os.cpu_count() or 1)
    monkeypatch.setenv(WORKERS_ENV, "1")
    assert replay_workers(ant, 20, 5) == 1


@pytest.mark.slow
def test_selection_ranks_the_same_members_either_way(tmp_path, monkeypatch):
    from v2f_cli.learn.selection import rank_members
    from v2f_cli.registry.run_record import CcsPolicy

    preset = short_ant()
    paths = snapshots(tmp_path, 2)
    members = [CcsPolicy(snapshot=p.stem, weight=[0.25] * 4, raw=[0.0] * 4) for p in paths]
    pref = np.array([1.0, 1.0, 1.0, 1.0])
    ranked = {}
    for workers in ("1", "2"):
        monkeypatch.setenv(WORKERS_ENV, workers)
        ranked[workers] = rank_members(members, pref, preset, tmp_path, "eval", 2)
    assert [m.selection_returns for m in ranked["1"]] == [m.selection_returns for m in ranked["2"]]
    assert ranked["1"][0].selection_returns != ranked["1"][1].selection_returns


def test_no_policies_start_no_workers():
    assert play_policies(short_ant(), [], 3, 0, workers=2) == []


def test_replays_in_this_process_leave_the_torch_stream_where_it_was(tmp_path):
    # loading a policy builds networks, which draws from torch's global stream; a
    # training run's action noise draws from it too (learn/rollout.py)
    paths = snapshots(tmp_path, 2)
    torch.manual_seed(7)
    before = torch.get_rng_state()
    play_policies(short_ant(), paths, 1, 0, workers=1)
    assert torch.equal(torch.get_rng_state(), before)


@pytest.mark.slow
def test_a_refined_run_trains_the_same_whether_its_replays_ran_here_or_in_workers(
    tmp_path, monkeypatch
):
    # the selection replays at the refinement's start pick its member; where they ran
    # must not change the rollouts that follow
    from learner_helpers import TINY, log_without_timing, train

    settings = TINY | {"refine_share": 0.25, "select_episodes": 2}
    logs, summaries = {}, {}
    for workers in ("1", "2"):
        monkeypatch.setenv(WORKERS_ENV, workers)
        folder, _, _ = train(settings, tmp_path / workers)
        logs[workers] = log_without_timing(folder.log_path)
        summary = folder.load().summary
        assert summary.refined is not None
        summaries[workers] = summary
    assert logs["1"] == logs["2"]
    assert summaries["1"] == summaries["2"]
