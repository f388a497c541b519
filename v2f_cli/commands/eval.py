"""`v2f eval RUN`: replay stored policies deterministically; results are cached and logged."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import typer

from v2f_cli.commands.console import print_json, stdout_console
from v2f_cli.commands.errors import user_errors
from v2f_cli.commands.options import RUNS_DIR
from v2f_cli.commands.progress import episode_bar
from v2f_cli.errors import UserError
from v2f_cli.learn.evaluate import evaluate_policies
from v2f_cli.registry.eval_cache import ccs_snapshots, check_evaluable, resolve_policy
from v2f_cli.registry.runs import open_run, resolve_runs_dir
from v2f_cli.report.eval_table import eval_json, eval_table

EPISODES = typer.Option(10, "--episodes", help="Evaluation episodes per policy.", min=1)
SEED = typer.Option(0, "--seed", help="Episode k is seeded with SEED + k.")


@user_errors
def evaluate(
    run: str = typer.Argument(..., help="Run id (in the runs dir) or path to a run folder."),
    policy: str | None = typer.Option(
        None,
        "--policy",
        help="selected (the run's reported policy), final, or a snapshot id such as seg007 "
        "[default: selected].",
        show_default=False,
    ),
    episodes: int = EPISODES,
    seed: int = SEED,
    all_members: bool = typer.Option(
        False, "--all", help="Evaluate every CCS member (and the selected policy)."
    ),
    runs_dir: Path | None = RUNS_DIR,
    format: Literal["table", "json"] = typer.Option("table", "--format", help="table or json."),
) -> None:
    """Replay a stored policy deterministically: per-objective mean ± std of the returns."""
    folder = open_run(run, resolve_runs_dir(runs_dir))
    record = folder.load()
    check_evaluable(record)
    if all_members and policy is not None:
        raise UserError("give --policy or --all, not both")
    if all_members:
        names = ccs_snapshots(record)
        selected = record.summary.get("selected")
        if selected and selected not in names:
            names.append(selected)
        if not names:
            names = [resolve_policy(folder, record, "selected")]
        names = [resolve_policy(folder, record, n) for n in names]
    else:
        names = [resolve_policy(folder, record, policy or "selected")]
    with episode_bar(f"evaluating {record.id}") as on_episode:
        results = evaluate_policies(folder, record, names, episodes, seed, on_episode)
    evaluated = [results[n] for n in names]
    if format == "json":
        print_json(eval_json(record, evaluated))
        return
    stdout_console().print(eval_table(record, evaluated))
