"""Run folders: creation with an exclusive mkdir, lookup by id or path, listing.

Layout of one run::

    runs/<id>/run.json        the RunRecord
    runs/<id>/log.mcap        every time series
    runs/<id>/checkpoints/    last.pt, for resume
    runs/<id>/policies/       one snapshot per CCS member
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from pydantic import ValidationError

from v2f_cli.errors import StorageError, UserError
from v2f_cli.registry.run_record import RunRecord, now_iso
from v2f_cli.registry.schema import RUN_RECORD
from v2f_cli.registry.storage import write_atomic

RUN_FILE = "run.json"
LOG_FILE = "log.mcap"
TRAIN_LOCK = ".train.lock"
ENV_RUNS_DIR = "V2F_RUNS_DIR"


def resolve_runs_dir(override: str | Path | None = None) -> Path:
    """--runs-dir, else $V2F_RUNS_DIR, else ./runs."""
    if override:
        return Path(override)
    return Path(os.environ.get(ENV_RUNS_DIR) or "runs")


def make_run_id(env: str, algo: str, when: datetime | None = None) -> str:
    """An id that reads as what it is: time, env, algorithm and a short random tail."""
    when = when or datetime.now()
    env_part = "".join(c if c.isalnum() else "-" for c in env).strip("-").lower()
    return f"{when:%Y%m%d-%H%M%S}-{env_part}-{algo}-{secrets.token_hex(2)}"


class RunFolder:
    """One run's folder and its record."""

    def __init__(self, path: Path):
        self.path = Path(path)

    @property
    def record_path(self) -> Path:
        return self.path / RUN_FILE

    @property
    def log_path(self) -> Path:
        return self.path / LOG_FILE

    @property
    def checkpoints(self) -> Path:
        return self.path / "checkpoints"

    @property
    def policies(self) -> Path:
        return self.path / "policies"

    @property
    def last_checkpoint(self) -> Path:
        return self.checkpoints / "last.pt"

    def load(self) -> RunRecord:
        """The record, refused in one line if it is of another schema version."""
        try:
            data = json.loads(self.record_path.read_text())
        except FileNotFoundError:
            raise UserError(f"{self.path} is not a run folder (no {RUN_FILE})") from None
        except (json.JSONDecodeError, OSError) as err:
            raise self._invalid(err) from None
        if not isinstance(data, dict):
            raise self._invalid("not a JSON object")
        RUN_RECORD.check(self.record_path, data.get("schema_version"))
        try:
            return RunRecord.model_validate(data)
        except ValidationError as err:
            raise self._invalid(err) from None

    def _invalid(self, err: object) -> UserError:
        first = str(err).splitlines()[0]
        return UserError(f"{self.record_path} is not a valid run record: {first}")

    def save(self, record: RunRecord) -> None:
        """Write run.json atomically, so a crash never leaves half a record."""
        record.updated = now_iso()
        write_atomic(self.record_path, record.model_dump_json(indent=2) + "\n")

    def update(self, **changes) -> RunRecord:
        record = self.load()
        for key, value in changes.items():
            setattr(record, key, value)
        self.save(record)
        return record


@contextmanager
def training_lock(folder: RunFolder) -> Iterator[None]:
    """Hold the run's training lock for the block: one `v2f train` per run at a time.

    An advisory ``flock`` on ``runs/<id>/.train.lock``: the operating system drops it
    when the holder exits, however it exits, so a killed run never leaves it held.
    A second holder is refused at once, in one line.
    """
    import fcntl

    path = folder.path / TRAIN_LOCK
    try:
        handle = open(path, "a")  # noqa: SIM115 - closed in the finally below
    except OSError as err:
        raise StorageError(path, err) from None
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UserError(
                f"run {folder.path.name} is being trained by another v2f process; wait for it "
                "to end (or stop it), then resume"
            ) from None
        yield
    finally:
        handle.close()


def _writable_runs_dir(runs_dir: Path) -> Path:
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(
            f"cannot create runs dir {runs_dir}: {err.strerror}; pick another with --runs-dir"
        ) from None
    if not os.access(runs_dir, os.W_OK | os.X_OK):
        raise UserError(f"runs dir {runs_dir} is not writable; pick another with --runs-dir")
    return runs_dir


def create_run(runs_dir: Path, record_fields: dict) -> tuple[RunFolder, RunRecord]:
    """Make a new run folder (exclusive mkdir: two runs never share one) and its record."""
    runs_dir = _writable_runs_dir(runs_dir)
    for _ in range(20):
        run_id = make_run_id(record_fields["env"], record_fields["algo"])
        path = runs_dir / run_id
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as err:
            raise UserError(f"cannot create a run in {runs_dir}: {err.strerror}") from None
        break
    else:  # pragma: no cover - 20 collisions of a random tail within one second
        raise UserError(f"could not find a free run id in {runs_dir}")
    (path / "checkpoints").mkdir()
    (path / "policies").mkdir()
    record = RunRecord(id=run_id, command=list(sys.argv), **record_fields)
    folder = RunFolder(path)
    folder.save(record)
    return folder, record


def open_run(ref: str | Path, runs_dir: Path | None = None) -> RunFolder:
    """A run by path, or by id inside the runs dir; one clear error otherwise."""
    ref_path = Path(ref)
    candidates = [ref_path]
    if runs_dir is not None and not ref_path.is_absolute():
        candidates.append(runs_dir / ref_path)
    for path in candidates:
        if (path / RUN_FILE).is_file():
            return RunFolder(path)
    for path in candidates:
        if path.is_dir():
            raise UserError(f"{path} is not a run folder (no {RUN_FILE})")
    where = f" or in {runs_dir}" if runs_dir is not None else ""
    raise UserError(f"no run '{ref}' as a path{where}; see 'v2f runs list'")


@dataclass
class RunListing:
    """The registry's runs: those this v2f reads, oldest first, and for each run folder
    it cannot read (damaged, or of another schema version) the one line saying why."""

    runs: list[tuple[RunFolder, RunRecord]] = field(default_factory=list)
    unreadable: list[str] = field(default_factory=list)


def scan_runs(runs_dir: Path) -> RunListing:
    """Every run folder in ``runs_dir``, read or with the reason it could not be."""
    listing = RunListing()
    if not runs_dir.is_dir():
        return listing
    for path in sorted(runs_dir.iterdir()):
        if not (path / RUN_FILE).is_file():
            continue
        folder = RunFolder(path)
        try:
            listing.runs.append((folder, folder.load()))
        except UserError as err:
            listing.unreadable.append(str(err))
    listing.runs.sort(key=lambda item: (item[1].created, item[1].id))
    return listing


def list_runs(runs_dir: Path) -> list[tuple[RunFolder, RunRecord]]:
    """Every readable run in the registry, oldest first; unreadable folders are skipped."""
    return scan_runs(runs_dir).runs


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def shown_status(record: RunRecord) -> str:
    """The status as it truly stands: a 'running' run whose process is gone is stale."""
    if record.status != "running":
        return record.status
    if record.host == socket.gethostname() and not _process_alive(record.pid):
        return "running (stale)"
    return "running"
