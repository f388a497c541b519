"""Training returns of runs over their steps, from their logs: how far two runs agree.

    python -m bench.training_curve RUN [RUN ...] [--every 100000] [--window 50000]

For each run, the mean summed return (all objectives, raw) of the training episodes
that ended in the ``--window`` steps before each multiple of ``--every``, read from
the run's ``/train/episode`` messages; and, for the first run against each other,
the step up to which their training episodes are identical (same copy, length and
returns, in log order). Two seeded runs that train alike up to a point (PPO_CCS's warm
start and PPO on the env reward, for one) log the same episodes up to it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from v2f_cli.learn.records import TOPIC_EPISODE
from v2f_cli.registry.mcap_log import read_log


def episodes(run: Path) -> list[dict]:
    return [m.data for m in read_log(run / "log.mcap", [TOPIC_EPISODE])]


def curve(eps: list[dict], every: int, window: int, last: int) -> list[tuple[int, float]]:
    steps = np.array([e["step"] for e in eps])
    totals = np.array([sum(e["returns"]) for e in eps], dtype=float)
    out = []
    for end in range(every, last + 1, every):
        inside = (steps > end - window) & (steps <= end)
        out.append((end, float(totals[inside].mean()) if inside.any() else float("nan")))
    return out


def agree_until(a: list[dict], b: list[dict]) -> int:
    """The last step at which the two logs' episodes are still the same, one for one."""
    step = 0
    for x, y in zip(a, b, strict=False):
        if any(x[key] != y[key] for key in ("env_index", "length", "returns")):
            break
        step = x["step"]
    return step


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m bench.training_curve", description=__doc__)
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--every", type=int, default=100_000)
    p.add_argument("--window", type=int, default=50_000)
    args = p.parse_args(argv)
    logs = {run: episodes(run) for run in args.runs}
    last = max(e["step"] for eps in logs.values() for e in eps)
    for run, eps in logs.items():
        points = curve(eps, args.every, args.window, last)
        print(run.name, " ".join(f"{s // 1000}k:{v:.0f}" for s, v in points))
    first, *others = args.runs
    for run in others:
        same = agree_until(logs[first], logs[run])
        print(f"{first.name} and {run.name}: the same episodes up to step {same:,}")


if __name__ == "__main__":
    main()
