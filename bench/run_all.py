"""`make bench`: every benchmark, each writing JSON into bench/results/.

Pass --quick for a smoke run (small sizes); the figures in docs/BENCHMARKS.md
come from the full run on an otherwise idle machine.
"""

from __future__ import annotations

import sys

from bench import bench_aols, bench_ccs, bench_log


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    from bench import bench_iteration, bench_throughput

    print("== throughput: v2f against Stable-Baselines3 and the raw stepping ceiling ==")
    bench_throughput.main(
        ["--iterations", "1", "--reps", "1", "--num-steps", "256"] if quick else []
    )
    print("\n== one iteration, per engine: stepping, rollout, update ==")
    bench_iteration.main(["--num-steps", "256", "--reps", "1"] if quick else [])
    print("\n== CCS engine ==")
    bench_ccs.main()
    print("\n== AOLS per segment ==")
    bench_aols.main(["--repeats", "1"] if quick else [])
    print("\n== run log ==")
    bench_log.main(["--iterations", "30"] if quick else [])


if __name__ == "__main__":
    main()
