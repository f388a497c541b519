"""run.json: what a run is, how it was configured, and how it stands."""

from __future__ import annotations

import os
import platform
import socket
from datetime import UTC, datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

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


class Totals(BaseModel):
    """How far training got: written at every checkpoint and at the end."""

    steps: int = 0
    iterations: int = 0
    episodes: int = 0
    checkpoint_at: str | None = Field(None, description="When the last checkpoint was written.")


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
        None,
        description=(
            "AOLS's final Delta_max over the whole simplex (None: infinite); in runs without "
            "final_bound, the last phase's region's."
        ),
    )
    delta_r: float | None = Field(
        None, description="AOLS's final Delta_r, over the same weights as delta_max."
    )
    final_bound: FinalBound | None = Field(
        None,
        description=(
            "The corners behind delta_max, over the whole simplex (None: PPO, or a run "
            "recorded before the final bound covered the whole simplex)."
        ),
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


#: What a setting was before run.json recorded it: records from before the engine
#: setting existed were stepped by the sync engine; from before policy reuse they
#: carried the one actor over (reuse = last); from before these settings they had no
#: refinement and trained on the CPU; from before segment-end replays AOLS got the
#: training returns; from before these settings they started at log std 0 with the
#: first phase; the selection replayed 5 episodes per member until its count was
#: recorded; S held no policy from before a run's training (initial_member) or part-way
#: through its warm start (warm_members) until those settings were recorded.
SETTINGS_BEFORE_RECORDED: dict[str, Any] = {
    "engine": "sync",
    "reuse": "last",
    "refine_share": 0.0,
    "device": "cpu",
    "value_by": "training",
    "log_std_init": 0.0,
    "warm_share": 0.0,
    "select_episodes": 5,
    "initial_member": False,
    "warm_members": 0,
}


class RunRecord(BaseModel):
    """The record of one run, kept in ``runs/<id>/run.json``."""

    model_config = ConfigDict(extra="forbid")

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

    @property
    def settings(self) -> dict[str, Any]:
        """The run's config with every setting it was trained with, also those that
        run.json did not record yet when it was made (``SETTINGS_BEFORE_RECORDED``)."""
        return SETTINGS_BEFORE_RECORDED | self.config
