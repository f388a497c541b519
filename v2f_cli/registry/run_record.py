"""run.json: what a run is, how it was configured, and how it stands."""

from __future__ import annotations

import os
import platform
import socket
from datetime import datetime, timezone
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Status = Literal["running", "finished", "failed", "interrupted"]


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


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
    steps: int = 0
    iterations: int = 0
    episodes: int = 0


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
    summary: dict[str, Any] = Field(
        default_factory=dict, description="What the run produced: selected policy, CCS size, ..."
    )
    pid: int = Field(default_factory=os.getpid)
    host: str = Field(default_factory=socket.gethostname)
