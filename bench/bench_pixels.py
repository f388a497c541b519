"""What ``--obs pixels`` costs on this machine: rendering, and training from frames.

* ``render``: env steps per second of Ant-v5 with an 84x84 frame from the tracking
  camera after every step (random actions), for 1 copy and 2 copies in one process
  (the sync engine, which pixel runs use), and for 2 processes of 1 copy each (what
  two cores could render side by side). Without rendering, for comparison.
* ``train``: ``v2f train ant --obs pixels`` for ``--iterations`` iterations of
  ``--num-envs`` x ``--num-steps``, whole iterations timed from the run log
  (rollout with rendering, the CNN's batched pass, the PPO update); from that, the
  hours a 1M-step run would take at the same rate.

    python -m bench.bench_pixels            # JSON to bench/results/pixels.json
    python -m bench.bench_pixels --quick    # smoke

Headless rendering takes ``MUJOCO_GL=egl EGL_PLATFORM=surfaceless`` (set by v2f
where the user has not set them). ``--device`` picks where the CNN runs.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.results_io import write_results

RESULTS = Path(__file__).parent / "results" / "pixels.json"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m bench.bench_pixels", description=__doc__)
    p.add_argument("--steps", type=int, default=300, help="env steps per render measurement")
    p.add_argument("--iterations", type=int, default=2)
    p.add_argument("--num-envs", type=int, default=2)
    p.add_argument("--num-steps", type=int, default=256)
    p.add_argument("--device", default="cpu")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--out", type=Path, default=RESULTS)
    return p.parse_args(argv)


def render_rate(copies: int, steps: int, pixels: bool = True) -> float:
    """Env steps per second (each with a frame when ``pixels``) of ``copies`` copies."""
    from v2f_cli.envs.presets import get_preset
    from v2f_cli.envs.vector import PixelVectorEnv, VectorRewardEnv

    preset = get_preset("ant")
    env = PixelVectorEnv(preset, copies, 1) if pixels else VectorRewardEnv(preset, copies)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    space = env.single_action_space
    env.step(rng.uniform(space.low, space.high, (copies, *space.shape)))  # warm up the GL
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(rng.uniform(space.low, space.high, (copies, *space.shape)))
    rate = copies * steps / (time.perf_counter() - t0)
    env.close()
    return rate


def _render_worker(steps: int, out: mp.Queue) -> None:
    out.put(render_rate(1, steps))


def two_processes(steps: int) -> float:
    """Frames per second of 2 processes of 1 copy each, summed."""
    ctx = mp.get_context("spawn")
    queue: mp.Queue = ctx.Queue()
    procs = [ctx.Process(target=_render_worker, args=(steps, queue)) for _ in range(2)]
    for p in procs:
        p.start()
    rates = [queue.get() for _ in procs]
    for p in procs:
        p.join()
    return float(sum(rates))


def train_rate(args: argparse.Namespace) -> dict:
    from v2f_cli.config import build_config
    from v2f_cli.learn import records as rec
    from v2f_cli.learn.session import StopFlag, run_training, start_run
    from v2f_cli.registry.mcap_log import read_log

    cfg = build_config(
        {
            "env": "ant",
            "algo": "ppo",
            "obs": "pixels",
            "device": args.device,
            "num_envs": args.num_envs,
            "num_steps": args.num_steps,
            "steps": args.iterations * args.num_envs * args.num_steps,
            "ppo": {"num_minibatches": max(1, args.num_envs * args.num_steps // 64)},
        }
    )
    with tempfile.TemporaryDirectory() as runs:
        folder, trainer = start_run(cfg, Path(runs))
        t0 = time.perf_counter()
        run_training(folder, trainer, None, StopFlag())
        whole = time.perf_counter() - t0
        updates = [m.data for m in read_log(folder.log_path, [rec.TOPIC_UPDATE])]
    rates = [u["steps_per_second"] for u in updates]
    median = statistics.median(rates)
    return {
        "setting": {
            "num_envs": args.num_envs,
            "num_steps": args.num_steps,
            "iterations": args.iterations,
            "minibatch": 64,
            "device": args.device,
        },
        "steps_per_second_per_iteration": rates,
        "steps_per_second_median": median,
        "process_seconds": whole,
        "hours_for_1M_steps": 1_000_000 / median / 3600,
    }


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    if args.quick:
        args.steps, args.iterations, args.num_steps = 30, 1, 32
    from v2f_cli.envs.pixels import configure_rendering

    rendering = configure_rendering()
    result = {
        "machine": {"platform": platform.platform(), "cpus": mp.cpu_count()},
        "rendering": rendering,
        "render_steps_per_second": {
            "state only, 1 copy (no frames)": render_rate(1, args.steps, pixels=False),
            "1 copy": render_rate(1, args.steps),
            "2 copies, one process (sync engine)": render_rate(2, args.steps),
            "2 processes x 1 copy": two_processes(args.steps),
        },
        "train": train_rate(args),
    }
    for name, rate in result["render_steps_per_second"].items():
        print(f"{name}: {rate:.1f} steps/s")
    t = result["train"]
    print(
        f"training from pixels ({args.num_envs} x {args.num_steps}, {args.device}): "
        f"{t['steps_per_second_median']:.1f} env-steps/s, so 1M steps in "
        f"{t['hours_for_1M_steps']:.1f} h"
    )
    write_results(args.out, result)
    print(f"written to {args.out}")


if __name__ == "__main__":
    main()
