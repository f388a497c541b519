"""What the learner writes to the run log, one pydantic model per topic.

Timing fields (``steps_per_second``, ``wall_seconds``) are the only ones that
differ between two runs with the same seed; determinism tests leave them out.
"""

from __future__ import annotations

from v2f_cli.registry.mcap_log import Record

TOPIC_UPDATE = "/train/update"
TOPIC_EPISODE = "/train/episode"
TOPIC_IORM = "/iorm"
TOPIC_CCS = "/ccs"
TOPIC_EVAL = "/eval"
TIMING_FIELDS = ("steps_per_second", "wall_seconds")
#: The PPO statistics an UpdateRecord carries, as ppo_update returns them.
UPDATE_STATS = (
    "policy_loss",
    "value_loss",
    "value_loss_per_objective",
    "entropy",
    "approx_kl",
    "clip_fraction",
    "explained_variance",
    "grad_norm",
)
#: The AOLS summary fields a CcsRecord carries, as AOLS.summary() names them.
CCS_SUMMARY = (
    "members",
    "corner_weights",
    "improvements",
    "marginal_weight",
    "delta_max",
    "delta_r",
    "converged",
)


class UpdateRecord(Record):
    iteration: int
    phase: int
    segment: int
    weight: list[float]
    policy_loss: float
    value_loss: float
    value_loss_per_objective: list[float]
    entropy: float
    approx_kl: float
    clip_fraction: float
    explained_variance: list[float]
    grad_norm: float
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


class CcsRecord(Record):
    phase: int
    segment: int
    episodes: int
    weight: list[float]
    measured: list[float]
    measured_raw: list[float]
    entered: bool
    snapshot: str | None
    members: list[dict]
    corner_weights: list[list[float]]
    improvements: list[float | None]
    marginal_weight: list[float] | None
    delta_max: float | None
    delta_r: float | None
    converged: bool


class EvalRecord(Record):
    policy: str
    episodes: int
    seed: int
    mean: list[float]
    std: list[float]
    scalar_mean: float
    scalar_std: float
    length_mean: float
