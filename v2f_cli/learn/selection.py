"""Which CCS member a run reports: the best under the preference, on held-out replays.

The values in S are returns of the *stochastic* training policy, while every
table and explanation shows *deterministic* replays (``v2f eval``), and the two
can rank the members differently (on Ant, by hundreds). So the selected policy
is chosen by replaying each member deterministically for a few episodes on
seeds that ``v2f eval`` does not use by default (``SELECTION_SEED`` on), which
keeps the reported numbers free of the selection's own luck. ``select_by =
"training"`` chooses by the training returns instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.learn.evaluate import run_episodes
from v2f_cli.learn.snapshots import load_snapshot

#: Episodes used for selection start at this seed; `v2f eval` starts at 0.
SELECTION_SEED = 10_000


def select_member(
    members: list[dict],
    preference: np.ndarray,
    preset: EnvPreset,
    policies: Path,
    by: str,
    episodes: int,
) -> str:
    """Fill each member's utilities and return the selected snapshot id.

    Each member dict has ``snapshot`` and ``raw`` (training returns); this adds
    ``utility_training`` and, when selecting by evaluation, ``selection_returns``
    and ``utility_selection``; ``utility`` is the one the choice used.
    """
    for m in members:
        m["utility_training"] = float(preference @ np.asarray(m["raw"]))
        m["utility"] = m["utility_training"]
        if by == "eval" and episodes > 0:
            policy = load_snapshot(policies / f"{m['snapshot']}.pt")
            results = run_episodes(preset, policy, episodes, SELECTION_SEED)
            returns = np.mean([r.returns for r in results], axis=0)
            m["selection_returns"] = returns.tolist()
            m["utility_selection"] = float(preference @ returns)
            m["utility"] = m["utility_selection"]
    return max(members, key=lambda m: m["utility"])["snapshot"]
