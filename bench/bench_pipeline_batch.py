"""The envpool-async engine's rollout speed by batch size: how many of the copies each
EnvPool ``recv`` hands back before Python computes their next actions.

Ant-v5, 8 copies on 2 EnvPool threads, an untrained actor at v2f train's initial log
std, rollouts of ``--num-steps`` per copy going on with the same episodes; for each
batch size the best of ``--rollouts`` rollouts, the sizes alternating over
``--reps`` rounds; medians to bench/results/pipeline_batch.json. Every batch size
stores the same numbers (tests/test_envs_pipelined.py); the default is
:func:`v2f_cli.envs.pooled.pipeline_batch`.

    python -m bench.bench_pipeline_batch
    python -m bench.bench_pipeline_batch --batches 4,6 --reps 1 --rollouts 1   # smoke
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from bench.results_io import write_results
from v2f_cli.config import TrainConfig
from v2f_cli.envs.pooled import PipelinedEnvPool, pipeline_batch
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn.networks import ActorCritic
from v2f_cli.learn.normalize import ObsNormalizer
from v2f_cli.learn.rollout import RolloutCollector

RESULTS = Path(__file__).parent / "results" / "pipeline_batch.json"
NUM_ENVS, THREADS = 8, 2


def rollout_rate(batch: int, num_steps: int, rollouts: int) -> float:
    preset = get_preset("ant")
    env = PipelinedEnvPool(preset, NUM_ENVS, THREADS, batch=batch)
    torch.manual_seed(0)
    log_std = TrainConfig.model_fields["log_std_init"].default
    model = ActorCritic(env.obs_dim, env.single_action_space.shape[0], 4, log_std_init=log_std)
    collector = RolloutCollector(env, ObsNormalizer(env.obs_dim), num_steps)
    collector.start(0)
    collector.collect(model, np.ones(4))  # warm-up; the timed ones go on with its episodes
    walls = []
    for _ in range(rollouts):
        t0 = time.perf_counter()
        collector.collect(model, np.ones(4))
        walls.append(time.perf_counter() - t0)
    env.close()
    return NUM_ENVS * num_steps / min(walls)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(prog="python -m bench.bench_pipeline_batch", description=__doc__)
    p.add_argument("--batches", default="3,4,5,6,7")
    p.add_argument("--num-steps", type=int, default=512)
    p.add_argument("--rollouts", type=int, default=5)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--out", type=Path, default=RESULTS)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    batches = [int(b) for b in args.batches.split(",")]
    runs: dict[int, list[float]] = {b: [] for b in batches}
    for _ in range(args.reps):
        for b in batches:
            runs[b].append(rollout_rate(b, args.num_steps, args.rollouts))
    medians = {b: statistics.median(r) for b, r in runs.items()}
    default = pipeline_batch(NUM_ENVS, THREADS)
    for b, rate in medians.items():
        mark = "  (the default)" if b == default else ""
        print(f"batches of {b} of {NUM_ENVS}: {rate:6.0f} steps/s{mark}")
    record = {
        "benchmark": "envpool-async rollout by batch size, Ant-v5",
        "settings": vars(args) | {"out": str(args.out), "num_envs": NUM_ENVS, "threads": THREADS},
        "default_batch": default,
        "steps_per_second": {str(b): r for b, r in medians.items()},
        "runs": {str(b): r for b, r in runs.items()},
    }
    write_results(args.out, record)
    print(f"wrote {args.out}")
    return record


if __name__ == "__main__":
    main()
