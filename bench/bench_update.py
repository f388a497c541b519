"""One PPO update on a synthetic Ant-sized rollout, at the paper's shape, the default's
and RL Zoo's.

Times :func:`v2f_cli.learn.ppo.ppo_update` (10 epochs; 32 minibatches of 512 from
16,384 samples, 8 of 512 from 4,096, and 32 of 64 from 2,048) with a 64-64 actor and
a 4-headed critic, and prints a digest of the parameters it ends with, so that two
versions of the learner can be compared for speed and for identical numbers. Run as a file, with
``PYTHONPATH`` naming the tree whose ``v2f_cli`` to time:

    python bench/bench_update.py                                   # this tree
    git worktree add /tmp/v2f-old 0276175
    PYTHONPATH=/tmp/v2f-old python bench/bench_update.py --out /tmp/old.json
    python bench/bench_update.py --threads 2 --out /tmp/two.json   # torch threads
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import time
from pathlib import Path

from bench.results_io import write_results

RESULTS = Path(__file__).parent / "results" / "update.json"
SHAPES = {"paper": (16384, 32), "default": (4096, 8), "zoo": (2048, 32)}


def one_update(samples: int, minibatches: int) -> tuple[float, str]:
    import torch

    from v2f_cli.config import PPOConfig
    from v2f_cli.learn.networks import ActorCritic
    from v2f_cli.learn.ppo import RolloutBatch, make_optimizer, ppo_update

    torch.manual_seed(0)
    model = ActorCritic(27, 8, 4)
    data = [torch.randn(samples, 27), torch.randn(samples, 8), torch.randn(samples) - 8]
    data += [torch.randn(samples, 4) for _ in range(3)]
    batch = RolloutBatch(*data)
    cfg = PPOConfig(num_minibatches=minibatches)
    optimizer = make_optimizer(model, cfg)
    generator = torch.Generator().manual_seed(0)
    start = time.perf_counter()
    ppo_update(model, optimizer, batch, torch.full((4,), 0.25), cfg, generator)
    seconds = time.perf_counter() - start
    digest = hashlib.sha256()
    for value in model.state_dict().values():
        digest.update(value.numpy().tobytes())
    return seconds, digest.hexdigest()[:16]


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(prog="bench/bench_update.py", description=__doc__)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads.")
    args = p.parse_args(argv)
    import torch

    import v2f_cli

    torch.set_num_threads(args.threads)
    result: dict = {"v2f_cli": str(Path(v2f_cli.__file__).parent), "shapes": {}}
    result["torch_threads"] = args.threads
    for name, (samples, minibatches) in SHAPES.items():
        runs = [one_update(samples, minibatches) for _ in range(args.reps)]
        seconds = [s for s, _ in runs]
        result["shapes"][name] = {
            "samples": samples,
            "minibatches": minibatches,
            "seconds": seconds,
            "median_s": round(statistics.median(seconds), 3),
            "parameters_sha256": runs[0][1],
        }
        print(f"{name:5s} median {statistics.median(seconds):.3f} s  params {runs[0][1]}")
    write_results(args.out, result)
    return result


if __name__ == "__main__":
    main()
