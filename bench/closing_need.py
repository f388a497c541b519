"""How many closing segments a run's bound needs, with a solver that only confirms S.

    python -m bench.closing_need runs/std/<id> ... --out bench/results/closing_need_ant.json

For each run, AOLS's final state (its last checkpoint, over the whole simplex) is
explored further without training: at each of AOLS's next weights the "solver" returns
the member of S that is best there, as a closing segment that finds nothing new would.
S is taken to be the CCS already, so every exploration only caps the optimistic bound at
what S reaches and adds no member (whose new corners a real segment's policy brings).
The counts of explorations until Delta_r <= --target (first, and for good), until
Delta_max <= --gap and until AOLS converges then say how many closing segments the run
would need if its S were complete; each costs at least one PPO iteration.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from bench.front_grid import final_aols
from v2f_cli.ccs.aols import AOLS
from v2f_cli.registry.runs import RunFolder


def confirm_until_converged(aols: AOLS, target: float, gap: float, limit: int) -> dict:
    """Explore AOLS's next weights with S's best member as the answer until it has
    converged (Delta_max <= epsilon), at most ``limit`` times. Delta_r is not monotone
    (the marginal weight moves, and |V_US| with it), so both the first count at which
    Delta_r <= target and the count from which it stays there are kept."""
    trace = [(aols.delta_max, aols.delta_r)]
    while len(trace) <= limit:
        w = aols.next_weight()
        if w is None:  # converged
            break
        v = aols.values[int(np.argmax(aols.values @ w))]
        aols.add_solution(w, v, label={"snapshot": "confirmed"})
        trace.append((aols.delta_max, aols.delta_r))
    gaps = np.array([d for d, _ in trace])
    ratios = np.array([r for _, r in trace])
    return {
        "members": len(aols.values),
        "delta_max": trace[0][0],
        "delta_r": trace[0][1],
        "first_to_target": _first(ratios <= target),
        "stays_at_target_from": _stays(ratios <= target),
        "first_to_gap": _first(gaps <= gap),
        "converged": aols.converged,
        "explored": len(trace) - 1,
        "last": {"delta_max": trace[-1][0], "delta_r": trace[-1][1]},
        "trace": [{"delta_max": d, "delta_r": r} for d, r in trace],
    }


def _first(hit: np.ndarray) -> int | None:
    return int(np.argmax(hit)) if hit.any() else None


def _stays(hit: np.ndarray) -> int | None:
    """The first index from which every later one hits too."""
    if not hit[-1]:
        return None
    misses = np.flatnonzero(~hit)
    return 0 if len(misses) == 0 else int(misses[-1]) + 1


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="+", help="Run folders (PPO_CCS, finished).")
    p.add_argument("--target", type=float, default=0.05, help="Delta_r to reach.")
    p.add_argument("--gap", type=float, default=1.0, help="Delta_max to reach (normalised).")
    p.add_argument("--limit", type=int, default=300, help="Most explorations per run.")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    rows = []
    for path in args.runs:
        folder = RunFolder(path)
        record = folder.load()
        figures = confirm_until_converged(final_aols(folder), args.target, args.gap, args.limit)
        rows.append({"run": record.id, "env": record.env, "seed": record.seed} | figures)
    settings = {"target": args.target, "gap": args.gap, "limit": args.limit}
    args.out.write_text(json.dumps({"settings": settings, "runs": rows}, indent=2) + "\n")
    print(
        f"| run | seed | members | Delta_max | Delta_r | first Delta_r <= {args.target} "
        f"| stays from | first Delta_max <= {args.gap} | converged after | last Delta_r |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        cells = [r["first_to_target"], r["stays_at_target_from"], r["first_to_gap"]]
        counts = " | ".join("-" if c is None else str(c) for c in cells)
        done = r["explored"] if r["converged"] else f"> {r['explored']}"
        print(
            f"| {r['run']} | {r['seed']} | {r['members']} | {r['delta_max']:.2f} "
            f"| {r['delta_r']:.4f} | {counts} | {done} | {r['last']['delta_r']:.4f} |"
        )


if __name__ == "__main__":
    main()
