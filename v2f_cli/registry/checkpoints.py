"""Checkpoints: written atomically, loaded with ``weights_only=True``.

A checkpoint holds tensors (network and optimiser state) and one JSON string
with everything else (RNG states, AOLS state, env state, counters). JSON keeps
the file loadable by torch's safe unpickler and keeps numbers exact: Python's
float repr round-trips.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

from v2f_cli.errors import UserError


def save_checkpoint(path: Path, tensors: dict[str, Any], meta: dict[str, Any]) -> None:
    """Write to a temporary file and rename over the old one: a crash keeps the last good one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save({"tensors": tensors, "meta": json.dumps(meta)}, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    if not path.is_file():
        raise UserError(f"no checkpoint at {path}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        return blob["tensors"], json.loads(blob["meta"])
    except Exception as err:  # torch raises many types for a damaged file
        raise UserError(f"checkpoint {path} cannot be read: {err}".splitlines()[0]) from None
