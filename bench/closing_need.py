"""How many closing segments a run's bound needs, with a solver that only confirms S.

    python -m bench.closing_need runs/std/<id> ... --out bench/results/closing_need_ant.json

For each run, AOLS's final state (its last checkpoint, over the whole simplex) is
explored further without training: at each of AOLS's next weights the "solver" returns
the member of S that is best there, as a closing segment that finds nothing new would.
That is the best case for the bound: S is taken to be the CCS already, so every
exploration only caps the optimistic bound at what S reaches. The count of explorations
until Delta_r <= --target (and until Delta_max <= --gap) is then a lower bound on the
closing segments the run would need, each of which costs at least one PPO iteration.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from v2f_cli.ccs.aols import AOLS
from v2f_cli.registry.checkpoints import load_checkpoint
from v2f_cli.registry.run_record import RunRecord


def final_aols(folder: Path) -> AOLS:
    """AOLS as the run left it, over the whole simplex."""
    _, meta = load_checkpoint(folder / "checkpoints" / "last.pt")
    aols = AOLS.from_dict(meta["schedule"]["aols"])
    aols.set_region(None)
    return aols


def confirm_until(aols: AOLS, target: float, gap: float, limit: int) -> dict:
    """Explore AOLS's next weights with S's best member as the answer, at most
    ``limit`` times; the first counts at which Delta_r <= target and Delta_max <= gap."""
    trace = [(aols.delta_max, aols.delta_r)]
    reached_r = 0 if aols.delta_r <= target else None
    reached_gap = 0 if aols.delta_max <= gap else None
    for n in range(1, limit + 1):
        w = aols.next_weight()
        if w is None:  # converged: Delta_max <= epsilon
            break
        v = aols.values[int(np.argmax(aols.values @ w))]
        aols.add_solution(w, v, label={"snapshot": "confirmed"})
        trace.append((aols.delta_max, aols.delta_r))
        if reached_r is None and aols.delta_r <= target:
            reached_r = n
        if reached_gap is None and aols.delta_max <= gap:
            reached_gap = n
        if reached_r is not None and reached_gap is not None:
            break
    return {
        "members": len(aols.values),
        "delta_max": trace[0][0],
        "delta_r": trace[0][1],
        "explorations_to_target": reached_r,
        "explorations_to_gap": reached_gap,
        "explored": len(trace) - 1,
        "last": {"delta_max": trace[-1][0], "delta_r": trace[-1][1]},
        "trace": [{"delta_max": d, "delta_r": r} for d, r in trace],
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="+", help="Run folders (PPO_CCS, finished).")
    p.add_argument("--target", type=float, default=0.05, help="Delta_r to reach.")
    p.add_argument("--gap", type=float, default=1.0, help="Delta_max to reach (normalised).")
    p.add_argument("--limit", type=int, default=300, help="Most explorations per run.")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    rows = []
    for folder in args.runs:
        record = RunRecord.model_validate_json((folder / "run.json").read_text())
        figures = confirm_until(final_aols(folder), args.target, args.gap, args.limit)
        rows.append({"run": record.id, "env": record.env, "seed": record.seed} | figures)
    settings = {"target": args.target, "gap": args.gap, "limit": args.limit}
    args.out.write_text(json.dumps({"settings": settings, "runs": rows}, indent=2) + "\n")
    print(
        f"| run | seed | members | Delta_max | Delta_r | to Delta_r <= {args.target} "
        f"| to Delta_max <= {args.gap} | explored | last Delta_max | last Delta_r |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        to_r = "-" if r["explorations_to_target"] is None else r["explorations_to_target"]
        to_g = "-" if r["explorations_to_gap"] is None else r["explorations_to_gap"]
        print(
            f"| {r['run']} | {r['seed']} | {r['members']} | {r['delta_max']:.2f} "
            f"| {r['delta_r']:.4f} | {to_r} | {to_g} | {r['explored']} "
            f"| {r['last']['delta_max']:.3f} | {r['last']['delta_r']:.4f} |"
        )


if __name__ == "__main__":
    main()
