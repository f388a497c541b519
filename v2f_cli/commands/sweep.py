"""`v2f sweep FILE`: envs x methods x seeds as `v2f train` runs on Ray; `list` and `show`."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.live import Live
from rich.table import Table

from v2f_cli.commands.console import print_json, stdout_console
from v2f_cli.commands.errors import user_errors
from v2f_cli.commands.options import RunsDir, TableOrJson, TableOrJsonFormat
from v2f_cli.errors import EXIT_FAILURE, EXIT_INTERRUPTED, UserError
from v2f_cli.number_text import fixed
from v2f_cli.registry.runs import _writable_runs_dir, resolve_runs_dir

STATUS_STYLE = {"finished": "green", "failed": "red", "interrupted": "yellow", "running": "cyan"}


def trials_table(views, title: str) -> Table:
    table = Table(title=title)
    for col in ("trial", "label", "seed", "status", "steps", "steps/s", "return", "run"):
        table.add_column(
            col, justify="right" if col in ("seed", "steps", "steps/s", "return") else "left"
        )
    for v in views:
        t = v.record
        style = STATUS_STYLE.get(t.status, "white")
        table.add_row(
            t.key,
            t.label,
            str(t.seed),
            f"[{style}]{t.status}[/]",
            "" if v.steps is None else f"{v.steps:,}",
            "" if v.sps is None else f"{v.sps:,}",
            "" if v.env_return is None else fixed(v.env_return, 1),
            t.run or "",
        )
    table.caption = "return: the sum of the latest training returns per objective"
    return table


def record_table(record) -> Table:
    table = Table(title=f"sweep {record.id} ({record.created})")
    for col in ("trial", "label", "seed", "status", "run", "wall s", "error"):
        table.add_column(col)
    for t in record.trials:
        style = STATUS_STYLE.get(t.status, "white")
        wall = "" if t.wall_seconds is None else f"{t.wall_seconds:.0f}"
        table.add_row(t.key, t.label, str(t.seed), f"[{style}]{t.status}[/]", t.run or "",
                      wall, t.error or "")  # fmt: skip
    return table


@user_errors
def sweep(
    target: Annotated[
        str | None,
        typer.Argument(
            help="A sweep file (TOML); or 'list' (every sweep) or 'show ID' (one sweep).",
            show_default=False,
        ),
    ] = None,
    sweep_id: Annotated[
        str | None, typer.Argument(help="The sweep id, with 'show'.", show_default=False)
    ] = None,
    env: Annotated[
        list[str] | None, typer.Option("--env", help="An env of the sweep (repeatable).")
    ] = None,
    method: Annotated[
        list[str] | None,
        typer.Option(
            "--method", help="ALGO or ALGO:OBJECTIVE, e.g. ppo-ccs, ppo:forward (repeatable)."
        ),
    ] = None,
    seeds: Annotated[
        str | None,
        typer.Option(
            "--seeds", help="Seeds: 0-2, 0,3,5 or 4 (default 0; with FILE: replaces its seeds)."
        ),
    ] = None,
    steps: Annotated[
        int | None,
        typer.Option("--steps", help="Steps per trial (with FILE: replaces its steps)."),
    ] = None,
    name: Annotated[str | None, typer.Option("--name", help="The sweep's name.")] = None,
    config: Annotated[
        str | None,
        typer.Option("--config", help="Settings for every trial, as 'v2f train --config'."),
    ] = None,
    address: Annotated[
        str | None,
        typer.Option(
            "--address",
            help="A Ray cluster to join (as 'ray start' printed it; or $RAY_ADDRESS). "
            "Default: a local cluster on this machine.",
            show_default=False,
        ),
    ] = None,
    max_concurrent: Annotated[
        int | None,
        typer.Option("--max-concurrent", min=1, help="Most trials in flight at once."),
    ] = None,
    num_cpus: Annotated[
        int | None,
        typer.Option("--num-cpus", min=1, help="CPUs of the local cluster (default: all)."),
    ] = None,
    runs_dir: RunsDir = None,
    output_format: TableOrJsonFormat = TableOrJson.table,
) -> None:
    """Train every (env, method, seed) of a sweep on Ray: locally, or on a cluster."""
    from v2f_cli.sweep.record import find_sweep, list_sweeps, open_or_create
    from v2f_cli.sweep.spec import load_spec, spec_from_flags, with_overrides

    root = resolve_runs_dir(runs_dir)
    out = stdout_console()
    if target == "list":
        records, unreadable = list_sweeps(root)
        for why in unreadable:
            print(f"warning: {why}", file=sys.stderr)
        if output_format is TableOrJson.json:
            print_json([r.model_dump(mode="json") for r in records])
            return
        table = Table(title=f"Sweeps in {root}")
        for col in ("id", "created", "trials", "status"):
            table.add_column(col)
        for r in records:
            tally = ", ".join(f"{n} {s}" for s, n in sorted(r.counts().items()))
            table.add_row(r.id, r.created, str(len(r.trials)), tally)
        if not records:
            table.caption = "No sweeps yet: start one with 'v2f sweep FILE'."
        out.print(table)
        return
    if target == "show":
        if sweep_id is None:
            raise UserError("give the sweep's id: v2f sweep show ID (see 'v2f sweep list')")
        record = find_sweep(root, sweep_id)
        if output_format is TableOrJson.json:
            print_json(record.model_dump(mode="json"))
            return
        out.print(record_table(record))
        return
    if target is not None and (env or method or config):
        raise UserError("give a sweep file or --env/--method/--config, not both")
    if target is None:
        if not env or not method:
            raise UserError(
                "give a sweep file, or --env and --method, e.g. "
                "'v2f sweep --env ant --method ppo-ccs --method ppo:forward --seeds 0-2'"
            )
        spec = spec_from_flags(env, method, seeds or "0", steps, name, config)
    else:
        # a quick screen of a file's grid (fewer seeds, a smaller budget) is a new sweep
        spec = with_overrides(load_spec(Path(target)), seeds, steps)
    _writable_runs_dir(root)
    try:
        import ray  # noqa: F401
    except ImportError:
        raise UserError("v2f sweep runs on Ray: pip install 'v2f[sweep]' (ray==2.60.0)") from None
    from v2f_cli.sweep.runner import check_storage, connect, run_sweep

    connect(address, num_cpus)
    check_storage(root)
    # Ctrl-C and SIGTERM stop the sweep (after Ray's own handlers are set, and even where
    # a shell started it with SIGINT ignored)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    record = open_or_create(root, spec)
    title = f"sweep {record.id}: {len(record.trials)} trials"
    events = not out.is_terminal

    def on_update(views, event: str | None) -> None:
        if events and event is not None:
            print(event, flush=True)
        elif not events:
            live.update(trials_table(views, title))

    try:
        if events:
            print(f"sweep {record.id}: {len(record.trials)} trials in {root}", flush=True)
            run_sweep(spec, record, root, max_concurrent, on_update)
        else:
            with Live(console=out, refresh_per_second=2, transient=True) as live:
                run_sweep(spec, record, root, max_concurrent, on_update)
    except KeyboardInterrupt:
        print(f"interrupted; run the same sweep again to go on: {sweep_again(target)}",
              file=sys.stderr)  # fmt: skip
        raise typer.Exit(EXIT_INTERRUPTED) from None
    out.print(record_table(record))
    counts = record.counts()
    if counts.get("failed"):
        print(f"error: {counts['failed']} of {len(record.trials)} trials failed; see "
              f"'v2f sweep show {record.id}'", file=sys.stderr)  # fmt: skip
        raise typer.Exit(EXIT_FAILURE)
    if counts.get("interrupted"):
        raise typer.Exit(EXIT_INTERRUPTED)


def sweep_again(target: str | None) -> str:
    return f"v2f sweep {target}" if target else "the same v2f sweep command"
