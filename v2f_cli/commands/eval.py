"""`v2f eval RUN`: replay stored policies deterministically; results are cached and logged."""

from __future__ import annotations

from typing import Annotated

import typer

from v2f_cli.commands.console import print_json, stdout_console
from v2f_cli.commands.errors import user_errors
from v2f_cli.commands.options import (
    EPISODES,
    SEED,
    Episodes,
    RunArg,
    RunsDir,
    Seed,
    TableOrJson,
    TableOrJsonFormat,
)
from v2f_cli.commands.progress import episode_bar
from v2f_cli.errors import UserError
from v2f_cli.registry.eval_cache import check_evaluable, resolve_policy
from v2f_cli.registry.runs import open_run, resolve_runs_dir


@user_errors
def evaluate(
    run: RunArg,
    policy: Annotated[
        str | None,
        typer.Option(
            "--policy",
            help="selected (the run's reported policy), final, or a snapshot id such as seg007 "
            r"\[default: selected].",
            show_default=False,
        ),
    ] = None,
    episodes: Episodes = EPISODES,
    seed: Seed = SEED,
    all_members: Annotated[
        bool,
        typer.Option(
            "--all", help="Evaluate every CCS member (and the selected and refined policies)."
        ),
    ] = False,
    runs_dir: RunsDir = None,
    output_format: TableOrJsonFormat = TableOrJson.table,
) -> None:
    """Replay a stored policy deterministically: per-objective mean ± std of the returns."""
    from v2f_cli.learn.evaluate import evaluate_policies
    from v2f_cli.report.eval_table import eval_json, eval_table

    folder = open_run(run, resolve_runs_dir(runs_dir))
    record = folder.load()
    check_evaluable(record)
    if all_members and policy is not None:
        raise UserError("give --policy or --all, not both")
    if all_members:
        # a run without a summary yet has no CCS: "selected" then says what is missing
        names = [resolve_policy(folder, record, n) for n in record.summary.offered or ["selected"]]
    else:
        names = [resolve_policy(folder, record, policy or "selected")]
    with episode_bar(f"evaluating {record.id}") as on_episode:
        results = evaluate_policies(folder, record, names, episodes, seed, on_episode)
    evaluated = [results[n] for n in names]
    if output_format is TableOrJson.json:
        print_json(eval_json(record, evaluated))
        return
    stdout_console().print(eval_table(record, evaluated))
