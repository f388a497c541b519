"""What `v2f sweep` costs and gains: Ray's start-up, and trials as a sweep against one by one.

    python -m bench.bench_sweep [--quick] [--out bench/results/sweep.json]

- start-up: ``ray.init`` of a local cluster (in a fresh process, 3 times);
- 4 toy trials and 4 ant trials, as ``v2f sweep`` (``--max-concurrent`` 1 and 2)
  and as four ``v2f train`` one after another. Each ant trial steps EnvPool with 2
  threads, so it asks Ray for 2 CPUs and on 2 cores the sweep runs one at a time
  whatever ``--max-concurrent`` says; a toy trial asks for 1.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.results_io import write_results

ENV = dict(os.environ, RAY_AUTH_MODE="disabled")
TRIALS = {
    "toy": {"steps": 8192, "settings": {"num_envs": 4, "num_steps": 64}},
    "ant": {"steps": 100_000, "settings": {}},
}


def seconds(cmd: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, env=ENV, check=True, capture_output=True, text=True)
    return round(time.perf_counter() - start, 2)


def ray_start_seconds() -> float:
    code = (
        "import time; t = time.perf_counter(); import ray; "
        "ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False); "
        "print(time.perf_counter() - t); ray.shutdown()"
    )
    out = subprocess.run([sys.executable, "-c", code], env=ENV, check=True,
                         capture_output=True, text=True)  # fmt: skip
    return round(float(out.stdout.strip().splitlines()[-1]), 2)


def sweep_file(folder: Path, env: str, steps: int, settings: dict) -> Path:
    lines = [f'envs = ["{env}"]', "seeds = [0, 1, 2, 3]", f"steps = {steps}", "[settings]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in settings.items()]
    lines += ["[[methods]]", 'label = "PPO_CCS"', 'algo = "ppo-ccs"']
    path = folder / f"{env}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="Toy trials only, fewer steps.")
    p.add_argument("--out", type=Path, default=Path("bench/results/sweep.json"))
    args = p.parse_args(argv)
    v2f = [sys.executable, "-m", "v2f_cli"]
    results: dict = {"ray_init_seconds": [ray_start_seconds() for _ in range(3)]}
    envs = ["toy"] if args.quick else list(TRIALS)
    for env in envs:
        steps = 2048 if args.quick else TRIALS[env]["steps"]
        settings = TRIALS[env]["settings"]
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            spec = sweep_file(folder, env, steps, settings)
            row: dict = {"trials": 4, "steps": steps}
            cfg = folder / "settings.json"
            cfg.write_text(json.dumps(settings | {"steps": steps}))
            row["one_after_another_seconds"] = round(sum(
                seconds([*v2f, "train", env, "--config", str(cfg), "--seed", str(seed),
                         "--runs-dir", str(folder / "seq")])
                for seed in range(4)
            ), 2)  # fmt: skip
            # ant trials ask for 2 CPUs each: on 2 cores any cap runs them one at a time
            for cap in (1, 2) if env == "toy" else (2,):
                runs = folder / f"sweep{cap}"
                row[f"sweep_max_concurrent_{cap}_seconds"] = seconds(
                    [
                        *v2f,
                        "sweep",
                        str(spec),
                        "--runs-dir",
                        str(runs),
                        "--num-cpus",
                        "2",
                        "--max-concurrent",
                        str(cap),
                    ]  # fmt: skip
                )
            results[env] = row
            print(env, row, flush=True)
    results["machine"] = f"{os.cpu_count()} CPUs"
    write_results(args.out, results)
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
