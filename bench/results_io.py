"""Where every bench writes its figures: one JSON file, its folder made if need be."""

from __future__ import annotations

import json
from pathlib import Path


def write_results(path: Path, record: object) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=2) + "\n")
