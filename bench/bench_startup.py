"""Start-up time: how long a whole `v2f` process takes for the commands that only read.

Each command runs as its own process (``.venv/bin/v2f ...``), one warm-up, then the
median of ``--repeats`` runs, interleaved across commands and variants so that a
busy moment on the machine hits them all alike. Three variants:

- ``v2f``: the console script, as a user runs it.
- ``after``: ``python -m v2f_cli ...`` on this checkout.
- ``before``: ``python -m v2f_cli ...`` with ``PYTHONPATH=--base`` (a checkout of
  the code before the lazy imports, e.g. ``git worktree add /tmp/base 3bd469a``);
  skipped when ``--base`` is not a folder. ``after`` and ``before`` start the same
  way, so they compare. (The warm-up run also leaves each checkout's
  bytecode cache in place, so neither pays for compiling.)

Every process runs in an empty temporary folder (so ``-m v2f_cli`` cannot pick up
a package from the working directory) against an empty runs dir. The import costs
of the pieces (the interpreter alone, typer + rich + pydantic, numpy, scipy's
optimiser) are measured the same way, to say where the time goes.

    python -m bench.bench_startup [--repeats 9] [--base /tmp/base] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.results_io import write_results

RESULTS = Path(__file__).parent / "results" / "startup.json"
TARGET_SECONDS = 0.4
POINTS = [[1, 0], [0, 1], [0.4, 0.4], [0.6, 0.6]]
HEAVY = ["torch", "gymnasium", "mujoco", "scipy", "matplotlib", "numpy", "mcap"]
#: The parts a start-up is made of, each timed as ``python -c "import ..."``.
IMPORTS = {
    "interpreter": "pass",
    "typer, rich, pydantic": "import typer, rich.console, rich.table, pydantic",
    "numpy": "import numpy",
    "scipy.optimize": "import scipy.optimize",
    "scipy.optimize, scipy.spatial": "import scipy.optimize, scipy.spatial",
    "v2f_cli.cli": "import v2f_cli.cli",
    # The least a `ccs --points` process imports: the CLI and the CCS engine.
    "v2f_cli.cli + CCS engine": "import v2f_cli.cli, v2f_cli.ccs.prune, v2f_cli.ccs.metrics",
    "v2f_cli.report.ccs_report": "import v2f_cli.report.ccs_report",
}


def commands(points: Path) -> dict[str, list[str]]:
    return {
        "v2f --help": ["--help"],
        "v2f envs": ["envs"],
        "v2f runs list": ["runs", "list"],
        "v2f ccs --points": ["ccs", "--points", str(points)],
        "v2f ccs --points --format json": ["ccs", "--points", str(points), "--format", "json"],
    }


def timed(argv: list[str], env: dict, cwd: Path) -> float:
    start = time.perf_counter()
    out = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {out.returncode}: {out.stderr[-2000:]}")
    return elapsed


def loaded_heavy(python: str, args: list[str], env: dict, cwd: Path) -> list[str]:
    """The heavy top-level packages a command's process imported."""
    code = (
        "import json, sys\n"
        "sys.argv = ['v2f', *json.loads(sys.argv[1])]\n"
        "import v2f_cli.cli\n"
        "try:\n    v2f_cli.cli.main()\nexcept SystemExit:\n    pass\n"
        "loaded = {m.split('.')[0] for m in sys.modules}\n"
        f"print('\\n' + json.dumps(sorted(loaded & {set(HEAVY)!r})))"
    )
    out = subprocess.run(
        [python, "-c", code, json.dumps(args)], env=env, cwd=cwd, capture_output=True, text=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1]) if out.returncode == 0 else ["?"]


def commit_of(folder: Path) -> str | None:
    out = subprocess.run(
        ["git", "-C", str(folder), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    )
    return out.stdout.strip() or None if out.returncode == 0 else None


def summary(times: list[float]) -> dict:
    return {"median_s": statistics.median(times), "min_s": min(times), "runs_s": times}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description="v2f start-up time, whole processes")
    parser.add_argument("--repeats", type=int, default=9, help="timed runs per command")
    parser.add_argument("--base", type=Path, default=Path("/tmp/base"))
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--quick", action="store_true", help="2 runs each (a smoke run)")
    args = parser.parse_args(argv)
    repeats = 2 if args.quick else args.repeats
    python = sys.executable
    script = Path(python).with_name("v2f")
    if not script.exists():
        script = Path(shutil.which("v2f") or "v2f")
    base = args.base.resolve() if args.base.is_dir() else None
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None

    work = Path(tempfile.mkdtemp(prefix="v2f-bench-startup-"))
    points = work / "points.json"
    points.write_text(json.dumps(POINTS))
    runs_dir = work / "runs"  # never created: the empty registry
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env |= {"V2F_RUNS_DIR": str(runs_dir), "COLUMNS": "100"}
    variants: dict[str, tuple[list[str], dict]] = {
        "v2f": ([str(script)], env),
        "after": ([python, "-m", "v2f_cli"], env),
    }
    if base is not None:
        variants["before"] = ([python, "-m", "v2f_cli"], env | {"PYTHONPATH": str(base)})
    cmds = commands(points)
    times: dict[str, dict[str, list[float]]] = {c: {v: [] for v in variants} for c in cmds}
    for rep in range(repeats + 1):  # round 0 is the warm-up
        for name, cmd_args in cmds.items():
            for variant, (prefix, variant_env) in variants.items():
                t = timed(prefix + cmd_args, variant_env, work)
                if rep > 0:
                    times[name][variant].append(t)
    imports = {}
    for rep in range(repeats + 1):
        for name, code in IMPORTS.items():
            t = timed([python, "-c", code], env, work)
            if rep > 0:
                imports.setdefault(name, []).append(t)

    rows = {}
    for name, cmd_args in cmds.items():
        row = {"args": cmd_args} | {v: summary(ts) for v, ts in times[name].items()}
        row["meets_target"] = row["v2f"]["median_s"] <= TARGET_SECONDS
        row["heavy_modules_after"] = loaded_heavy(python, cmd_args, env, work)
        if base is not None:
            row["heavy_modules_before"] = loaded_heavy(
                python, cmd_args, env | {"PYTHONPATH": str(base)}, work
            )
        rows[name] = row
    shutil.rmtree(work, ignore_errors=True)

    print(f"{'command':<32} {'v2f':>8} {'after':>8} {'before':>8}  target {TARGET_SECONDS} s")
    for name, row in rows.items():
        before = f"{row['before']['median_s']:8.3f}" if "before" in row else f"{'-':>8}"
        mark = "met" if row["meets_target"] else "MISSED"
        print(
            f"{name:<32} {row['v2f']['median_s']:8.3f} {row['after']['median_s']:8.3f} "
            f"{before}  {mark}"
        )
    print("import costs (whole process, median):")
    for name, ts in imports.items():
        print(f"  {name:<30} {statistics.median(ts):.3f} s")
    results = {
        "what": "wall time of whole v2f processes, median after one warm-up",
        "repeats": repeats,
        "target_seconds": TARGET_SECONDS,
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "load_average_at_start": load,
        "base": str(base) if base is not None else None,
        "base_commit": commit_of(base) if base is not None else None,
        "after_commit": commit_of(Path(__file__).resolve().parent.parent),
        "commands": rows,
        "imports": {name: summary(ts) for name, ts in imports.items()},
    }
    write_results(args.out, results)
    print(f"wrote {args.out}")
    return results


if __name__ == "__main__":
    main()
