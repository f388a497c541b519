"""Options shared by several commands, and the choices of every ``--format``.

Each option is an ``Annotated`` type (typer's documented style): a command writes
``runs_dir: RunsDir = None``. This module imports typer and the standard library
only, so importing a command stays cheap.
"""

from __future__ import annotations

from enum import Enum, StrEnum
from pathlib import Path
from typing import Annotated

import typer


class TableOrJson(StrEnum):
    """``--format`` of envs, runs list, eval and ccs."""

    table = "table"
    json = "json"


class TextOrJson(StrEnum):
    """``--format`` of explain."""

    text = "text"
    json = "json"


class CompareFormat(StrEnum):
    """``--format`` of compare."""

    table = "table"
    markdown = "markdown"
    latex = "latex"
    csv = "csv"
    json = "json"


def format_option(choices: type[Enum]) -> typer.models.OptionInfo:
    """``--format`` with its choices listed in the help, the first one the default."""
    names = [c.value for c in choices]
    return typer.Option("--format", help=f"{', '.join(names[:-1])} or {names[-1]}.")


TableOrJsonFormat = Annotated[TableOrJson, format_option(TableOrJson)]
TextOrJsonFormat = Annotated[TextOrJson, format_option(TextOrJson)]
CompareFormatOption = Annotated[CompareFormat, format_option(CompareFormat)]

RunsDir = Annotated[
    Path | None,
    typer.Option(
        "--runs-dir",
        help="Run registry folder (default: $V2F_RUNS_DIR, else ./runs).",
        show_default=False,
    ),
]

RunArg = Annotated[
    str,
    typer.Argument(help="Run id (in the runs dir) or path to a run folder.", show_default=False),
]

#: Evaluation episodes per policy and the first episode's seed, where a command
#: evaluates policies (eval, explain, compare).
EPISODES = 10
SEED = 0
Episodes = Annotated[int, typer.Option("--episodes", help="Evaluation episodes per policy.", min=1)]
Seed = Annotated[int, typer.Option("--seed", help="Episode k is seeded with SEED + k.")]
