"""Training throughput on Ant-v5: v2f PPO_CCS (each engine) against Stable-Baselines3 PPO
and against the raw stepping ceiling of the machine.

In one process, alternating over repetitions so that slow drifts of the machine hit
every contestant alike, each repetition runs:

* v2f PPO_CCS with the paper's settings (8 copies x 2048 steps, 32 minibatches of
  512, 10 epochs, 64-64 tanh MLPs, a 4-headed critic, AOLS at every segment end),
  once per variant ``engine:torch_threads``, through the trainer API exactly as
  ``v2f train`` runs it (run folder, MCAP log, checkpoints, snapshots included), at
  v2f's defaults otherwise: the replays that value and select S's members are part
  of its wall time (``replay_steps`` says how many it played; SB3 has none);
* Stable-Baselines3 PPO with the same sizes: DummyVecEnv of 8 Ant-v5 (the preset's
  kwargs), Monitor on each copy, VecNormalize on observations only (v2f normalises
  observations too), n_steps 2048, batch_size 512, n_epochs 10, net_arch 64-64,
  and v2f's initial log std (``--log-std``; SB3's own default is 0, v2f's -1, and
  the less its untrained ant flails the less a MuJoCo step costs: runs before this
  option gave SB3 its 0 and v2f its -1);
* the ceiling: ``nproc`` processes (one per core) each stepping its own Ant-v5 with
  random actions as fast as it can; their summed steps/s is what the cores can
  simulate with no learning at all. One process alone is measured too.

Steps/s is env steps over the whole wall time of training (rollouts, updates, AOLS,
logging, checkpoints), not counting building the learner. The medians over the
repetitions, the per-repetition ratios and machine facts go to
bench/results/throughput.json. Run it on an otherwise idle machine: the load
average at start and end is recorded so that a contended run can be recognised.

    python -m bench.bench_throughput                     # the real measurement
    python -m bench.bench_throughput --iterations 1 --reps 1 --num-steps 256   # smoke
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.results_io import write_results

RESULTS = Path(__file__).parent / "results" / "throughput.json"
DEFAULT_VARIANTS = "ppo-ccs:envpool:1,ppo:envpool:1,ppo-ccs:envpool-async:1,ppo:envpool-async:1"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    from v2f_cli.config import TrainConfig

    p = argparse.ArgumentParser(prog="python -m bench.bench_throughput", description=__doc__)
    p.add_argument("--iterations", type=int, default=3, help="PPO iterations per run.")
    p.add_argument("--reps", type=int, default=3, help="Alternating repetitions.")
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--num-steps", type=int, default=2048, help="Steps per copy per iteration.")
    p.add_argument("--minibatch-size", type=int, default=512)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument(
        "--variants",
        default=DEFAULT_VARIANTS,
        help=(
            "v2f runs as [algo:]engine:torch_threads, comma-separated; algo ppo-ccs (the "
            "default) or ppo (on the env reward) (default: %(default)s)."
        ),
    )
    p.add_argument("--workers", type=int, default=2, help="engine_workers: EnvPool threads.")
    p.add_argument(
        "--sb3-threads",
        default="1,default",
        help=(
            "torch threads for the SB3 runs, comma-separated; 'default' is torch's own "
            "default, as a user gets it (default: %(default)s). v2f is compared with the "
            "faster SB3 of each repetition."
        ),
    )
    p.add_argument("--no-sb3", action="store_true", help="Skip Stable-Baselines3.")
    p.add_argument("--ceiling-seconds", type=float, default=5.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--log-std",
        type=float,
        default=TrainConfig.model_fields["log_std_init"].default,
        help="The actor's initial log std, for v2f and SB3 alike (default: v2f train's). "
        "It sets how hard the untrained ant flails, and so what a MuJoCo step costs: "
        "8,013 against 6,709 steps/s for v2f's rollout at -1 and at 0.",
    )
    p.add_argument("--out", type=Path, default=RESULTS)
    return p.parse_args(argv)


# ---- v2f ---------------------------------------------------------------------------------


def engine_available(engine: str) -> bool:
    """False, with a note, for the envpool engine where it cannot run (no fast extra)."""
    from v2f_cli.envs.pooled import envpool_mismatch

    problem = envpool_mismatch() if engine.startswith("envpool") else None
    if problem is not None:
        print(f"skipping the envpool engine: {problem}")
    return problem is None


def run_v2f(args, algo: str, engine: str, threads: int) -> dict:
    from v2f_cli.config import build_config
    from v2f_cli.learn.records import TOPIC_UPDATE
    from v2f_cli.learn.session import StopFlag, run_training, start_run
    from v2f_cli.registry.mcap_log import read_log

    batch = args.num_envs * args.num_steps
    settings = {
        "env": "ant",
        "algo": algo,
        "steps": args.iterations * batch,
        "num_envs": args.num_envs,
        "num_steps": args.num_steps,
        "seed": args.seed,
        "torch_threads": threads,
        "engine": engine,
        "engine_workers": args.workers,
        "ppo": {"epochs": args.epochs, "num_minibatches": max(1, batch // args.minibatch_size)},
        "log_std_init": args.log_std,
    }
    if algo == "ppo":
        settings["objective"] = "env"
    cfg = build_config(settings)
    with tempfile.TemporaryDirectory(prefix="v2f-bench-") as tmp:
        folder, trainer = start_run(cfg, Path(tmp))
        t0 = time.perf_counter()
        result = run_training(folder, trainer, None, StopFlag())
        wall = time.perf_counter() - t0
        updates = [m.data for m in read_log(folder.log_path, [TOPIC_UPDATE])]
        replay_steps = folder.load().totals.replay_steps
    if result.status != "finished":
        raise RuntimeError(f"v2f run ended {result.status}")
    steps = cfg.iterations * cfg.batch_size
    iter_wall = sum(u["wall_seconds"] for u in updates)
    return {
        "steps": steps,
        "wall_seconds": wall,
        "steps_per_second": steps / wall,  # the replays that steer PPO_CCS included
        "iteration_steps_per_second": steps / iter_wall,
        "replay_steps": replay_steps,
    }


# ---- Stable-Baselines3 -------------------------------------------------------------------


def run_sb3(args, threads: int) -> dict:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from v2f_cli.envs.presets import get_preset

    preset = get_preset("ant")
    torch.set_num_threads(threads)

    def make():
        return Monitor(gym.make(preset.gym_id, **preset.kwargs))

    venv = VecNormalize(DummyVecEnv([make] * args.num_envs), norm_obs=True, norm_reward=False)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.num_steps,
        batch_size=args.minibatch_size,
        n_epochs=args.epochs,
        policy_kwargs={"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "log_std_init": args.log_std},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    steps = args.iterations * args.num_envs * args.num_steps
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, progress_bar=False)
    wall = time.perf_counter() - t0
    venv.close()
    return {"steps": steps, "wall_seconds": wall, "steps_per_second": steps / wall}


# ---- the stepping ceiling ----------------------------------------------------------------


def _stepper(seconds: float, seed: int, barrier, results) -> None:
    import gymnasium as gym

    from v2f_cli.envs.presets import get_preset

    preset = get_preset("ant")
    env = gym.make(preset.gym_id, **preset.kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    space = env.action_space
    actions = rng.uniform(space.low, space.high, size=(4096, *space.shape)).astype(np.float32)
    barrier.wait()
    steps, t0 = 0, time.perf_counter()
    while True:
        for _ in range(256):
            _, _, term, trunc, _ = env.step(actions[steps % len(actions)])
            steps += 1
            if term or trunc:
                env.reset()
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            break
    results.put(steps / elapsed)


def stepping_ceiling(processes: int, seconds: float, seed: int) -> dict:
    ctx = mp.get_context("fork")
    barrier, results = ctx.Barrier(processes), ctx.Queue()
    procs = [
        ctx.Process(target=_stepper, args=(seconds, seed + k, barrier, results))
        for k in range(processes)
    ]
    for p in procs:
        p.start()
    rates = [results.get() for _ in procs]
    for p in procs:
        p.join()
    return {"processes": processes, "per_process": rates, "steps_per_second": sum(rates)}


# ---- the comparison ----------------------------------------------------------------------


def machine_info() -> dict:
    import gymnasium
    import mujoco
    import torch

    model = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "mujoco": mujoco.__version__,
    }
    for module in ("stable_baselines3", "envpool"):
        try:
            versions[module] = __import__(module).__version__
        except ImportError:
            versions[module] = None
    return {
        "cpu_model": model,
        "nproc": os.cpu_count(),
        "platform": platform.platform(),
        "torch_default_threads": torch.get_num_threads(),
        "versions": versions,
    }


def parse_variant(text: str) -> tuple[str, str, int]:
    """``[algo:]engine:threads`` as (algo, engine, threads); the algo defaults to ppo-ccs."""
    parts = text.split(":")
    if len(parts) == 2:
        parts.insert(0, "ppo-ccs")
    algo, engine, threads = parts
    return algo, engine, int(threads)


def median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    import torch

    info = machine_info()
    sb3_threads = sorted(
        {torch.get_num_threads() if t == "default" else int(t) for t in args.sb3_threads.split(",")}
    )
    variants = [parse_variant(v) for v in args.variants.split(",") if v]
    variants = [v for v in variants if engine_available(v[1])]
    if args.num_envs < 2:  # envpool-async steps some copies while the actor acts for the others
        variants = [v for v in variants if v[1] != "envpool-async"]
    nproc = os.cpu_count() or 1
    load_start = os.getloadavg()
    if load_start[0] > 0.5:
        print(f"warning: load average {load_start[0]:.2f} at start; timings are contended")

    v2f: dict[str, list[dict]] = {":".join(map(str, v)): [] for v in variants}
    sb3: dict[str, list[dict]] = {str(t): [] for t in sb3_threads}
    ceiling: list[dict] = []
    single: list[dict] = []
    tasks = [("v2f", v) for v in variants]
    tasks += [] if args.no_sb3 else [("sb3", t) for t in sb3_threads]
    tasks.append(("ceiling", None))
    for rep in range(args.reps):
        k = rep % len(tasks)  # rotate the order, so no contestant always runs first
        for kind, variant in tasks[k:] + tasks[:k]:
            if kind == "v2f":
                name = ":".join(map(str, variant))
                r = run_v2f(args, *variant)
                v2f[name].append(r)
                print(f"rep {rep}: v2f {name}  {r['steps_per_second']:8.0f} steps/s")
            elif kind == "sb3":
                r = run_sb3(args, variant)
                sb3[str(variant)].append(r)
                print(f"rep {rep}: SB3 PPO threads {variant} {r['steps_per_second']:8.0f} steps/s")
            else:
                c = stepping_ceiling(nproc, args.ceiling_seconds, args.seed)
                ceiling.append(c)
                single.append(stepping_ceiling(1, args.ceiling_seconds, args.seed))
                print(
                    f"rep {rep}: ceiling {nproc} processes {c['steps_per_second']:8.0f} steps/s "
                    f"(one process {single[-1]['steps_per_second']:.0f})"
                )

    sb3_best = (
        [max(runs[k]["steps_per_second"] for runs in sb3.values()) for k in range(args.reps)]
        if sb3 and not args.no_sb3
        else []
    )
    summary: dict[str, dict] = {}
    for name, runs in v2f.items():
        rates = [r["steps_per_second"] for r in runs]
        s = {
            "steps_per_second": median(rates),
            "vs_ceiling": median(
                [r / c["steps_per_second"] for r, c in zip(rates, ceiling, strict=True)]
            ),
        }
        if sb3_best:
            s["vs_sb3"] = median([r / b for r, b in zip(rates, sb3_best, strict=True)])
        summary[name] = s
    best = max(summary, key=lambda k: summary[k]["steps_per_second"])
    out = {
        "benchmark": "throughput",
        "settings": {
            "env": "Ant-v5 (include_cfrc_ext_in_observation=False)",
            "iterations": args.iterations,
            "reps": args.reps,
            "num_envs": args.num_envs,
            "num_steps": args.num_steps,
            "steps_per_run": args.iterations * args.num_envs * args.num_steps,
            "minibatch_size": args.minibatch_size,
            "epochs": args.epochs,
            "hidden": [64, 64],
            "engine_workers": args.workers,
            "sb3_torch_threads": sb3_threads,
            "sb3_wrappers": "Monitor per copy, DummyVecEnv, VecNormalize(norm_obs, no reward)",
            "ceiling_seconds": args.ceiling_seconds,
            "log_std_init": args.log_std,
        },
        "machine": info | {"load_average_start": load_start, "load_average_end": os.getloadavg()},
        "summary": {
            "v2f": summary,
            "fastest_v2f_variant": best,
            "sb3_steps_per_second": {
                t: median([r["steps_per_second"] for r in runs]) for t, runs in sb3.items() if runs
            },
            "sb3_best_steps_per_second": median(sb3_best) if sb3_best else None,
            "ceiling_steps_per_second": median([c["steps_per_second"] for c in ceiling]),
            "one_process_steps_per_second": median([c["steps_per_second"] for c in single]),
        },
        "raw": {"v2f": v2f, "sb3": sb3, "ceiling": ceiling, "one_process": single},
    }
    write_results(args.out, out)
    print(f"fastest v2f variant: {best}  {summary[best]['steps_per_second']:.0f} steps/s")
    for name, s in summary.items():
        extra = f"  v2f/SB3 {s['vs_sb3']:.2f}" if "vs_sb3" in s else ""
        print(
            f"  {name:26s} {s['steps_per_second']:8.0f} steps/s{extra}  "
            f"v2f/ceiling {s['vs_ceiling']:.2f}"
        )
    for t, rate in out["summary"]["sb3_steps_per_second"].items():
        print(f"  SB3 threads {t:3s}  {rate:8.0f} steps/s")
    print(f"  ceiling      {out['summary']['ceiling_steps_per_second']:8.0f} steps/s")
    print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    main(sys.argv[1:])
