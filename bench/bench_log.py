"""Cost of writing the run log, per training iteration.

Writes what one default Ant iteration writes (one /train/update, one /iorm, the
episodes that end in it, and a /ccs record every third iteration) and closes
the chunk, as the trainer does, then reports the time per iteration, the share
of an iteration and the bytes per iteration (hence per 1M steps).

It writes the same records through three writers, interleaved, and keeps the
median time of ``--repeats`` rounds for each:

- ``before``: the log up to the switch to mcap's public API, zstd chunks ended
  through mcap's private ``_Writer__finalize_chunk``. A reference for the
  comparison only, kept here and nowhere else.
- ``after``: ``RunLogWriter`` as it is (zstd chunks ended by the public
  ``Writer.flush()``). The top-level figures of the results are this one's.
- ``unchunked``: ``use_chunking=False``, the public alternative that was not
  chosen (what an mcap without ``Writer.flush()`` gets).

    python -m bench.bench_log            # bench/results/log.json
    python -m bench.bench_log --iterations 30 --repeats 1 --out /tmp/log.json   # quick
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.bench_aols import iteration_seconds
from bench.results_io import write_results
from v2f_cli.learn import records as rec
from v2f_cli.registry.mcap_log import RunLogWriter

RESULTS = Path(__file__).parent / "results" / "log.json"
STEPS_PER_ITERATION = 16384


class BeforeWriter(RunLogWriter):
    """BEFORE, reference only: chunks ended through mcap's private method, as the
    log did before it used ``Writer.flush()``. Not for use outside this benchmark."""

    chunked = True

    def flush(self) -> None:
        if self._closed:
            return
        finalize = getattr(self._writer, "_Writer__finalize_chunk", None)
        if finalize is not None:
            finalize()
        self._file.flush()
        self._last_flush = time.monotonic()


class UnchunkedWriter(RunLogWriter):
    """The public alternative not chosen: every record straight to the file, uncompressed."""

    chunked = False


WRITERS: dict[str, tuple[type[RunLogWriter], str]] = {
    "before": (BeforeWriter, "zstd chunks ended by mcap's private _Writer__finalize_chunk"),
    "after": (RunLogWriter, "zstd chunks ended by mcap's public Writer.flush()"),
    "unchunked": (UnchunkedWriter, "use_chunking=False (alternative, not chosen)"),
}


def write_log(writer_cls: type[RunLogWriter], path: Path, batches) -> float:
    """Seconds to write ``batches`` as the trainer does: its records, then flush()."""
    t = time.perf_counter()
    with writer_cls(path) as log:
        for batch in batches:
            for topic, record in batch:
                log.write(topic, record)
            log.flush()
    return time.perf_counter() - t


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
    parser.add_argument("--repeats", type=int, default=5, help="rounds; the median time counts")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    batches = [records_for(i, args.episodes) for i in range(args.iterations)]
    names = [n for n in WRITERS if n != "after" or RunLogWriter.chunked]
    if not RunLogWriter.chunked:
        print("this mcap has no Writer.flush(): the log writes unchunked, 'after' is left out")
    times: dict[str, list[float]] = {name: [] for name in names}
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            for name in names:  # interleaved, so a busy moment hits every writer alike
                path = Path(tmp) / f"{name}.mcap"
                times[name].append(write_log(WRITERS[name][0], path, batches))
                sizes[name] = path.stat().st_size
    it_s, source = iteration_seconds(None)
    variants = {}
    for name in names:
        per_iteration_ms = 1000 * float(np.median(times[name])) / args.iterations
        variants[name] = {
            "writer": WRITERS[name][1],
            "ms_per_iteration": per_iteration_ms,
            "ms_per_iteration_runs": [1000 * t / args.iterations for t in times[name]],
            "share_of_iteration": per_iteration_ms / 1000 / it_s,
            "bytes_per_iteration": sizes[name] / args.iterations,
            "bytes_per_1m_steps": sizes[name] / args.iterations * 1e6 / STEPS_PER_ITERATION,
        }
        v = variants[name]
        print(
            f"{name:>9}: {per_iteration_ms:.3f} ms per iteration "
            f"({100 * v['share_of_iteration']:.4f}% of a {it_s:.1f} s iteration), "
            f"{v['bytes_per_iteration']:.0f} B per iteration, "
            f"{v['bytes_per_1m_steps'] / 1e6:.3f} MB per 1M steps  [{v['writer']}]"
        )
    current = variants["after" if "after" in variants else "unchunked"]
    results = {
        "iterations": args.iterations,
        "episodes_per_iteration": args.episodes,
        "repeats": args.repeats,
        "iteration_seconds_source": source,
        # the log's writer as it is
        "ms_per_iteration": current["ms_per_iteration"],
        "share_of_iteration": current["share_of_iteration"],
        "bytes_per_iteration": current["bytes_per_iteration"],
        "bytes_per_1m_steps": current["bytes_per_1m_steps"],
        "variants": variants,
    }
    write_results(args.out, results)
    return results


if __name__ == "__main__":
    main()
