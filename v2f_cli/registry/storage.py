"""Writing the files v2f owns: whole or not at all, and a failure that says which file.

Every file a reader may open while it is being replaced (run.json, checkpoints,
snapshots, eval-cache entries) is written to a temporary file next to it, made
durable (fsync) and renamed over the old one, so a reader, a crash or a kill
sees either the old file or the new one, never half of one. A write that fails
(a full disk, an I/O error, a file over the size limit, a permission taken
away) removes its temporary file, leaves the old file as it was, and raises
:class:`~v2f_cli.errors.StorageError` naming the file.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from v2f_cli.errors import StorageError


def temporary_path(path: Path) -> Path:
    """A temporary name next to ``path``, private to this process."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def write_atomic(path: Path, data: bytes | str) -> None:
    """Replace ``path`` by ``data`` atomically; a failure leaves the old file and no
    temporary one."""
    path = Path(path)
    blob = data.encode() if isinstance(data, str) else data
    tmp = temporary_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            f.write(blob)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as err:
        remove_quietly(tmp)
        raise StorageError(path, err) from None


def remove_quietly(path: Path) -> None:
    """Remove a temporary file if it is there; a failure to do so changes nothing."""
    with contextlib.suppress(OSError):
        path.unlink(missing_ok=True)
