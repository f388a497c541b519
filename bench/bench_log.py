"""Cost of writing the run log, per training iteration.

Writes what one default Ant iteration writes (one /train/update, one /iorm, the
episodes that end in it, and a /ccs record every third iteration) and closes
the chunk, as the trainer does, then reports the time per iteration, the share
of an iteration and the bytes per iteration (hence per 1M steps).

    python -m bench.bench_log
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from bench.bench_aols import iteration_seconds
from v2f_cli.learn import records as rec
from v2f_cli.registry.mcap_log import RunLogWriter

RESULTS = Path(__file__).parent / "results" / "log.json"
STEPS_PER_ITERATION = 16384


def records_for(i: int, episodes: int) -> list[tuple[str, rec.Record]]:
    step = (i + 1) * STEPS_PER_ITERATION
    out: list[tuple[str, rec.Record]] = []
    for k in range(episodes):
        out.append(
            (
                rec.TOPIC_EPISODE,
                rec.EpisodeRecord(
                    step=step,
                    env_index=k % 8,
                    returns=[-50.1 + k, -0.3, 812.0, 402.7 - k],
                    scalar_return=1164.3,
                    length=812,
                    terminated=True,
                ),
            )
        )
    out.append(
        (
            rec.TOPIC_UPDATE,
            rec.UpdateRecord(
                step=step,
                iteration=i,
                phase=i // 15,
                segment=i // 3,
                weight=[0.7, 0.1, 0.1, 0.1],
                policy_loss=-0.01,
                value_loss=0.4,
                value_loss_per_objective=[0.1] * 4,
                entropy=9.1,
                approx_kl=0.01,
                clip_fraction=0.1,
                explained_variance=[0.9] * 4,
                grad_norm=0.5,
                steps_per_second=2300.0,
                wall_seconds=7.1,
            ),
        )
    )
    out.append((rec.TOPIC_IORM, rec.IormRecord(step=step, phase=0, row=0, W=[[0.25] * 4] * 4)))
    if i % 3 == 2:
        members = [
            {
                "id": j,
                "value": [0.1 * j] * 4,
                "label": {"snapshot": f"seg{j:03d}", "raw": [1.0] * 4, "weight": [0.25] * 4},
            }
            for j in range(8)
        ]
        out.append(
            (
                rec.TOPIC_CCS,
                rec.CcsRecord(
                    step=step,
                    phase=0,
                    segment=i // 3,
                    episodes=20 * i,
                    weight=[0.25] * 4,
                    measured=[0.1] * 4,
                    measured_raw=[1.0] * 4,
                    entered=True,
                    snapshot="seg001",
                    members=members,
                    corner_weights=[[0.25] * 4] * 12,
                    improvements=[0.01] * 12,
                    marginal_weight=[0.25] * 4,
                    delta_max=0.01,
                    delta_r=0.001,
                    converged=False,
                ),
            )
        )
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description="run log write cost")
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--episodes", type=int, default=20, help="episodes ending per iteration")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    batches = [records_for(i, args.episodes) for i in range(args.iterations)]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.mcap"
        t = time.perf_counter()
        with RunLogWriter(path) as log:
            for batch in batches:
                for topic, record in batch:
                    log.write(topic, record)
                log.flush()
        elapsed = time.perf_counter() - t
        size = path.stat().st_size
    it_s, source = iteration_seconds(None)
    per_iteration_ms = 1000 * elapsed / args.iterations
    results = {
        "iterations": args.iterations,
        "episodes_per_iteration": args.episodes,
        "ms_per_iteration": per_iteration_ms,
        "share_of_iteration": per_iteration_ms / 1000 / it_s,
        "iteration_seconds_source": source,
        "bytes_per_iteration": size / args.iterations,
        "bytes_per_1m_steps": size / args.iterations * 1e6 / STEPS_PER_ITERATION,
    }
    print(
        f"log: {per_iteration_ms:.2f} ms per iteration "
        f"({100 * results['share_of_iteration']:.3f}% of a {it_s:.1f} s iteration), "
        f"{results['bytes_per_1m_steps'] / 1e6:.2f} MB per 1M steps"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main()
