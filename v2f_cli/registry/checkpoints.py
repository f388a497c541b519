"""Checkpoints: written atomically, loaded with ``weights_only=True``.

A checkpoint holds tensors (network and optimiser state) and one JSON string
with everything else (RNG states, AOLS state, env state, counters). JSON keeps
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
from v2f_cli.registry.storage import write_atomic


def save_checkpoint(path: Path, tensors: dict[str, Any], meta: dict[str, Any]) -> None:
    """Serialise in memory, then replace the file atomically: a crash or a failed write
    keeps the last good one. (torch.save straight to a file reports a full disk as
    its own RuntimeError, without the errno; a plain write reports it as it is.)"""
    buffer = io.BytesIO()
    torch.save({"tensors": tensors, "meta": json.dumps(meta)}, buffer)
    write_atomic(path, buffer.getvalue())


def load_checkpoint(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    if not path.is_file():
        raise UserError(f"no checkpoint at {path}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        return blob["tensors"], json.loads(blob["meta"])
    except Exception as err:  # torch raises many types for a damaged file
        raise UserError(f"checkpoint {path} cannot be read: {err}".splitlines()[0]) from None
