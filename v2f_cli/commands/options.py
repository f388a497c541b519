"""Options shared by several commands."""

from __future__ import annotations

import typer

RUNS_DIR = typer.Option(
    None,
    "--runs-dir",
    help="Run registry folder (default: $V2F_RUNS_DIR, else ./runs).",
    show_default=False,
)
