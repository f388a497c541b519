"""`make bench`: every benchmark, each writing JSON into bench/results/.

Pass --quick for a smoke run (small sizes, results to a temporary folder so the
committed ones stay); the figures in docs/BENCHMARKS.md come from the full run
on an otherwise idle machine.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from bench import (
    bench_aols,
    bench_ccs,
    bench_log,
    bench_pixels,
    bench_replays,
    bench_startup,
    bench_sweep,
)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    from bench import bench_iteration, bench_pipeline_batch, bench_pool_scaling, bench_throughput

    out = Path(tempfile.mkdtemp(prefix="v2f-bench-quick-")) if quick else None

    def to(name: str) -> list[str]:
        return ["--out", str(out / name)] if quick else []

    print("== start-up time of the read-only commands ==")
    bench_startup.main((["--quick"] if quick else []) + to("startup.json"))
    print("\n== throughput: v2f against Stable-Baselines3 and the raw stepping ceiling ==")
    small = ["--iterations", "1", "--reps", "1", "--num-steps", "256"]
    shape = ["--iterations", "5", "--sb3-threads", "1"]  # the paper's shape, 8 x 2048
    bench_throughput.main((small if quick else shape) + to("throughput.json"))
    print("\n== throughput at the default shape (8 copies x 512 steps, minibatches of 512) ==")
    default = ["--num-steps", "512", "--sb3-threads", "1"]
    default += ["--iterations", "1", "--reps", "1"] if quick else ["--iterations", "20"]
    bench_throughput.main(default + to("throughput_default.json"))
    print("\n== throughput at RL Zoo's shape (1 copy x 2048 steps, minibatches of 64) ==")
    zoo = ["--num-envs", "1", "--num-steps", "2048", "--minibatch-size", "64", "--sb3-threads", "1"]
    zoo += ["--iterations", "1", "--reps", "1"] if quick else ["--iterations", "20"]
    bench_throughput.main(zoo + to("throughput_zoo.json"))
    print("\n== one iteration, per engine: stepping, rollout, update ==")
    small = ["--num-steps", "256", "--reps", "1", "--ceiling-seconds", "1"]
    bench_iteration.main((small if quick else []) + to("iteration.json"))
    default = ["--num-steps", "512"] + (["--reps", "1", "--ceiling-seconds", "1"] if quick else [])
    bench_iteration.main(default + to("iteration_default.json"))
    print("\n== EnvPool's own stepping against the ceiling ==")
    bench_pool_scaling.main(
        (["--seconds", "0.5", "--reps", "1"] if quick else []) + to("pool_scaling.json")
    )
    print("\n== the envpool-async rollout by batch size ==")
    small = ["--batches", "4,6", "--reps", "1", "--rollouts", "1", "--num-steps", "64"]
    bench_pipeline_batch.main((small if quick else []) + to("pipeline_batch.json"))
    print("\n== the end of a PPO_CCS run: replays, serial and in worker processes ==")
    small = ["--policies", "4", "--episodes", "1", "--reps", "1"]
    bench_replays.main((small if quick else []) + to("replays.json"))
    print("\n== CCS engine ==")
    bench_ccs.main(to("ccs.json"))
    print("\n== AOLS per segment ==")
    bench_aols.main((["--repeats", "1"] if quick else []) + to("aols.json"))
    print("\n== run log ==")
    bench_log.main((["--iterations", "30"] if quick else []) + to("log.json"))
    print("\n== v2f sweep on Ray: start-up, and 4 trials as a sweep against one by one ==")
    bench_sweep.main((["--quick"] if quick else []) + to("sweep.json"))
    print("\n== --obs pixels: rendering at 84x84 and training from frames ==")
    bench_pixels.main((["--quick"] if quick else []) + to("pixels.json"))
    if quick:
        print(f"\nquick results in {out}")


if __name__ == "__main__":
    main()
