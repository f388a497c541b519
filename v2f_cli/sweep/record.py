"""A sweep's record: which run each trial became, and how it ended.

Kept as ``<runs dir>/sweeps/<sweep id>.json`` (written atomically, by the driver
only). The sweep id is the file's name plus a digest of every trial's settings,
so running the same sweep file again finds its record: finished trials are
skipped, interrupted and failed ones are resumed from their run folder.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, Field, ValidationError

from v2f_cli.errors import UserError
from v2f_cli.registry.run_record import now_iso
from v2f_cli.registry.schema import SWEEP_RECORD
from v2f_cli.registry.storage import write_atomic
from v2f_cli.sweep.spec import SweepSpec

SWEEPS_DIR = "sweeps"

TrialStatus = Literal["pending", "running", "finished", "failed", "interrupted"]


class TrialRecord(BaseModel):
    key: str
    env: str
    label: str
    seed: int
    status: TrialStatus = "pending"
    run: str | None = Field(None, description="The run id in the registry, once it has one.")
    error: str | None = None
    wall_seconds: float | None = Field(None, description="Of its last attempt.")


class SweepRecord(BaseModel):
    schema_version: int = Field(
        SWEEP_RECORD.version,
        description="The layout of this record; a v2f reads only its own (registry/schema.py).",
    )
    id: str
    spec: SweepSpec
    created: str = Field(default_factory=now_iso)
    updated: str = Field(default_factory=now_iso)
    trials: list[TrialRecord]

    def trial(self, key: str) -> TrialRecord:
        return next(t for t in self.trials if t.key == key)

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for t in self.trials:
            out[t.status] = out.get(t.status, 0) + 1
        return out


def sweeps_dir(runs_dir: Path) -> Path:
    return runs_dir / SWEEPS_DIR


def record_path(runs_dir: Path, sweep_id: str) -> Path:
    return sweeps_dir(runs_dir) / f"{sweep_id}.json"


def open_or_create(runs_dir: Path, spec: SweepSpec) -> SweepRecord:
    """The sweep's record: the one kept from an earlier start, else a new one."""
    path = record_path(runs_dir, spec.id)
    if path.is_file():
        return load_record(path)
    trials = [TrialRecord(key=t.key, env=t.env, label=t.label, seed=t.seed) for t in spec.trials()]
    record = SweepRecord(id=spec.id, spec=spec, trials=trials)
    save_record(runs_dir, record)
    return record


def load_record(path: Path) -> SweepRecord:
    """The record, refused in one line if it is of another schema version."""
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
        SWEEP_RECORD.check(path, data.get("schema_version"))
        return SweepRecord.model_validate(data)
    except (OSError, ValidationError, ValueError) as err:
        first = str(err).splitlines()[0]
        raise UserError(f"{path} is not a valid sweep record: {first}") from None


def save_record(runs_dir: Path, record: SweepRecord) -> None:
    record.updated = now_iso()
    write_atomic(record_path(runs_dir, record.id), record.model_dump_json(indent=2) + "\n")


def find_sweep(runs_dir: Path, ref: str) -> SweepRecord:
    """A sweep by id, by a unique prefix of it, or by the path of its record."""
    if Path(ref).is_file():
        return load_record(Path(ref))
    known = sorted(sweeps_dir(runs_dir).glob("*.json")) if sweeps_dir(runs_dir).is_dir() else []
    matches = [p for p in known if p.stem == ref] or [p for p in known if p.stem.startswith(ref)]
    if len(matches) != 1:
        names = ", ".join(p.stem for p in known) or "none"
        what = "no" if not matches else "more than one"
        raise UserError(f"{what} sweep '{ref}' in {sweeps_dir(runs_dir)} (sweeps: {names})")
    return load_record(matches[0])


def list_sweeps(runs_dir: Path) -> tuple[list[SweepRecord], list[str]]:
    """The sweeps this v2f reads, oldest first, and one line for each record it cannot
    read (damaged, or of another schema version) saying why."""
    folder = sweeps_dir(runs_dir)
    if not folder.is_dir():
        return [], []
    out, unreadable = [], []
    for path in sorted(folder.glob("*.json")):
        try:
            out.append(load_record(path))
        except UserError as err:
            unreadable.append(str(err))
    return sorted(out, key=lambda r: r.created), unreadable
