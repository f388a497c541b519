"""Apply the held-out selection (v2f_cli/learn/selection.py) to PPO_CCS runs that were
trained before it existed, so every run of the reproduction selects the same way.

    python -m bench.reselect runs/repro

Only runs whose summary has no ``selected_by`` are touched; the choice they made by
training returns is kept as ``selected_training``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from v2f_cli.config import TrainConfig
from v2f_cli.envs.presets import get_preset
from v2f_cli.learn.selection import select_member
from v2f_cli.registry.runs import list_runs


def main(argv: list[str] | None = None) -> None:
    runs_dir = Path((argv or sys.argv[1:] or ["runs/repro"])[0])
    for folder, record in list_runs(runs_dir):
        s = record.summary
        if record.algo != "ppo-ccs" or record.status != "finished" or "selected_by" in s:
            continue
        cfg = TrainConfig.model_validate(record.config)
        members = [{k: m[k] for k in ("snapshot", "raw", "weight")} for m in s["ccs"]]
        selected = select_member(
            members,
            np.asarray(s["preference"]),
            get_preset(record.env),
            folder.policies,
            "eval",
            cfg.select_episodes,
        )
        s.update(
            ccs=members, selected=selected, selected_by="eval", selected_training=s["selected"]
        )
        folder.save(record)
        print(f"{record.id}: selected {selected} (by training returns: {s['selected_training']})")


if __name__ == "__main__":
    main()
