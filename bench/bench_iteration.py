"""Where one PPO_CCS iteration on Ant goes, per engine: stepping alone, the rollout, the update.

For each engine, with the paper's shape (8 copies x 2048 steps, 32 minibatches of
512, 10 epochs, 64-64 MLPs, a 4-head critic):

* ``stepping``: the engine's ``step`` with uniform random actions and nothing
  else, the most a rollout through it could reach;
* ``rollout``: ``RolloutCollector.collect`` (actor sampling, observation
  normalisation, reward scaling, bookkeeping, the batched log-prob and value
  pass), the real code of an iteration, timed on the second rollout after a
  reset, which goes on with the first one's episodes as training does;
  ``rollout_fresh`` is the first, from fresh episodes (kept to check that the
  two agree: on 2026-12-15 they did, 87% and 90% of the ceiling for both);
* ``update``: ``ppo_update`` on that rollout (engine-independent);
* ``ceiling``: the throughput bench's raw stepping ceiling (one Gymnasium Ant-v5
  per core, random actions), measured in the same repetition, so that the
  rollout's share of it is not thrown off by the machine's drift between
  benches (issue 16's target: the rollout at 85% of it).

The rollout's actor is untrained, with ``--log-std`` as its initial log std
(default: ``v2f train``'s, -1; figures before that option were measured at 0, whose
noisier actions make the ant flail harder and each MuJoCo step cost more).

It explains the throughput benchmark: an iteration is rollout + GAE + update, and
on-policy PPO cannot overlap the update with the next rollout. Medians over
``--reps``; JSON to bench/results/iteration.json.

    python -m bench.bench_iteration
    python -m bench.bench_iteration --num-steps 128 --reps 1     # smoke
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from bench.results_io import write_results
from v2f_cli.config import TrainConfig

RESULTS = Path(__file__).parent / "results" / "iteration.json"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m bench.bench_iteration", description=__doc__)
    p.add_argument("--engines", default="envpool,envpool-async,sync")
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--num-steps", type=int, default=2048)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--ceiling-seconds", type=float, default=5.0)
    p.add_argument(
        "--log-std",
        type=float,
        default=TrainConfig.model_fields["log_std_init"].default,
        help="The actor's initial log std: how hard the untrained ant flails, which "
        "changes what a MuJoCo step costs (default: v2f train's, %(default)s).",
    )
    p.add_argument("--out", type=Path, default=RESULTS)
    return p.parse_args(argv)


def time_stepping(env, steps: int, rng: np.random.Generator) -> float:
    space = env.single_action_space
    env.reset(seed=0)
    actions = rng.uniform(space.low, space.high, size=(steps, env.num_envs, *space.shape))
    actions = actions.astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return time.perf_counter() - t0


def ceiling_rate(args) -> float:
    """The 2-core raw stepping ceiling now (bench_throughput's measurement)."""
    import os

    from bench.bench_throughput import stepping_ceiling

    return stepping_ceiling(os.cpu_count() or 1, args.ceiling_seconds, 0)["steps_per_second"]


def measure(engine: str, args) -> dict:
    import torch

    from v2f_cli.config import PPOConfig
    from v2f_cli.envs.engine import make_vector_env
    from v2f_cli.envs.presets import get_preset
    from v2f_cli.learn.gae import per_objective_gae
    from v2f_cli.learn.networks import ActorCritic
    from v2f_cli.learn.normalize import ObsNormalizer
    from v2f_cli.learn.ppo import RolloutBatch, make_optimizer, ppo_update
    from v2f_cli.learn.rollout import RolloutCollector

    torch.set_num_threads(1)
    torch.manual_seed(0)
    preset = get_preset("ant")
    env = make_vector_env(preset, args.num_envs, engine)
    obs_dim = env.obs_dim
    act_dim = env.single_action_space.shape[0]
    model = ActorCritic(obs_dim, act_dim, preset.n_objectives, log_std_init=args.log_std)
    collector = RolloutCollector(env, ObsNormalizer(obs_dim), args.num_steps)
    batch_size = args.num_envs * args.num_steps
    cfg = PPOConfig(num_minibatches=max(1, batch_size // 512))
    optimizer = make_optimizer(model, cfg)
    gen = torch.Generator().manual_seed(0)
    weight = torch.full((preset.n_objectives,), 1.0 / preset.n_objectives)
    rng = np.random.default_rng(0)
    out: dict[str, list[float]] = {
        "stepping": [],
        "rollout_fresh": [],
        "rollout": [],
        "gae": [],
        "update": [],
    }
    ceilings: list[float] = []
    try:
        for _ in range(args.reps):
            ceilings.append(ceiling_rate(args))
            out["stepping"].append(time_stepping(env, args.num_steps, rng))
            collector.start(0)
            t0 = time.perf_counter()
            collector.collect(model, np.ones(preset.n_objectives))
            out["rollout_fresh"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()  # the next rollout goes on with the same episodes
            roll = collector.collect(model, np.ones(preset.n_objectives))
            out["rollout"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            adv, ret = per_objective_gae(
                roll.rewards, roll.values, roll.next_values, roll.terminated, roll.done, 0.99, 0.95
            )
            out["gae"].append(time.perf_counter() - t0)
            flat = RolloutBatch(
                obs=roll.obs.reshape(batch_size, -1),
                actions=roll.actions.reshape(batch_size, -1),
                logprobs=roll.logprobs.reshape(batch_size),
                advantages=adv.reshape(batch_size, -1),
                returns=ret.reshape(batch_size, -1),
                values=roll.values.reshape(batch_size, -1),
            )
            t0 = time.perf_counter()
            ppo_update(model, optimizer, flat, weight, cfg, gen)
            out["update"].append(time.perf_counter() - t0)
    finally:
        env.close()
    med = {k: statistics.median(v) for k, v in out.items()}
    iteration = med["rollout"] + med["gae"] + med["update"]
    shares = [batch_size / r / c for r, c in zip(out["rollout"], ceilings, strict=True)]
    return {
        "seconds": med,
        "raw_seconds": out,
        "ceiling_steps_per_second": ceilings,
        "rollout_vs_ceiling": statistics.median(shares),
        "rollout_vs_ceiling_per_rep": shares,
        "fresh_rollout_vs_ceiling": statistics.median(
            batch_size / r / c for r, c in zip(out["rollout_fresh"], ceilings, strict=True)
        ),
        "stepping_steps_per_second": batch_size / med["stepping"],
        "rollout_steps_per_second": batch_size / med["rollout"],
        "iteration_seconds": iteration,
        "iteration_steps_per_second": batch_size / iteration,
        "update_share": med["update"] / iteration,
    }


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    results = {}
    from bench.bench_throughput import engine_available

    for engine in [e for e in args.engines.split(",") if engine_available(e)]:
        r = measure(engine, args)
        results[engine] = r
        s = r["seconds"]
        print(
            f"{engine:8s} stepping {r['stepping_steps_per_second']:6.0f} steps/s | rollout "
            f"{s['rollout']:.2f} s ({r['rollout_steps_per_second']:.0f} steps/s) | gae "
            f"{s['gae'] * 1000:.0f} ms | update {s['update']:.2f} s | iteration "
            f"{r['iteration_steps_per_second']:.0f} steps/s | rollout at "
            f"{r['rollout_vs_ceiling']:.0%} of the ceiling (median of per-rep shares; "
            f"{r['fresh_rollout_vs_ceiling']:.0%} for the first rollout after a reset)"
        )
    record = {
        "benchmark": "iteration breakdown, PPO_CCS on Ant-v5",
        "settings": {
            "num_envs": args.num_envs,
            "num_steps": args.num_steps,
            "reps": args.reps,
            "log_std_init": args.log_std,
        },
        "engines": results,
    }
    write_results(args.out, record)
    print(f"wrote {args.out}")
    return record


if __name__ == "__main__":
    main()
