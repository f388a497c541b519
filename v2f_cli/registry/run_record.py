"""run.json: what a run is, how it was configured, and how it stands."""

from __future__ import annotations

import os
import platform
import socket
from datetime import UTC, datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, computed_field

from v2f_cli.registry.schema import RUN_RECORD

Status = Literal["running", "finished", "failed", "interrupted"]


def now_iso() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def collect_versions() -> dict[str, str]:
    """Versions of what shaped the run's numbers."""
    import importlib.metadata as md

    versions = {"python": platform.python_version()}
    for dist in ("v2f", "torch", "gymnasium", "mujoco", "numpy", "scipy", "mcap"):
        try:
            versions[dist] = md.version(dist)
        except md.PackageNotFoundError:
            versions[dist] = "not installed"
    return versions


ReplayPurpose = Literal["values", "initial", "warm", "selection"]


class ReplayCount(BaseModel):
    """Deterministic replay episodes played for one purpose, and their env steps."""

    model_config = ConfigDict(extra="forbid")

    episodes: int = 0
    steps: int = 0


class Replays(BaseModel):
    """The replays that steer training, by purpose: env steps the run pays beside its
    training steps. Counted as each replay completes; a replay a stop cut short is
    redone on resume and counted once, so a resumed run counts as an uninterrupted one."""

    model_config = ConfigDict(extra="forbid")

    values: ReplayCount = Field(
        default_factory=ReplayCount,
        description="The segment ends' values handed to AOLS (value_by = eval).",
    )
    initial: ReplayCount = Field(
        default_factory=ReplayCount, description="The untrained policy's value (initial_member)."
    )
    warm: ReplayCount = Field(
        default_factory=ReplayCount,
        description="The warm start's part-way members' values (warm_members).",
    )
    selection: ReplayCount = Field(
        default_factory=ReplayCount,
        description="Ranking S and the refined policy for --prefer (select_episodes each).",
    )

    def add(self, purpose: ReplayPurpose, episodes: int, steps: int) -> None:
        count = getattr(self, purpose)
        count.episodes += episodes
        count.steps += steps

    @property
    def counts(self) -> list[ReplayCount]:
        return [self.values, self.initial, self.warm, self.selection]

    @property
    def steps(self) -> int:
        return sum(c.steps for c in self.counts)

    @property
    def episodes(self) -> int:
        return sum(c.episodes for c in self.counts)


class Totals(BaseModel):
    """How far training got: written at every checkpoint and at the end."""

    steps: int = 0
    iterations: int = 0
    episodes: int = 0
    replays: Replays = Field(default_factory=Replays)
    checkpoint_at: str | None = Field(None, description="When the last checkpoint was written.")

    # Written into run.json for its readers, derived from ``replays`` (never stored apart)
    @computed_field(description="Env steps of the replays that steer training, in all.")  # type: ignore[prop-decorator]
    @property
    def replay_steps(self) -> int:
        return self.replays.steps

    @computed_field(description="Their episodes, in all.")  # type: ignore[prop-decorator]
    @property
    def replay_episodes(self) -> int:
        return self.replays.episodes


class CcsPolicy(BaseModel):
    """A policy AOLS kept in S: its snapshot, the raw values measured at its segment's
    end (mean undiscounted returns of the training episodes) and the weight it was
    trained under (on normalised objectives); None for the untrained policy that
    ``initial_member`` offers S before any training. ``warm_members``' snapshots
    (warm1, ...) carry the preference weight the warm start trains under."""

    snapshot: str
    raw: list[float]
    weight: list[float] | None


class CcsMember(CcsPolicy):
    """A CCS member as the finished run ranked it under its preference."""

    utility_training: float = Field(description="Preference utility of the training values.")
    utility: float = Field(description="The utility the run ranked by (selection or training).")
    selection_returns: list[float] | None = Field(
        None, description="Mean raw returns of the held-out deterministic selection replays."
    )
    utility_selection: float | None = Field(
        None, description="Preference utility of the selection replays."
    )


class RefinedPolicy(CcsMember):
    """The preference refinement's result (``refine_share``): the final policy, trained
    from the selected member under the --prefer weight, ranked by the same rule as S."""

    start: str | None = Field(description="The CCS member the refinement trained on.")
    steps: int = Field(description="Env steps the refinement trained for.")


class FinalBound(BaseModel):
    """AOLS's corners when the run ended, over the whole simplex (the deltas are the
    summary's): S is the partial CCS of all of it, whatever region the last phase
    proposed weights in."""

    corner_weights: list[list[float]]
    improvements: list[float | None] = Field(description="At each corner; None: infinite.")
    marginal_weight: list[float] | None
    converged: bool


class RunSummary(BaseModel):
    """What a finished (or stopped) run produced. Empty until training ends."""

    selected: str | None = Field(None, description="The reported policy's snapshot id.")
    preference: list[float] | None = Field(None, description="Weights on raw values (--prefer).")
    selected_by: Literal["eval", "training", "final policy"] | None = Field(
        None, description="eval (held-out replays), training, or 'final policy'."
    )
    ccs: list[CcsMember] = Field(default_factory=list, description="S, ranked; in AOLS order.")
    refined: RefinedPolicy | None = Field(
        None, description="The preference refinement's policy (refine_share > 0), not in S."
    )
    snapshots: list[str] = Field(default_factory=list, description="Every snapshot saved.")
    W: list[list[float]] | None = Field(None, description="The final IORM (PPO_CCS).")
    delta_max: float | None = Field(
        None, description="AOLS's final Delta_max over the whole simplex (None: infinite)."
    )
    delta_r: float | None = Field(
        None, description="AOLS's final Delta_r, over the same weights as delta_max."
    )
    final_bound: FinalBound | None = Field(
        None,
        description="The corners behind delta_max, over the whole simplex (None: PPO).",
    )

    @property
    def ccs_snapshots(self) -> list[str]:
        return [m.snapshot for m in self.ccs]

    @property
    def offered(self) -> list[str]:
        """Every policy the run offers a user: its CCS members, then the selected one and
        the refined one where they are not among them (a PPO run: its one policy)."""
        offered = list(self.ccs_snapshots)
        for extra in (self.selected, self.refined.snapshot if self.refined else None):
            if extra and extra not in offered:
                offered.append(extra)
        return offered


class RunRecord(BaseModel):
    """The record of one run, kept in ``runs/<id>/run.json``."""

    model_config = ConfigDict(extra="forbid")

    schema_version: int = Field(
        RUN_RECORD.version,
        description="The layout of this record; a v2f reads only its own (registry/schema.py).",
    )
    id: str
    env: str
    algo: str
    label: str = Field(description="Method label used in comparison tables, e.g. 'PPO (Rfor)'.")
    status: Status = "running"
    error: str | None = None
    created: str = Field(default_factory=now_iso)
    updated: str = Field(default_factory=now_iso)
    seed: int = 0
    config: dict[str, Any] = Field(default_factory=dict, description="The full resolved config.")
    objectives: list[str] = Field(default_factory=list)
    objective_scales: list[float] | None = None
    versions: dict[str, str] = Field(default_factory=collect_versions)
    command: list[str] = Field(default_factory=list)
    totals: Totals = Field(default_factory=Totals)
    summary: RunSummary = Field(default_factory=RunSummary)
    pid: int = Field(default_factory=os.getpid)
    host: str = Field(default_factory=socket.gethostname)
