"""How fast EnvPool steps Ant-v5 with no Python between the steps, against the ceiling.

Issue 16's target puts the rollout at 85% of the 2-process raw stepping ceiling
(one Gymnasium Ant-v5 per core, :func:`bench.bench_throughput.stepping_ceiling`).
This bench asks how much of that ceiling EnvPool itself reaches, with the same
uniform random actions and nothing else on the main thread:

* ``gym_1proc`` / ``gym_2proc``: the ceiling's own steppers, one process and two;
* ``pool_1thread``: one EnvPool of 8 copies on 1 thread, sync (``batch_size`` 8);
* ``pool_2threads``: the same pool on 2 threads, the envpool engine's setting;
* ``pool_async``: 8 copies on 2 threads, ``batch_size`` 4, each half sent back as
  soon as it arrives (the envpool-async engine's pattern, actions precomputed);
* ``pool_2proc``: two processes, each one EnvPool of 4 copies on 1 thread.

Steps per second over ``--seconds`` each, medians of ``--reps``; JSON to
bench/results/pool_scaling.json.

    python -m bench.bench_pool_scaling
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import time
from pathlib import Path

import numpy as np

from bench.results_io import write_results

RESULTS = Path(__file__).parent / "results" / "pool_scaling.json"


def _pool(num_envs: int, threads: int, batch: int):
    import envpool

    from v2f_cli.envs.pooled import NO_TIME_LIMIT, RawPool
    from v2f_cli.envs.presets import get_preset

    preset = get_preset("ant")
    kwargs = dict(preset.envpool.kwargs)
    kwargs["max_episode_steps"] = NO_TIME_LIMIT
    pool = envpool.make(
        preset.envpool.task_id,
        env_type="gymnasium",
        num_envs=num_envs,
        batch_size=batch,
        num_threads=threads,
        seed=0,
        **kwargs,
    )
    return RawPool(pool, preset.envpool.info_keys or preset.info_keys)


def _actions(num_envs: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, size=(512, num_envs, 8)).astype(np.float32)


def pool_rate(num_envs: int, threads: int, seconds: float) -> float:
    """Sync stepping: send every copy, wait for every copy; a fallen copy is reset."""
    raw = _pool(num_envs, threads, num_envs)
    ids = np.arange(num_envs)
    raw.reset(ids)
    raw.recv()
    actions = _actions(num_envs)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for a in actions[:64]:
            raw.send(a, ids)
            got = raw.recv()
            steps += num_envs
            if got.terminated.any():
                raw.reset(got.env_id[got.terminated])
                raw.recv()
    return steps / (time.perf_counter() - t0)


def pool_async_rate(num_envs: int, threads: int, seconds: float) -> float:
    """Half the copies in flight while the other half is sent back (no resets: Ant's
    random flailing rarely falls, and a fallen copy keeps stepping, as cheap)."""
    half = num_envs // 2
    raw = _pool(num_envs, threads, half)
    raw.reset(np.arange(num_envs))
    raw.recv()
    raw.recv()
    actions = _actions(num_envs)
    raw.send(actions[0, :half], np.arange(half))
    raw.send(actions[0, half:], np.arange(half, num_envs))
    steps, k, t0 = 0, 1, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(128):
            got = raw.recv()
            steps += len(got.env_id)
            raw.send(actions[k % len(actions), got.env_id], got.env_id)
            k += 1
    return steps / (time.perf_counter() - t0)


def _pool_proc(seconds: float, barrier, results) -> None:
    barrier.wait()
    results.put(pool_rate(4, 1, seconds))


def pool_processes(processes: int, seconds: float) -> float:
    ctx = mp.get_context("fork")
    barrier, results = ctx.Barrier(processes), ctx.Queue()
    procs = [
        ctx.Process(target=_pool_proc, args=(seconds, barrier, results)) for _ in range(processes)
    ]
    for p in procs:
        p.start()
    rates = [results.get() for _ in procs]
    for p in procs:
        p.join()
    return sum(rates)


def main(argv: list[str] | None = None) -> dict:
    from bench.bench_throughput import stepping_ceiling

    p = argparse.ArgumentParser(prog="python -m bench.bench_pool_scaling", description=__doc__)
    p.add_argument("--seconds", type=float, default=4.0)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--out", type=Path, default=RESULTS)
    args = p.parse_args(argv)
    cases = {
        "gym_1proc": lambda: stepping_ceiling(1, args.seconds, 0)["steps_per_second"],
        "gym_2proc": lambda: stepping_ceiling(2, args.seconds, 0)["steps_per_second"],
        "pool_1thread": lambda: pool_rate(8, 1, args.seconds),
        "pool_2threads": lambda: pool_rate(8, 2, args.seconds),
        "pool_async": lambda: pool_async_rate(8, 2, args.seconds),
        "pool_2proc": lambda: pool_processes(2, args.seconds),
    }
    runs: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.reps):  # the cases alternate, so drift hits them alike
        for name, case in cases.items():
            runs[name].append(case())
    medians = {name: statistics.median(r) for name, r in runs.items()}
    ceiling = medians["gym_2proc"]
    for name, rate in medians.items():
        print(f"{name:14s} {rate:7.0f} steps/s  {rate / ceiling:5.0%} of the 2-process ceiling")
    record = {
        "benchmark": "EnvPool's raw stepping of Ant-v5 against the 2-process ceiling",
        "settings": {"seconds": args.seconds, "reps": args.reps, "actions": "uniform random"},
        "steps_per_second": medians,
        "runs": runs,
        "share_of_ceiling": {name: rate / ceiling for name, rate in medians.items()},
    }
    write_results(args.out, record)
    print(f"wrote {args.out}")
    return record


if __name__ == "__main__":
    main()
