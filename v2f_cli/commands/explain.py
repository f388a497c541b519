"""`v2f explain RUN`: why the run's selected policy and not one of its alternatives."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import typer

from v2f_cli.commands.eval import EPISODES, SEED
from v2f_cli.commands.options import RUNS_DIR
from v2f_cli.errors import user_errors
from v2f_cli.registry.runs import open_run, resolve_runs_dir
from v2f_cli.report.console import print_json, stdout_console
from v2f_cli.report.explain_run import candidates_table, explain_run, parameters_table

PER_OBJECTIVE = "comma-separated, one per objective (or one value for all)"


@user_errors
def explain(
    run: str = typer.Argument(..., help="Run id (in the runs dir) or path to a run folder."),
    episodes: int = EPISODES,
    seed: int = SEED,
    delta_v: str | None = typer.Option(
        None,
        "--delta-v",
        help=f"AV2f step per objective, raw units; {PER_OBJECTIVE} [default: range / 10].",
        show_default=False,
    ),
    max_v: str | None = typer.Option(
        None,
        "--max-v",
        help=f"Highest target per objective; {PER_OBJECTIVE} [default: the best value seen].",
        show_default=False,
    ),
    max_count: str | None = typer.Option(
        None,
        "--max-count",
        help=f"Most alternatives per objective; {PER_OBJECTIVE} [default: 1].",
        show_default=False,
    ),
    runs_dir: Path | None = RUNS_DIR,
    format: Literal["text", "json"] = typer.Option("text", "--format", help="text or json."),
) -> None:
    """Explain the selected policy against the run's evaluated CCS members (AV2f)."""
    folder = open_run(run, resolve_runs_dir(runs_dir))
    data = explain_run(folder, folder.load(), episodes, seed, delta_v, max_v, max_count)
    if format == "json":
        print_json(data)
        return
    out = stdout_console()
    out.print(f"[bold]{data['run']}[/] ({data['label']} on {data['env']})")
    for note in data["notes"]:
        out.print(note)
    out.print(candidates_table(data))
    out.print(parameters_table(data))
    out.print()
    for sentence in data["explanation"]["sentences"]:
        out.print(sentence, highlight=False)
        out.print()
    for snapshot, command in data["replay"].items():
        out.print(f"replay {snapshot}: {command}", highlight=False)
