"""Did two sweeps train alike? Each trial of one sweep record against the same trial of
another, snapshot for snapshot and tensor for tensor.

    python -m bench.same_runs runs/std/sweeps/<id>.json runs/rng/sweeps/<id>.json \
        --out bench/results/same_runs.json

A seeded run repeats exactly on one machine, so after a change that should move no
number (or only some runs' numbers), rerunning its sweep into another runs dir and
comparing says which runs it moved. Reads the sweep records and run folders only.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from bench.results_io import write_results
from v2f_cli.registry.checkpoints import load_checkpoint
from v2f_cli.registry.schema import SNAPSHOT


def _tensors(blob: object, prefix: str = "") -> dict[str, torch.Tensor]:
    """Every tensor in a nested checkpoint blob, by its path of keys."""
    if torch.is_tensor(blob):
        return {prefix: blob}
    out: dict[str, torch.Tensor] = {}
    if isinstance(blob, dict):
        for key, value in blob.items():
            out |= _tensors(value, f"{prefix}/{key}")
    elif isinstance(blob, list | tuple):
        for i, value in enumerate(blob):
            out |= _tensors(value, f"{prefix}/{i}")
    return out


def same_snapshot(a: Path, b: Path) -> bool:
    (ta, ma), (tb, mb) = load_checkpoint(a, SNAPSHOT), load_checkpoint(b, SNAPSHOT)
    xa, xb = _tensors(ta), _tensors(tb)
    if not xa or xa.keys() != xb.keys() or ma != mb:
        return False
    return all(torch.equal(xa[k], xb[k]) for k in xa)


def compare_runs(a: Path, b: Path) -> dict:
    """Whether two run folders hold the same snapshots and summary."""
    names = sorted(p.name for p in (a / "policies").glob("*.pt"))
    other = sorted(p.name for p in (b / "policies").glob("*.pt"))
    both = sorted(set(names) & set(other))
    different = [n for n in both if not same_snapshot(a / "policies" / n, b / "policies" / n)]
    summaries = [json.loads((r / "run.json").read_text())["summary"] for r in (a, b)]
    return {
        "snapshots": len(names),
        "same_snapshots": bool(names) and names == other and not different,
        "different": different,
        "only_in_one": sorted(set(names) ^ set(other)),
        "same_summary": summaries[0] == summaries[1],
        "selected": [s["selected"] for s in summaries],
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("first", type=Path, help="A sweep record (runs/<dir>/sweeps/<id>.json).")
    p.add_argument("second", type=Path, help="The same sweep's record in another runs dir.")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    records = [json.loads(path.read_text()) for path in (args.first, args.second)]
    roots = [path.parents[1] for path in (args.first, args.second)]
    theirs = {t["key"]: t for t in records[1]["trials"] if t["status"] == "finished"}
    rows = []
    for trial in records[0]["trials"]:
        other = theirs.get(trial["key"])
        if trial["status"] != "finished" or other is None:
            continue
        row = compare_runs(roots[0] / trial["run"], roots[1] / other["run"])
        rows.append({"trial": trial["key"], "runs": [trial["run"], other["run"]]} | row)
        moved = ", ".join(row["different"] + row["only_in_one"])
        tensors = "the same tensors" if row["same_snapshots"] else f"DIFFERENT ({moved})"
        summary = "the same" if row["same_summary"] else "DIFFERENT"
        print(f"{trial['key']}: {row['snapshots']} snapshots, {tensors}, summary {summary}")
    if args.out is not None:
        sweeps = {"first": str(args.first), "second": str(args.second)}
        write_results(args.out, sweeps | {"rows": rows})


if __name__ == "__main__":
    main()
