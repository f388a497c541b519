"""The era of records this v2f reads: one schema version per kind of record.

Every file v2f writes and reads back later (run.json, a run's checkpoint, its policy
snapshots, a sweep's record) carries the version of its layout, stamped when it is
written. A reader refuses a file of any other version, or of none (written before
records carried one), in one line that says what to do: v2f keeps no readers of
older layouts, so no reader has to know two eras.

One constant per kind, not one for all: a change to one layout (say the trainer's
checkpoint) leaves the others readable, so the finished runs of an older checkpoint
still evaluate and explain. Raise a kind's version whenever its layout changes in a
way its reader would misread.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from v2f_cli.errors import UserError


@dataclass(frozen=True)
class RecordKind:
    """One kind of record: the name a message gives it, the version of its layout that
    this v2f writes and reads, and what a user can do with one of another version."""

    name: str
    version: int
    remedy: str

    def check(self, path: Path | str, found: object) -> None:
        """Refuse (a UserError, one line) a record whose version is not this v2f's."""
        if found == self.version and type(found) is int:
            return
        shown = "none (written before records had one)" if found is None else repr(found)
        raise UserError(
            f"{path} is a {self.name} of schema version {shown}; this v2f reads version "
            f"{self.version}: {self.remedy}"
        )


RUN_RECORD = RecordKind(
    "run record", 1, "open it with the v2f release that wrote it, or train the run again"
)
CHECKPOINT = RecordKind(
    "checkpoint", 1, "resume it with the v2f release that wrote it, or train the run again"
)
SNAPSHOT = RecordKind(
    "policy snapshot", 1, "replay it with the v2f release that wrote it, or train the run again"
)
SWEEP_RECORD = RecordKind(
    "sweep record",
    1,
    "go on with the v2f release that wrote it, or move the record away to start the sweep afresh",
)
