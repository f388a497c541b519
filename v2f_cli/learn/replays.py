"""Replay several stored policies at once: one worker process per core, each playing
whole policies with :func:`~v2f_cli.learn.episodes.run_episodes`.

PPO_CCS ends by replaying every CCS member (``select_episodes``, 10 held-out episodes
each), and ``v2f eval --all`` replays every policy of a run; on Ant that is up to
200,000 steps of one simulator and one small MLP in Python. Threads do not help (the
Python around each MuJoCo step holds the GIL: 1.1x on 2 cores), so the policies
are shared among spawned processes. Each one plays exactly what the serial loop
plays: the same code, the same seeds, a one-row actor call per step (a batched
call could round differently, and Ant's dynamics would carry a last-bit
difference into a different episode), so the per-episode returns are the same
numbers (tests/test_replays.py).

Starting a worker costs about 2 s (it imports torch, gymnasium and MuJoCo), so
short jobs (the toy task, tiny test budgets) stay in this process.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import torch

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.envs.single import time_limit
from v2f_cli.learn.episodes import EpisodeResult, run_episodes
from v2f_cli.learn.snapshots import load_snapshot

#: Below this many env steps (at the time limit) the replays stay in this process:
#: about 15 s of serial replay, against ~2 s to start the workers.
PARALLEL_FROM_STEPS = 40_000
#: Overrides the worker count (1: always serial).
WORKERS_ENV = "V2F_REPLAY_WORKERS"

#: Called after each episode: (index of its policy in the list, the episode). Serial
#: replays call it as each episode ends; worker processes, as each policy's come back.
OnEpisode = Callable[[int, EpisodeResult], None]
#: Called as each policy's episodes are all in, in the list's order.
OnPolicy = Callable[[int, list[EpisodeResult]], None]


def replay_workers(preset: EnvPreset, policies: int, episodes: int) -> int:
    """How many processes replay ``policies`` x ``episodes`` episodes of ``preset``."""
    forced = os.environ.get(WORKERS_ENV)
    if forced is not None:
        return max(1, min(int(forced), policies))
    limit = time_limit(preset)
    if limit is None or policies * episodes * limit < PARALLEL_FROM_STEPS:
        return 1
    return max(1, min(os.cpu_count() or 1, policies))


def _play(
    preset: EnvPreset,
    snapshot: Path,
    episodes: int,
    seed: int,
    each: Callable[[EpisodeResult], None] | None = None,
) -> list[EpisodeResult]:
    # Loading a policy builds its networks, which draws from torch's global stream, and
    # a training run's action noise draws from that stream too. A replay in this process
    # must leave it as a worker's does, or the replay count would change the training
    # that follows (the refinement starts after the members' replays).
    with torch.random.fork_rng(devices=[]):
        return run_episodes(preset, load_snapshot(snapshot), episodes, seed, each)


def play_policies(
    preset: EnvPreset,
    snapshots: list[Path],
    episodes: int,
    seed: int,
    on_episode: OnEpisode | None = None,
    on_policy: OnPolicy | None = None,
    pixels: bool = False,
    workers: int | None = None,
) -> list[list[EpisodeResult]]:
    """Each snapshot's ``episodes`` deterministic episodes from ``seed`` (episode k on
    seed + k), in the order given. Pixel policies replay here: they render."""
    if workers is None:
        workers = 1 if pixels else replay_workers(preset, len(snapshots), episodes)
    results: list[list[EpisodeResult]] = []
    if workers <= 1:
        for i, path in enumerate(snapshots):
            each = None if on_episode is None else (lambda e, i=i: on_episode(i, e))
            results.append(_play(preset, path, episodes, seed, each))
            if on_policy is not None:
                on_policy(i, results[-1])
        return results
    # spawn, not fork: a forked child inherits torch's thread pools in whatever state.
    # The workers ignore Ctrl-C: this process decides (a training run drops its
    # replays and plays them again on resume; a command stops and keeps what is
    # already cached).
    pool = ProcessPoolExecutor(
        workers, mp_context=mp.get_context("spawn"), initializer=_ignore_interrupts
    )
    try:
        futures = [pool.submit(_play, preset, path, episodes, seed) for path in snapshots]
        for i, future in enumerate(futures):
            results.append(future.result())
            if on_episode is not None:
                for episode in results[-1]:
                    on_episode(i, episode)
            if on_policy is not None:
                on_policy(i, results[-1])
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        for process in list(getattr(pool, "_processes", {}).values()):
            process.terminate()  # a replay in progress is not worth waiting for
        raise
    pool.shutdown()
    return results


def _ignore_interrupts() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
