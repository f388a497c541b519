"""The learning-quality grid as figures per cell: what `v2f compare` measured, per run.

    python -m bench.front_grid --runs-dir runs/grid --results bench/results/reuse_grid_*.json

Run after `v2f compare LABEL ... --runs-dir DIR --format json > COMPARE.json` has
evaluated every run (it fills each run's eval cache). For every run it reads, from
the run folder only: the selected policy's env return (10 deterministic episodes from
seed 0), the hypervolume and expected utility of its evaluated policies (as
`v2f compare` computes them), the best Rfor among evaluated policies that survive
(mean episode length >= 800), final Delta_r (over the whole simplex), on Ant the
walker of S (Rfor >= 1000) that costs least control, and the wall time that the
sweep record (``runs/<dir>/sweeps/<id>.json``) holds,
else run.json's created-to-updated time; a sweep record's label names the cell (runs
of several settings share one method label). Writes ``--out`` (JSON) and prints
a Markdown table.

For each PPO_CCS run, its CCS members and how many of them the same seed's PPO on
the env reward dominates. Then, per seed, the issue's hypervolume target:
PPO_CCS's evaluated CCS against the union of the single-objective PPO runs of that
seed (each trained with the whole budget), on the same scale. Those rows go to
``--out``'s ``unions`` entry.
"""

from __future__ import annotations

import argparse
import json
from datetime import datetime
from pathlib import Path

import numpy as np

from v2f_cli.envs.presets import get_preset
from v2f_cli.learn.methods import method_of
from v2f_cli.registry.eval_cache import EvalResult, load_cached
from v2f_cli.registry.runs import list_runs
from v2f_cli.report.front import FrontScale, front_quality, front_scale

SURVIVES = 800
WALKS = 1000  # the walker: Rfor >= 1000 with mean episode length >= 800


def cheapest_walker(preset, members: list[EvalResult]) -> dict | None:
    """Ant: of S's walkers, the one that costs least control (the highest Rctrl), with
    its Rfor; None where S holds no walker."""
    ctrl, forward = preset.objective_index("ctrl"), preset.objective_index("forward")
    walkers = [r for r in members if r.mean[forward] >= WALKS and r.length_mean >= SURVIVES]
    if not walkers:
        return None
    best = max(walkers, key=lambda r: r.mean[ctrl])
    return {"rctrl": best.mean[ctrl], "rfor": best.mean[forward], "policy": best.policy}


def evaluations(folder, record, episodes: int, seed: int) -> dict[str, EvalResult]:
    """The cached evaluation of every policy the run offers."""
    cached = {n: load_cached(folder, n, episodes, seed) for n in record.summary.offered}
    missing = [n for n, r in cached.items() if r is None]
    if missing:
        raise SystemExit(f"{record.id}: no cached evaluation of {missing}; run v2f compare first")
    return {n: r for n, r in cached.items() if r is not None}


def run_figures(record, results: dict[str, EvalResult], scale: FrontScale) -> dict:
    preset = get_preset(record.env)
    values = np.array([r.mean for r in results.values()])
    quality = front_quality(values, scale)
    forward = preset.objective_index("forward") if record.env == "ant" else None
    walkers = [
        r.mean[forward]
        for r in results.values()
        if forward is not None and r.length_mean >= SURVIVES
    ]
    selected = results[str(record.summary.selected)]
    refined = record.summary.refined
    ccs_only = None
    if refined is not None:  # the refined policy is reported beside S: figures without it
        members = [results[m] for m in record.summary.ccs_snapshots]
        quality_ccs = front_quality(np.array([r.mean for r in members]), scale)
        walking = [
            r.mean[forward] for r in members if forward is not None and r.length_mean >= SURVIVES
        ]
        ccs_only = {
            "hypervolume": quality_ccs.hypervolume,
            "expected_utility": quality_ccs.expected_utility,
            "best_surviving_rfor": max(walking) if walking else None,
            "cheapest_walker": cheapest_walker(preset, members) if forward is not None else None,
            "refined_from": refined.start,
        }
    return {
        "run": record.id,
        "label": record.label,
        "seed": record.seed,
        "selected": record.summary.selected,
        "selected_env_return": selected.scalar_mean,
        "policies": quality.policies,
        "hypervolume": quality.hypervolume,
        "expected_utility": quality.expected_utility,
        "best_surviving_rfor": max(walkers) if walkers else None,
        "has_ccs": method_of(record.algo).has_ccs,
        "delta_r": record.summary.delta_r,
        "ccs_only": ccs_only,
    }


def single_objective_unions(evaluated, scale: FrontScale) -> list[dict]:
    """Per seed: the front quality of every single-objective PPO policy of that seed."""
    by_seed: dict[int, list] = {}
    for record, results in evaluated:
        if not method_of(record.algo).has_ccs:
            by_seed.setdefault(record.seed, []).append((record, results))
    unions = []
    for seed, runs in sorted(by_seed.items()):
        values = np.array([r.mean for _, results in runs for r in results.values()])
        quality = front_quality(values, scale)
        unions.append(
            {
                "seed": seed,
                "labels": sorted(record.label for record, _ in runs),
                "runs": sorted(record.id for record, _ in runs),
                "policies": quality.policies,
                "hypervolume": quality.hypervolume,
                "expected_utility": quality.expected_utility,
            }
        )
    return unions


def dominated_by_env_ppo(evaluated, cells: list[dict]) -> None:
    """Per PPO_CCS cell: its CCS members, and how many of them the same seed's PPO on
    the env reward dominates (at least as good on every objective, better on one)."""
    env_ppo = {
        record.seed: np.array(results[str(record.summary.selected)].mean)
        for record, results in evaluated
        if record.algo == "ppo" and record.config["objective"] == "env"
    }
    for (record, results), cell in zip(evaluated, cells, strict=True):
        if not method_of(record.algo).has_ccs:
            continue
        members = [np.array(results[m].mean) for m in record.summary.ccs_snapshots]
        cell["ccs_members"] = len(members)
        base = env_ppo.get(record.seed)
        cell["dominated_by_env_ppo"] = (
            None
            if base is None
            else sum(bool(np.all(base >= m) and np.any(base > m)) for m in members)
        )


def record_seconds(record) -> float:
    """created to the last update of run.json: training plus the selection replays."""
    start, end = (datetime.fromisoformat(t) for t in (record.created, record.updated))
    return (end - start).total_seconds()


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--runs-dir",
        type=Path,
        nargs="+",
        default=[Path("runs/grid")],
        help="One or more runs dirs, pooled (one front scale for all their runs).",
    )
    p.add_argument("--env", help="Only runs of this env (a sweep may span several).")
    p.add_argument("--results", type=Path, nargs="+", help="Sweep records: wall times.")
    p.add_argument(
        "--only-listed",
        action="store_true",
        help="Only the runs the --results files name (a runs dir may hold other grids).",
    )
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("bench/results/reuse_grid_cells.json"))
    args = p.parse_args(argv)
    wall, labels = {}, {}
    for path in args.results or []:
        data = json.loads(path.read_text())
        for r in data["trials"]:  # a v2f sweep record
            if r["run"] is not None:
                wall[r["run"]] = r["wall_seconds"]
                labels[r["run"]] = r["label"]  # a sweep's label tells its settings apart
    runs = [(f, r) for d in args.runs_dir for f, r in list_runs(d) if r.status == "finished"]
    if args.env is not None:
        runs = [(f, r) for f, r in runs if r.env == args.env]
    if args.only_listed:
        runs = [(f, r) for f, r in runs if r.id in wall]
    evaluated = [(r, evaluations(f, r, args.episodes, args.seed)) for f, r in runs]
    # one scale for every run, as v2f compare uses one per table
    every = np.array([e.mean for _, results in evaluated for e in results.values()])
    scale = front_scale(get_preset(runs[0][1].env), every)
    cells = []
    for record, results in evaluated:
        seconds = wall.get(record.id, record_seconds(record))
        figures = run_figures(record, results, scale)
        figures["label"] = labels.get(record.id, figures["label"])
        cells.append(figures | {"wall_seconds": seconds})
    dominated_by_env_ppo(evaluated, cells)
    unions = single_objective_unions(evaluated, scale)
    args.out.write_text(json.dumps({"cells": cells, "unions": unions}, indent=2) + "\n")
    print(
        "| label | seed | selected env return | HV | EU | best surviving Rfor "
        "| Delta_r (whole simplex) | wall s |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for c in sorted(cells, key=lambda c: (c["label"], c["seed"])):
        rfor = "-" if c["best_surviving_rfor"] is None else f"{c['best_surviving_rfor']:.1f}"
        dr = "-" if not c["has_ccs"] else _delta(c["delta_r"])
        print(
            f"| {c['label']} | {c['seed']} | {c['selected_env_return']:.1f} | "
            f"{c['hypervolume']:.4f} | {c['expected_utility']:.4f} | {rfor} | {dr} | "
            f"{c['wall_seconds']} |"
        )
    if unions:
        print()
        print("| seed | single-objective runs | HV of their union | EU of their union |")
        print("|---:|---|---:|---:|")
        for u in unions:
            print(
                f"| {u['seed']} | {', '.join(u['labels'])} | {u['hypervolume']:.4f} | "
                f"{u['expected_utility']:.4f} |"
            )


def _delta(x: float | None) -> str:
    return "inf" if x is None else f"{x:.4f}"


if __name__ == "__main__":
    main()
