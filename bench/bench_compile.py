"""Is ``torch.compile`` worth it for the PPO update on the CPU? (issue 16)

Times 320 minibatch steps (forward, backward, gradient clipping, Adam; the count of
one update: 10 epochs x 32 minibatches) of the loss ``ppo_update`` computes
(clipped policy loss on normalised advantages, the per-objective value losses,
the entropy bonus), eagerly and through ``torch.compile``, with a 64-64 actor and
a 4-headed critic, at the paper's minibatch of 512 and RL Zoo's of 64. The compile
time (the first 3 steps, which trace and build the kernels) is reported apart, so
that the break-even number of updates can be read off. It is a cold compile (an
empty inductor cache in a temporary folder), what a user's first run pays, unless
``--warm-cache`` keeps the default cache:

    python -m bench.bench_compile          # -> bench/results/compile.json
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from bench.results_io import write_results

RESULTS = Path(__file__).parent / "results" / "compile.json"
STEPS = 320  # one update at both shapes: 10 epochs x 32 minibatches


def minibatch_loss(model, obs, actions, old_logp, adv, ret, clip=0.2, ent_coef=0.0, vf=0.5):
    import torch

    new_logp, entropy, value = model.evaluate(obs, actions)
    ratio = (new_logp - old_logp).exp()
    adv = (adv - adv.mean()) / (adv.std(correction=0) + 1e-8)
    policy_loss = -torch.min(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv).mean()
    value_loss = ((value - ret) ** 2).mean(dim=0).sum()
    return policy_loss - ent_coef * entropy.mean() + vf * value_loss


def steps_seconds(loss_fn, minibatch: int, steps: int) -> float:
    import torch

    from v2f_cli.learn.networks import ActorCritic

    torch.manual_seed(0)
    model = ActorCritic(27, 8, 4)
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-4, eps=1e-5, foreach=True)
    data = [torch.randn(minibatch, 27), torch.randn(minibatch, 8), torch.randn(minibatch) - 8]
    data += [torch.randn(minibatch), torch.randn(minibatch, 4)]
    start = time.perf_counter()
    for _ in range(steps):
        loss = loss_fn(model, *data)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 0.5)
        optimizer.step()
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(prog="python -m bench.bench_compile", description=__doc__)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument("--warm-cache", action="store_true", help="Keep inductor's default cache.")
    args = p.parse_args(argv)
    if not args.warm_cache:  # read when torch's inductor is first configured
        os.environ["TORCHINDUCTOR_CACHE_DIR"] = tempfile.mkdtemp(prefix="v2f-inductor-")
    import torch

    torch.set_num_threads(1)
    compiled = torch.compile(minibatch_loss, dynamic=False)
    result: dict = {"benchmark": "compile", "torch": torch.__version__, "shapes": {}}
    result["cold_cache"] = not args.warm_cache
    for minibatch in (512, 64):
        compile_s = steps_seconds(compiled, minibatch, 3)
        eager, fast = [], []
        for _ in range(args.reps):  # alternating, so drifts of the machine hit both
            eager.append(steps_seconds(minibatch_loss, minibatch, STEPS))
            fast.append(steps_seconds(compiled, minibatch, STEPS))
        saved = min(eager) - min(fast)
        result["shapes"][str(minibatch)] = {
            "compile_and_3_steps_s": round(compile_s, 2),
            "eager_update_s": [round(s, 3) for s in eager],
            "compiled_update_s": [round(s, 3) for s in fast],
            "speedup": round(min(eager) / min(fast), 2),
            "updates_to_break_even": round(compile_s / saved, 1) if saved > 0 else None,
        }
        print(f"minibatch {minibatch}: {result['shapes'][str(minibatch)]}", flush=True)
    write_results(args.out, result)
    return result


if __name__ == "__main__":
    main()
