"""AOLS cost per segment: what the learner pays at each segment end and start.

One AOLS step is what the trainer does around a segment boundary: give AOLS the
measured vector (``add_solution``), ask for the next weight inside a phase's
region (``next_weight``, which derives corner weights, the LP bounds and the
improvements) and log its state (``summary``). S is drawn on the positive unit
sphere (every point in the CCS: the worst case), explored at random weights.
The share of an iteration uses the measured Ant iteration time at the default
settings (8 x 2048 steps), passed in or read from bench/results/throughput.json.

    python -m bench.bench_aols
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from bench.results_io import write_results
from v2f_cli.ccs.aols import AOLS
from v2f_cli.ccs.region import dominance_region

RESULTS = Path(__file__).parent / "results" / "aols.json"
THROUGHPUT = Path(__file__).parent / "results" / "throughput.json"
SIZES = (10, 50, 100, 300)
OBJECTIVES = (2, 3, 4, 6)
#: A default Ant iteration (16384 steps) at the ~2.3k steps/s measured before any
#: speed work; replaced by the throughput benchmark's figure when it exists.
FALLBACK_ITERATION_SECONDS = 16384 / 2300


def build(n_points: int, n_objectives: int, seed: int = 0) -> AOLS:
    rng = np.random.default_rng(seed)
    values = np.abs(rng.normal(size=(n_points, n_objectives)))
    values /= np.linalg.norm(values, axis=1, keepdims=True)
    aols = AOLS(n_objectives, epsilon=1e-3, v_max=np.full(n_objectives, 1.2))
    for v in values:
        aols.add_solution(rng.dirichlet(np.ones(n_objectives)), v)
    return aols


def one_step(aols: AOLS, rng: np.random.Generator, objective: int) -> None:
    n = aols.n_objectives
    v = np.abs(rng.normal(size=n))
    aols.add_solution(rng.dirichlet(np.ones(n)), v / np.linalg.norm(v))
    aols.set_region(dominance_region(objective, n))
    aols.next_weight()
    aols.summary()


def iteration_seconds(override: float | None) -> tuple[float, str]:
    if override is not None:
        return override, "given"
    if THROUGHPUT.exists():
        # The fastest engine's iterations: the shortest iteration is the strictest share.
        data = json.loads(THROUGHPUT.read_text())
        variant = data.get("summary", {}).get("fastest_v2f_variant", "sync:1")
        runs = data["raw"]["v2f"].get(variant, [])
        if runs:
            sps = float(np.median([r["iteration_steps_per_second"] for r in runs]))
            return 16384 / sps, f"bench/results/throughput.json ({variant}, iterations)"
    return FALLBACK_ITERATION_SECONDS, "fallback 2.3k steps/s"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description="AOLS cost per segment")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--iteration-seconds", type=float, default=None)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    it_s, source = iteration_seconds(args.iteration_seconds)
    rows = []
    print(f"{'I':>3} {'|S|':>5} {'median ms':>10} {'share of one iteration':>24}")
    for n_obj in OBJECTIVES:
        for n_pts in SIZES:
            times = []
            for r in range(args.repeats):
                aols = build(n_pts, n_obj, seed=r)
                rng = np.random.default_rng(100 + r)
                t = time.perf_counter()
                one_step(aols, rng, objective=r % n_obj)
                times.append(time.perf_counter() - t)
            ms = 1000 * float(np.median(times))
            share = ms / 1000 / it_s
            rows.append({"n_objectives": n_obj, "n_points": len(aols.members), "median_ms": ms,
                         "share_of_iteration": share})  # fmt: skip
            print(f"{n_obj:>3} {len(aols.members):>5} {ms:>10.1f} {100 * share:>23.2f}%")
    results = {"iteration_seconds": it_s, "iteration_seconds_source": source, "rows": rows}
    write_results(args.out, results)
    print(f"(one iteration = {it_s:.2f} s, from {source}); wrote {args.out}")
    return results


if __name__ == "__main__":
    main()
