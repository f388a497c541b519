"""`v2f runs list` and `v2f runs show RUN`: the run registry."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.table import Table

from v2f_cli.commands.console import print_json, stdout_console
from v2f_cli.commands.errors import user_errors
from v2f_cli.commands.options import RunArg, RunsDir, TableOrJson, TableOrJsonFormat
from v2f_cli.registry.run_record import RunRecord
from v2f_cli.registry.runs import open_run, resolve_runs_dir, scan_runs, shown_status

app = typer.Typer(help="List and inspect runs in the registry.", no_args_is_help=True)

STATUS_STYLE = {"finished": "green", "failed": "red", "interrupted": "yellow"}


def steps_done(record: RunRecord) -> str:
    """Steps trained; for a run that has not finished, out of how many (as of its last
    checkpoint, which is when run.json's totals are written)."""
    done = f"{record.totals.steps:,}"
    total = record.config.get("steps")
    if record.status == "finished" or not isinstance(total, int):
        return done
    return f"{done} / {total:,}"


def runs_table(records: list[RunRecord], runs_dir: Path, unreadable: int = 0) -> Table:
    table = Table(title=f"Runs in {runs_dir}")
    for col in ("id", "env", "algorithm", "status", "steps", "created"):
        table.add_column(col, justify="right" if col == "steps" else "left")
    for r in records:
        status = shown_status(r)
        style = STATUS_STYLE.get(status, "cyan")
        table.add_row(r.id, r.env, r.label, f"[{style}]{status}[/]", steps_done(r), r.created)
    if not records:
        table.caption = (
            "No runs this v2f can read (see the warnings)."
            if unreadable
            else "No runs yet: start one with 'v2f train ant'."
        )
    return table


@app.command("list")
@user_errors
def list_command(
    runs_dir: RunsDir = None, output_format: TableOrJsonFormat = TableOrJson.table
) -> None:
    """A table of every run: id, env, algorithm, status, steps, created. A run folder
    this v2f cannot read (damaged, or of another schema version) is one warning line on
    stderr."""
    root = resolve_runs_dir(runs_dir)
    listing = scan_runs(root)
    for why in listing.unreadable:
        print(f"warning: {why}", file=sys.stderr)
    records = [record for _, record in listing.runs]
    if output_format is TableOrJson.json:
        print_json([r.model_dump(mode="json") | {"shown_status": shown_status(r)} for r in records])
        return
    stdout_console().print(runs_table(records, root, len(listing.unreadable)))


@app.command("show")
@user_errors
def show_command(run: RunArg, runs_dir: RunsDir = None) -> None:
    """The full run record of one run, as JSON."""
    folder = open_run(run, resolve_runs_dir(runs_dir))
    record = folder.load()
    print_json(record.model_dump(mode="json") | {"shown_status": shown_status(record)})
