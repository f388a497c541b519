"""What a finished PPO_CCS run would select with more selection replays.

    python -m bench.reselect --runs-dir runs/std --results runs/std/sweeps/<id>.json \
        --episodes 10 --out bench/results/reselect_ant.json

This replays every member of S and the refined policy for ``--episodes`` held-out
deterministic episodes (the selection's seeds, ``SELECTION_SEED`` on: the first
``select_episodes`` are the run's own), ranks them as training's end does, and
reports the policy it would select and that policy's env return on the run's
cached evaluation (10 deterministic episodes from seed 0, filled by `v2f compare`),
beside the run's own choice. Nothing in the run folder changes.

The same replays also pick the member the refinement starts from (``refine_start``),
so for a refined run the count changes training too: the row says which member S's
ranking would now put first (``refine_start_now``) against the one the refinement
did start from; where they differ, a run trained with ``--episodes`` replays would
have refined another member. So only for a run without a refinement is the
reselected figure what a run at that count gives; for a refined run it is a screen.
(Runs trained before replays in the training process left torch's random stream
alone, ``learn/replays.py``, differ further: there the count also moved the stream
the refinement's action noise draws from, even where the start member agrees.)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from bench.results_io import write_results
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn.selection import best_member, rank_members
from v2f_cli.registry.eval_cache import load_cached
from v2f_cli.registry.run_record import CcsPolicy
from v2f_cli.registry.runs import list_runs


def candidates(summary) -> list[CcsPolicy]:
    """S's members and, where the run refined, its refined policy: what the run chose from."""
    policies = [CcsPolicy(snapshot=m.snapshot, raw=m.raw, weight=m.weight) for m in summary.ccs]
    if summary.refined is not None:
        r = summary.refined
        policies.append(CcsPolicy(snapshot=r.snapshot, raw=r.raw, weight=r.weight))
    return policies


def evaluated_return(folder, snapshot: str, episodes: int, seed: int) -> float | None:
    cached = load_cached(folder, snapshot, episodes, seed)
    return None if cached is None else cached.scalar_mean


def shown(value: float | None) -> str:
    return "not evaluated" if value is None else f"{value:.1f}"


def reselect(folder, record, episodes: int, eval_episodes: int, eval_seed: int) -> dict:
    preset = get_preset(record.env)
    preference = np.asarray(record.summary.preference)
    ranked = rank_members(
        candidates(record.summary), preference, preset, folder.policies, "eval", episodes
    )
    chosen = best_member(ranked).snapshot
    own = str(record.summary.selected)
    refined = record.summary.refined
    members = [m for m in ranked if refined is None or m.snapshot != refined.snapshot]
    start_now = best_member(members).snapshot if refined is not None and members else None
    return {
        "run": record.id,
        "label": record.label,
        "seed": record.seed,
        "select_episodes": episodes,
        "selected": own,
        "selected_env_return": evaluated_return(folder, own, eval_episodes, eval_seed),
        "reselected": chosen,
        "reselected_env_return": evaluated_return(folder, chosen, eval_episodes, eval_seed),
        "utilities": {m.snapshot: m.utility for m in ranked},
        "refine_start": None if refined is None else refined.start,
        "refine_start_now": start_now,
        "same_refine_start": refined is None or start_now == refined.start,
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs-dir", type=Path, default=Path("runs/std"))
    p.add_argument("--results", type=Path, nargs="+", required=True, help="Sweep records.")
    p.add_argument("--episodes", type=int, default=10, help="Selection replays per policy.")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--eval-seed", type=int, default=0)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    listed = {
        t["run"]
        for path in args.results
        for t in json.loads(path.read_text())["trials"]
        if t["run"] is not None
    }
    runs = [
        (f, r)
        for f, r in list_runs(args.runs_dir)
        if r.id in listed and r.status == "finished" and r.summary and r.summary.ccs
    ]
    rows = []
    for folder, record in sorted(runs, key=lambda fr: (fr[1].label, fr[1].seed)):
        row = reselect(folder, record, args.episodes, args.eval_episodes, args.eval_seed)
        rows.append(row)
        print(
            f"{row['label']} seed {row['seed']}: {row['selected']} "
            f"({shown(row['selected_env_return'])}) -> {row['reselected']} "
            f"({shown(row['reselected_env_return'])})"
            + ("" if row["same_refine_start"] else f"; would refine {row['refine_start_now']}"),
            flush=True,
        )
    write_results(args.out, {"select_episodes": args.episodes, "runs": rows})


if __name__ == "__main__":
    main()
