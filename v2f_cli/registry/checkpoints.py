"""Checkpoints: written atomically, loaded with ``weights_only=True``.

A checkpoint (a run's ``last.pt``, or a policy snapshot) holds its schema version
(:mod:`v2f_cli.registry.schema`), tensors (network and optimiser state) and one JSON
string with everything else (RNG states, AOLS state, env state, counters). JSON keeps
the file loadable by torch's safe unpickler and keeps numbers exact: Python's
float repr round-trips.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import torch

from v2f_cli.errors import UserError
from v2f_cli.registry.schema import RecordKind
from v2f_cli.registry.storage import write_atomic


def save_checkpoint(
    path: Path, tensors: dict[str, Any], meta: dict[str, Any], kind: RecordKind
) -> None:
    """Serialise in memory, stamped with ``kind``'s schema version, then replace the file
    atomically: a crash or a failed write keeps the last good one. (torch.save straight
    to a file reports a full disk as its own RuntimeError, without the errno; a plain
    write reports it as it is.)"""
    buffer = io.BytesIO()
    blob = {"schema_version": kind.version, "tensors": tensors, "meta": json.dumps(meta)}
    torch.save(blob, buffer)
    write_atomic(path, buffer.getvalue())


def load_checkpoint(path: Path, kind: RecordKind) -> tuple[dict[str, Any], dict[str, Any]]:
    """The tensors and the JSON part of a ``kind`` file; one of another schema version
    is refused in one line."""
    if not path.is_file():
        raise UserError(f"no {kind.name} at {path}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        version = blob.get("schema_version")
    except Exception as err:  # torch raises many types for a damaged file
        raise UserError(f"{kind.name} {path} cannot be read: {err}".splitlines()[0]) from None
    kind.check(path, version)
    try:
        return blob["tensors"], json.loads(blob["meta"])
    except (KeyError, TypeError, ValueError) as err:
        raise UserError(f"{kind.name} {path} cannot be read: {err}".splitlines()[0]) from None
