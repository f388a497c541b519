"""What the learner writes to the run log, one pydantic model per topic.

The models are the types that cross the layers: :func:`~v2f_cli.learn.ppo.ppo_update`
returns :class:`PPOStats`, AOLS's :meth:`~v2f_cli.ccs.aols.AOLS.summary` returns an
:class:`~v2f_cli.ccs.aols.AolsSummary`, and the records extend them, so a field
reaches the log, and the reports that read it back, by its declaration alone.

Timing fields (``steps_per_second``, ``wall_seconds``) are the only ones that
differ between two runs with the same seed; determinism tests leave them out.
"""

from __future__ import annotations

from pydantic import BaseModel

from v2f_cli.ccs.aols import AolsMember, AolsSummary
from v2f_cli.registry.mcap_log import Record
from v2f_cli.registry.run_record import CcsPolicy

TOPIC_UPDATE = "/train/update"
TOPIC_EPISODE = "/train/episode"
TOPIC_IORM = "/iorm"
TOPIC_CCS = "/ccs"
TOPIC_EVAL = "/eval"
TIMING_FIELDS = ("steps_per_second", "wall_seconds")


class PPOStats(BaseModel):
    """What one PPO update measured: means over the minibatches that were applied."""

    policy_loss: float
    value_loss: float  # summed over objectives
    value_loss_per_objective: list[float]
    entropy: float
    approx_kl: float  # the (ratio - 1) - log ratio estimator
    clip_fraction: float
    explained_variance: list[float]  # per objective, rollout values against returns
    grad_norm: float  # before clipping


class UpdateRecord(Record, PPOStats):
    """``/train/update``: one iteration's PPO statistics and where in the schedule it was."""

    iteration: int
    phase: int
    segment: int
    weight: list[float]
    steps_per_second: float
    wall_seconds: float


class EpisodeRecord(Record):
    env_index: int
    returns: list[float]
    scalar_return: float
    length: int
    terminated: bool


class IormRecord(Record):
    phase: int
    row: int
    W: list[list[float]]


class CcsRecordMember(AolsMember):
    """A member of S in the log: AOLS's id and normalised value, the learner's policy."""

    label: CcsPolicy


class CcsRecord(Record, AolsSummary):
    """``/ccs``: a segment's measured value, whether it entered S, and AOLS's state after."""

    phase: int
    segment: int
    episodes: int
    weight: list[float]
    measured: list[float]
    measured_raw: list[float]
    # What measured it: "training" (the episodes of the segment's last iteration) or
    # "eval" (deterministic replays, value_by = "eval"); training_raw is the former's
    # mean either way (None: no training episode ended in the segment).
    measured_by: str = "training"
    training_raw: list[float] | None = None
    entered: bool
    snapshot: str | None
    # A policy offered to S without a segment of its own (warm_members joining after
    # the phases: "warm1", ...); None for a segment's end.
    offered: str | None = None
    # Narrows AolsSummary's members: the label is the learner's policy (pydantic
    # validates it as such; mypy sees an override of the base's field type).
    members: list[CcsRecordMember]  # type: ignore[assignment]


class EvalRecord(Record):
    policy: str
    episodes: int
    seed: int
    mean: list[float]
    std: list[float]
    scalar_mean: float
    scalar_std: float
    length_mean: float
