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
from v2f_cli.learn.replays import OnEpisode, play_policies
from v2f_cli.registry.run_record import CcsMember, CcsPolicy

#: Episodes used for selection start at this seed; `v2f eval` starts at 0.
SELECTION_SEED = 10_000
#: Segment-end replays (``value_by = "eval"``) start at this seed: neither `v2f eval`'s
#: default nor the selection's, so no reported number reuses the episodes S was built on.
VALUE_SEED = 20_000


def rank_members(
    members: list[CcsPolicy],
    preference: np.ndarray,
    preset: EnvPreset,
    policies: Path,
    by: str,
    episodes: int,
    pixels: bool = False,
    on_episode: OnEpisode | None = None,
) -> list[CcsMember]:
    """Each member with its utilities under ``preference``: of the training values,
    and, when selecting by evaluation, of ``episodes`` held-out deterministic replays
    (all members' at once, :func:`~v2f_cli.learn.replays.play_policies`); ``utility``
    is the one the choice uses. ``on_episode`` is told of each replayed episode."""
    replayed: list[list | None] = [None] * len(members)
    if by == "eval" and episodes > 0 and members:
        paths = [policies / f"{m.snapshot}.pt" for m in members]
        played = play_policies(
            preset, paths, episodes, SELECTION_SEED, on_episode=on_episode, pixels=pixels
        )
        replayed = list(played)
    ranked = []
    for m, results in zip(members, replayed, strict=True):
        training = float(preference @ np.asarray(m.raw))
        returns, selection = None, None
        if results is not None:
            mean = np.mean([r.returns for r in results], axis=0)
            returns, selection = mean.tolist(), float(preference @ mean)
        ranked.append(
            CcsMember(
                **m.model_dump(),
                utility_training=training,
                utility=training if selection is None else selection,
                selection_returns=returns,
                utility_selection=selection,
            )
        )
    return ranked


def best_member(ranked: list[CcsMember]) -> CcsMember:
    """The member with the highest utility (the first of equals)."""
    return max(ranked, key=lambda m: m.utility)
