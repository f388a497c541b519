"""The trainer's state in a checkpoint, beside its tensors: one typed model, whole.

``checkpoints/last.pt`` keeps the tensors (network, optimiser, the two RNG states)
as tensors and this model as its JSON part. Every field is required and no other is
allowed, so a checkpoint restores all of it or is refused; the schema version in
the file (:data:`~v2f_cli.registry.schema.CHECKPOINT`) says which layout it is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from v2f_cli.errors import UserError
from v2f_cli.registry.checkpoints import load_checkpoint, save_checkpoint
from v2f_cli.registry.run_record import CcsMember, Replays
from v2f_cli.registry.schema import CHECKPOINT


class WaitingPolicy(BaseModel):
    """A part-way policy of the warm start (``warm_members``), measured and saved, that
    waits for the phases to end to be offered to S."""

    model_config = ConfigDict(extra="forbid")

    name: str
    raw: list[float]  # its replays' mean raw returns
    weight: list[float]  # the weight the warm start trained under


class TrainerState(BaseModel):
    """Everything besides tensors that a resumed run needs to go on exactly."""

    model_config = ConfigDict(extra="forbid")

    iteration: int  # iterations completed
    segment_index: int  # the segment in progress
    segment_iteration: int  # iterations done in that segment
    step: int
    episodes: int
    weight: list[float]
    scales: list[float] | None  # None until the first rollout fixes them
    obs_norm: dict[str, Any] | None  # the normaliser's own state_dict
    env: dict[str, Any]  # the vector env's own get_state
    schedule: dict[str, Any]  # the weight schedule's own state_dict
    segment_episodes: list[list[float]]  # raw returns, this segment
    last_episodes: list[list[float]]  # raw returns, last iteration
    snapshots: list[str]
    policy_source: str | None
    ranking: list[CcsMember] | None
    refined_from: str | None
    waiting: list[WaitingPolicy]
    # the last iteration has trained and logged, but its replays (a part-way member,
    # the segment's end) are still to play: a stop dropped them, a resume plays them
    replays_due: bool
    replays: Replays  # the replays played so far, by purpose


def save_trainer_checkpoint(path: Path, tensors: dict[str, Any], state: TrainerState) -> None:
    save_checkpoint(path, tensors, state.model_dump(), CHECKPOINT)


def load_trainer_checkpoint(path: Path) -> tuple[dict[str, Any], TrainerState]:
    """A run's checkpoint: its tensors and its state, whole. One of another schema
    version, or whose state lacks a field, has an unknown one or one of the wrong
    type, is refused in one line (one of this version always has them all)."""
    tensors, meta = load_checkpoint(path, CHECKPOINT)
    try:
        return tensors, TrainerState.model_validate(meta)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        raise UserError(
            f"checkpoint {path} holds no trainer state this v2f reads ({where}: {first['msg']}); "
            "train the run again"
        ) from None
