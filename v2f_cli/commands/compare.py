"""`v2f compare`: the paper's Table I from the registry (evaluating what is missing)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

import typer

from v2f_cli.commands.console import stdout_console
from v2f_cli.commands.errors import user_errors
from v2f_cli.commands.eval import EPISODES, SEED
from v2f_cli.commands.options import RUNS_DIR
from v2f_cli.commands.progress import episode_bar
from v2f_cli.learn.evaluate import evaluate_policies
from v2f_cli.registry.eval_cache import resolve_policy
from v2f_cli.registry.runs import resolve_runs_dir
from v2f_cli.report import compare_table as ct


@user_errors
def compare(
    runs: list[str] | None = typer.Argument(
        None,
        help="Run ids/paths or method labels (e.g. 'PPO_CCS'). Default: the latest finished "
        "run of each label, on the env of the latest finished run.",
        show_default=False,
    ),
    env: str | None = typer.Option(
        None, "--env", help="Only runs of this env (default: the latest finished run's env)."
    ),
    episodes: int = EPISODES,
    seed: int = SEED,
    runs_dir: Path | None = RUNS_DIR,
    format: Literal["table", "markdown", "latex", "csv", "json"] = typer.Option(
        "table", "--format", help="table, markdown, latex, csv or json."
    ),
) -> None:
    """Table I: per-objective returns of each method's selected policy, one column per label."""
    picked = ct.select_runs(runs or [], resolve_runs_dir(runs_dir), env)
    evals = []
    for folder, record in picked:
        policy = resolve_policy(folder, record, "selected")
        with episode_bar(f"evaluating {record.id}") as on_episode:
            done = evaluate_policies(folder, record, [policy], episodes, seed, on_episode)[policy]
        evals.append(ct.RunEval(record, done.result, str(done.path)))
    data = ct.compare_data(evals)
    if format == "table":
        stdout_console().print(ct.compare_table(data))
    elif format == "json":
        print(json.dumps(data, indent=2))
    else:
        text = {"markdown": ct.to_markdown, "latex": ct.to_latex, "csv": ct.to_csv}[format](data)
        print(text, end="")
