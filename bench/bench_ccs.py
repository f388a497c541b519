"""Benchmark of the CCS engine: corner weights, the optimistic bound, pruning.

The design asks for exact corner weights in milliseconds for I <= 6 and a few hundred
vectors (at most 50 ms for I = 4, |S| = 100). Points are drawn on the positive part of
the unit sphere, so every one is in the CCS: the worst case for the number of corners.
Run ``python -m bench.bench_ccs``; results go to bench/results/ccs.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import scipy

from v2f_cli.ccs.bound import bounds_at, optimistic_bound
from v2f_cli.ccs.corners import corner_weights, scalarised_max
from v2f_cli.ccs.prune import ccs_indices

SIZES = (10, 50, 100, 300)
OBJECTIVES = (2, 3, 4, 6)
RESULTS = Path(__file__).parent / "results" / "ccs.json"


def sphere_points(n: int, n_objectives: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    p = np.abs(rng.normal(size=(n, n_objectives)))
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def timed(fn, repeats: int) -> tuple[float, float]:
    """(median, min) wall time in ms over ``repeats`` calls, after one warm-up."""
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return float(np.median(times)), float(np.min(times))


def bench_corners(repeats: int = 7) -> list[dict]:
    rows = []
    for n_obj in OBJECTIVES:
        for n in SIZES:
            S = sphere_points(n, n_obj, seed=n * 10 + n_obj)
            corners = corner_weights(S)
            med, best = timed(lambda S=S: corner_weights(S), repeats)
            rows.append(
                {"n_objectives": n_obj, "n_points": n, "n_corners": len(corners),
                 "median_ms": med, "min_ms": best}
            )  # fmt: skip
    return rows


def bench_bound(n_explored: int = 20, repeats: int = 7) -> list[dict]:
    """One LP at one weight, and all corners of a 10-vector S at once (as AOLS does)."""
    rows = []
    for n_obj in OBJECTIVES:
        rng = np.random.default_rng(n_obj)
        S = sphere_points(10, n_obj, seed=n_obj)
        W = np.vstack([np.eye(n_obj), rng.dirichlet(np.ones(n_obj), n_explored - n_obj)])
        u = scalarised_max(S, W)
        corners = corner_weights(S).weights
        w = rng.dirichlet(np.ones(n_obj))
        one, _ = timed(lambda w=w, W=W, u=u: optimistic_bound(w, W, u, 1e-3), repeats)
        allc, _ = timed(lambda c=corners, W=W, u=u: bounds_at(c, W, u, 1e-3), repeats)
        rows.append(
            {"n_objectives": n_obj, "n_explored": n_explored, "single_ms": one,
             "n_corners": len(corners), "all_corners_ms": allc}
        )  # fmt: skip
    return rows


def bench_prune(repeats: int = 3) -> list[dict]:
    """ccs_indices on the sphere points plus as many dominated copies (scaled by 0.9)."""
    rows = []
    for n_obj in OBJECTIVES:
        for n in SIZES:
            S = sphere_points(n, n_obj, seed=n + n_obj)
            S = np.vstack([S, 0.9 * S])
            med, _ = timed(lambda S=S: ccs_indices(S), repeats)
            rows.append({"n_objectives": n_obj, "n_points": 2 * n, "median_ms": med})
    return rows


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description="CCS engine timings")
    parser.add_argument("--out", type=Path, default=RESULTS)
    out = parser.parse_args(argv).out
    results = {
        "machine": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "processor": platform.processor() or platform.machine(),
        },
        "corner_weights": bench_corners(),
        "bound": bench_bound(),
        "prune": bench_prune(),
    }
    print("corner weights (points on the sphere: all in the CCS)")
    print(f"{'I':>3} {'|S|':>5} {'corners':>8} {'median ms':>10} {'min ms':>8}")
    for r in results["corner_weights"]:
        print(f"{r['n_objectives']:>3} {r['n_points']:>5} {r['n_corners']:>8} "
              f"{r['median_ms']:>10.2f} {r['min_ms']:>8.2f}")  # fmt: skip
    print("\noptimistic bound (20 explored weights; all corners of a 10-vector S)")
    print(f"{'I':>3} {'one LP ms':>10} {'corners':>8} {'all ms':>8}")
    for r in results["bound"]:
        print(f"{r['n_objectives']:>3} {r['single_ms']:>10.2f} {r['n_corners']:>8} "
              f"{r['all_corners_ms']:>8.2f}")  # fmt: skip
    print("\nCCS pruning (half the points dominated)")
    print(f"{'I':>3} {'n':>5} {'median ms':>10}")
    for r in results["prune"]:
        print(f"{r['n_objectives']:>3} {r['n_points']:>5} {r['median_ms']:>10.2f}")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"\nwrote {out}")
    return results


if __name__ == "__main__":
    main()
