"""The paper's Table I at a stated budget: train every method on ant for several seeds.

Runs ``v2f train`` as subprocesses, ``--jobs`` at a time (2 on a 2-core machine:
each run steps its envs on one core), into ``--runs-dir`` (default
``runs/repro``), and records which run is which in
``bench/results/reproduce.json``. Evaluation and the table come after, from the
run folders (``v2f compare --runs-dir runs/repro``), so every number is traceable.

    python -m bench.reproduce --steps 1000000 --seeds 0 1 2
    python -m bench.reproduce --config bench/configs/zoo_shape.toml \
        --runs-dir runs/repro-zoo --results bench/results/reproduce_zoo.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

METHODS = {
    "PPO (Rfor)": ["--algo", "ppo", "--objective", "forward"],
    "PPO (Rsurv)": ["--algo", "ppo", "--objective", "survive"],
    "PPO (env reward)": ["--algo", "ppo", "--objective", "env"],
    "PPO_CCS": ["--algo", "ppo-ccs"],
    "PPO_CCS (reuse last)": ["--algo", "ppo-ccs", "--reuse", "last"],
}
RESULTS = Path(__file__).parent / "results" / "reproduce.json"


def run_id_in(log: Path) -> str | None:
    """The run id that `v2f train` prints ("run <id> (...)"); warnings may come first."""
    lines = log.read_text().splitlines() if log.exists() else []
    return next((line.split()[1] for line in lines if line.startswith("run ")), None)


def run_one(label: str, seed: int, args: argparse.Namespace, log_dir: Path) -> dict:
    cmd = [sys.executable, "-m", "v2f_cli", "train", args.env, *METHODS[label]]
    cmd += ["--steps", str(args.steps), "--seed", str(seed), "--runs-dir", str(args.runs_dir)]
    if args.config is not None:
        cmd += ["--config", str(args.config)]
    name = "".join(c if c.isalnum() else "_" for c in label)
    log = log_dir / f"{args.env}-{name}-s{seed}.log"
    start = time.time()
    with open(log, "w") as out:
        rc = subprocess.call(cmd, stdout=out, stderr=subprocess.STDOUT)
    run_id = run_id_in(log)
    return {
        "label": label,
        "seed": seed,
        "steps": args.steps,
        "run": run_id,
        "returncode": rc,
        "wall_seconds": round(time.time() - start, 1),
        "command": " ".join(cmd[1:]),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ant")
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--runs-dir", type=Path, default=Path("runs/repro"))
    parser.add_argument("--methods", nargs="+", default=list(METHODS)[:4])
    parser.add_argument("--config", type=Path, help="A settings file passed to every run.")
    parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    log_dir = args.runs_dir / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    jobs = [(label, seed) for seed in args.seeds for label in args.methods]
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(run_one, label, seed, args, log_dir) for label, seed in jobs]
        done = []
        for f in futures:
            done.append(f.result())
            print(json.dumps(done[-1]), flush=True)
            args.results.parent.mkdir(parents=True, exist_ok=True)
            record = {"runs_dir": str(args.runs_dir), "config": args.config, "runs": done}
            args.results.write_text(json.dumps(record, indent=2, default=str))


if __name__ == "__main__":
    main()
