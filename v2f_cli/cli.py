"""The `v2f` command line: thin typer commands, one module each, joined here.

Importing it loads typer, rich and pydantic, never torch, Gymnasium, MuJoCo, scipy or
matplotlib: a command imports those inside the function that needs them, so
``v2f --help``, ``v2f envs`` or ``v2f runs list`` start at once
(tests/test_startup_imports.py, bench/bench_startup.py).
"""

from __future__ import annotations

from typing import Annotated

import typer

from v2f_cli import __version__
from v2f_cli.commands import ccs, compare, envs, explain, runs, sweep, train
from v2f_cli.commands import eval as eval_cmd

app = typer.Typer(
    name="v2f",
    help="Explainable multi-objective RL (V2f-MORL): train, evaluate and explain trade-offs.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)

TRAINING = "Training"
RESULTS = "Results"
REGISTRY = "Registry"

app.command("train", rich_help_panel=TRAINING)(train.train)
app.command("sweep", rich_help_panel=TRAINING)(sweep.sweep)
app.command("eval", rich_help_panel=RESULTS)(eval_cmd.evaluate)
app.command("explain", rich_help_panel=RESULTS)(explain.explain)
app.command("ccs", rich_help_panel=RESULTS)(ccs.ccs)
app.command("compare", rich_help_panel=RESULTS)(compare.compare)
app.add_typer(runs.app, name="runs", rich_help_panel=REGISTRY)
app.command("envs", rich_help_panel=REGISTRY)(envs.envs)


def _version(value: bool) -> None:
    if value:
        print(f"v2f {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """Explainable multi-objective RL (V2f-MORL): train, evaluate and explain trade-offs."""


def main() -> None:
    app()
