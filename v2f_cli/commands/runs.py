"""`v2f runs`: the run registry."""

from __future__ import annotations

import typer

app = typer.Typer(help="List and inspect runs in the registry.", no_args_is_help=True)
