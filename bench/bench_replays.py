"""The end of a PPO_CCS run: replaying every CCS member, serially and in worker processes.

A run on Ant keeps up to 20 members and replays each for ``select_episodes`` (10 by
default; 5 when these figures were taken, and ``--episodes``'s default) held-out episodes
before it picks one; ``v2f eval --all`` does the same with more
episodes. This bench saves ``--policies`` freshly initialised Ant policies (their
near-zero actions keep the ant standing, so every episode runs the full 1,000
steps, the most a replay can cost), replays them with
:func:`v2f_cli.learn.replays.play_policies` once in this process and once in
worker processes, alternating, checks the per-episode returns agree, and writes
the times to bench/results/replays.json.

    python -m bench.bench_replays
    python -m bench.bench_replays --policies 4 --episodes 1 --reps 1   # smoke
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from bench.results_io import write_results

RESULTS = Path(__file__).parent / "results" / "replays.json"


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(prog="python -m bench.bench_replays", description=__doc__)
    p.add_argument("--policies", type=int, default=20)
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", type=Path, default=RESULTS)
    args = p.parse_args(argv)

    import torch

    from v2f_cli.config import TrainConfig
    from v2f_cli.envs.presets import get_preset
    from v2f_cli.learn.model_spec import build_network, network_spec
    from v2f_cli.learn.normalize import ObsNormalizer
    from v2f_cli.learn.replays import play_policies
    from v2f_cli.learn.snapshots import save_snapshot

    preset = get_preset("ant")
    folder = Path(tempfile.mkdtemp(prefix="v2f-bench-replays-"))
    paths = []
    for k in range(args.policies):
        torch.manual_seed(k)
        spec = network_spec(TrainConfig(env="ant"), 27, 8, 4)
        path = folder / f"seg{k:03d}.pt"
        save_snapshot(
            path, build_network(spec), ObsNormalizer(27), {"hidden": spec["hidden"]}, spec
        )
        paths.append(path)

    times: dict[str, list[float]] = {"serial": [], "workers": []}
    outcomes = {}
    for _ in range(args.reps):
        for mode, workers in (("serial", 1), ("workers", args.workers)):
            start = time.perf_counter()
            played = play_policies(preset, paths, args.episodes, 10_000, workers=workers)
            times[mode].append(time.perf_counter() - start)
            outcomes[mode] = [[e.returns for e in r] for r in played]
            print(f"{mode:8s} {times[mode][-1]:6.1f} s", flush=True)
    steps = sum(e.length for r in played for e in r)
    serial, pooled = statistics.median(times["serial"]), statistics.median(times["workers"])
    result = {
        "what": "replays of freshly initialised Ant-v5 policies (standing: full-length episodes)",
        "policies": args.policies,
        "episodes": args.episodes,
        "env_steps": steps,
        "workers": args.workers,
        "seconds": times,
        "median_serial_s": round(serial, 2),
        "median_workers_s": round(pooled, 2),
        "speedup": round(serial / pooled, 2),
        "steps_per_s_serial": round(steps / serial),
        "steps_per_s_workers": round(steps / pooled),
        "same_returns": outcomes["serial"] == outcomes["workers"],
        "load_average": os.getloadavg(),
    }
    write_results(args.out, result)
    print(json.dumps({k: v for k, v in result.items() if k != "seconds"}, indent=2))
    return result


if __name__ == "__main__":
    main()
