"""One engine's rollout alone on Ant-v5, for A/B runs of two versions of the code.

Prints one JSON line: the best of ``--reps`` rollouts (after one warm-up) of
``--num-envs`` x ``--num-steps``, as wall seconds, the main thread's CPU seconds
and env-steps/s. To compare two commits, alternate processes, each run from
inside its own tree and fed the script on stdin, so that ``import v2f_cli`` takes
that tree's code (a script path would put this folder first on sys.path):

    git worktree add /tmp/v2f-old 086b745
    script=$PWD/bench/bench_rollout.py
    for i in 1 2 3 4 5; do for tree in /tmp/v2f-old $PWD; do
      (cd $tree && .venv/bin/python - --engine envpool-async < $script)
    done; done
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from v2f_cli.envs.engine import make_vector_env
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn.networks import ActorCritic
from v2f_cli.learn.normalize import ObsNormalizer
from v2f_cli.learn.rollout import RolloutCollector


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--engine", default="envpool-async")
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--num-steps", type=int, default=2048)
    p.add_argument("--reps", type=int, default=3)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    torch.manual_seed(0)
    preset = get_preset("ant")
    env = make_vector_env(preset, args.num_envs, args.engine)
    model = ActorCritic(env.obs_dim, env.single_action_space.shape[0], preset.n_objectives)
    collector = RolloutCollector(env, ObsNormalizer(env.obs_dim), args.num_steps)
    scales = np.ones(preset.n_objectives)
    collector.start(0)
    collector.collect(model, scales)  # warm-up
    walls, cpus = [], []
    for _ in range(args.reps):
        t0, c0 = time.perf_counter(), time.thread_time()
        collector.collect(model, scales)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.thread_time() - c0)
    env.close()
    out = {
        "engine": args.engine,
        "wall": min(walls),
        "main_thread_cpu": min(cpus),
        "steps_per_second": args.num_envs * args.num_steps / min(walls),
    }
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
