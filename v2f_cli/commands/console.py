"""One place that decides how output reaches the terminal."""

from __future__ import annotations

import json
import sys
from typing import Any

from rich.console import Console


def stdout_console() -> Console:
    """A console on the current stdout (created per call, so test runners that swap
    sys.stdout see the output). Piped output gets a wide page instead of rich's
    80 columns, so ids and numbers are not cut."""
    console = Console(file=sys.stdout)
    if not console.is_terminal:
        console = Console(file=sys.stdout, width=200)
    return console


def print_json(data: Any) -> None:
    sys.stdout.write(json.dumps(data, indent=2) + "\n")
