"""Digest of a run's deterministic log messages, to check that a refactor changed nothing.

    python -m bench.log_digest RUN [RUN ...] [--dump FILE.json]

For each run it prints, per topic (``/train/update``, ``/train/episode``,
``/iorm``, ``/ccs``), the message count and a SHA-256 over the messages in file
order with the timing fields (steps/s, wall seconds) left out; the same seed
and settings must give the same digests before and after a change that claims
to keep behaviour. ``--dump`` writes the messages themselves, to diff them.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

from v2f_cli.learn.records import TIMING_FIELDS
from v2f_cli.registry.mcap_log import read_log

TOPICS = ("/train/update", "/train/episode", "/iorm", "/ccs")


def deterministic_messages(run: Path) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {t: [] for t in TOPICS}
    for m in read_log(run / "log.mcap", TOPICS):
        out[m.topic].append({k: v for k, v in m.data.items() if k not in TIMING_FIELDS})
    return out


def digest(messages: list[dict]) -> str:
    h = hashlib.sha256()
    for m in messages:
        h.update(json.dumps(m, sort_keys=True).encode())
    return h.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--dump", type=Path)
    args = parser.parse_args()
    dump = {}
    for run in args.runs:
        messages = deterministic_messages(run)
        dump[run.name] = messages
        cells = ", ".join(f"{t} {len(ms)} {digest(ms)}" for t, ms in messages.items())
        print(f"{run.name}: {cells}")
    if args.dump is not None:
        args.dump.write_text(json.dumps(dump, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
