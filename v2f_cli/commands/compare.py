"""`v2f compare`: the paper's Table I from the registry (evaluating what is missing)."""

from __future__ import annotations

from typing import Annotated

import typer

from v2f_cli.commands.console import print_json, stdout_console
from v2f_cli.commands.errors import user_errors
from v2f_cli.commands.options import (
    EPISODES,
    SEED,
    CompareFormat,
    CompareFormatOption,
    Episodes,
    RunsDir,
    Seed,
)
from v2f_cli.commands.progress import episode_bar
from v2f_cli.envs.presets import get_preset
from v2f_cli.errors import UserError
from v2f_cli.registry.eval_cache import resolve_policy
from v2f_cli.registry.runs import resolve_runs_dir


@user_errors
def compare(
    runs: Annotated[
        list[str] | None,
        typer.Argument(
            help="Run ids/paths, method labels (e.g. 'PPO_CCS') or 'single-objective' (every "
            "single-objective PPO label); 'vs' between them reads as a separator, e.g. "
            "'v2f compare single-objective vs PPO_CCS'. Default: the latest finished run of "
            "each label, on the env of the latest finished run.",
            show_default=False,
        ),
    ] = None,
    env: Annotated[
        str | None,
        typer.Option(
            "--env", help="Only runs of this env (default: the latest finished run's env)."
        ),
    ] = None,
    sweep: Annotated[
        str | None,
        typer.Option(
            "--sweep",
            help=(
                "Every finished run of this sweep (see 'v2f sweep list'), pooled by label; "
                "with --env, only that env's."
            ),
            show_default=False,
        ),
    ] = None,
    episodes: Episodes = EPISODES,
    seed: Seed = SEED,
    runs_dir: RunsDir = None,
    output_format: CompareFormatOption = CompareFormat.table,
) -> None:
    """Table I: per-objective returns of each method's selected policy, one column per label."""
    from v2f_cli.learn.evaluate import evaluate_policies
    from v2f_cli.report import compare_table as ct

    root = resolve_runs_dir(runs_dir)
    refs = list(runs or [])
    if sweep is not None:
        from v2f_cli.sweep.record import find_sweep

        swept = find_sweep(root, sweep)
        trials = [t for t in swept.trials if t.status == "finished" and t.run]
        if not trials:
            raise UserError(f"sweep {swept.id} has no finished trial yet")
        if env is not None:  # a sweep over several envs is compared one env at a time
            on_env = [t for t in trials if t.env == env]
            if not on_env:
                envs = ", ".join(sorted({t.env for t in trials}))
                raise UserError(f"sweep {swept.id} has no finished trial on {env} (it has {envs})")
            trials = on_env
        refs += [t.run for t in trials if t.run]
    picked = ct.select_runs(refs, root, env)
    evals = []
    for folder, record in picked:
        policy = resolve_policy(folder, record, "selected")
        # every policy the run offers, for its front quality
        offered = [resolve_policy(folder, record, p) for p in record.summary.offered]
        with episode_bar(f"evaluating {record.id}") as on_episode:
            done = evaluate_policies(folder, record, offered, episodes, seed, on_episode)
        results = [done[p].result for p in offered]
        chosen = done[policy]
        evals.append(ct.RunEval(record, chosen.result, str(chosen.path), folder, results))
    data = ct.compare_data(evals, get_preset(picked[0][1].env))
    if output_format is CompareFormat.table:
        stdout_console().print(ct.compare_table(data))
    elif output_format is CompareFormat.json:
        print_json(data.model_dump())
    else:
        writer = {
            CompareFormat.markdown: ct.to_markdown,
            CompareFormat.latex: ct.to_latex,
            CompareFormat.csv: ct.to_csv,
        }[output_format]
        print(writer(data), end="")
