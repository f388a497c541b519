"""`v2f explain RUN`: why the run's selected policy and not one of its alternatives."""

from __future__ import annotations

import math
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
    TextOrJson,
    TextOrJsonFormat,
)
from v2f_cli.commands.progress import episode_bar
from v2f_cli.envs.presets import get_preset
from v2f_cli.errors import UserError
from v2f_cli.registry.eval_cache import check_evaluable, resolve_policy
from v2f_cli.registry.runs import open_run, resolve_runs_dir

PER_OBJECTIVE = "comma-separated, one per objective (or one value for all)"


def per_objective_option(flag: str, what: str, default: str) -> typer.models.OptionInfo:
    return typer.Option(
        flag, help=f"{what}; {PER_OBJECTIVE} \\[default: {default}].", show_default=False
    )


def parse_per_objective(
    text: str | None, option: str, shorts: list[str], integer: bool = False
) -> list[float] | None:
    """``"a,b,c"`` (one number per objective) or ``"a"`` (the same for every one)."""
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    try:
        values = [int(p) if integer else float(p) for p in parts]
    except ValueError:
        kind = "whole numbers" if integer else "numbers"
        raise UserError(f"{option} '{text}' is not a list of {kind}") from None
    if len(values) == 1:
        values = values * len(shorts)
    if len(values) != len(shorts):
        raise UserError(
            f"{option} needs one value per objective ({', '.join(shorts)}) or a single value, "
            f"got {len(parts)}"
        )
    if not all(math.isfinite(v) for v in values):
        raise UserError(f"{option} must be finite, got '{text}'")
    return values


@user_errors
def explain(
    run: RunArg,
    episodes: Episodes = EPISODES,
    seed: Seed = SEED,
    delta_v: Annotated[
        str | None,
        per_objective_option("--delta-v", "AV2f step per objective, raw units", "range / 10"),
    ] = None,
    max_v: Annotated[
        str | None,
        per_objective_option("--max-v", "Highest target per objective", "the best value seen"),
    ] = None,
    max_count: Annotated[
        str | None, per_objective_option("--max-count", "Most alternatives per objective", "1")
    ] = None,
    runs_dir: RunsDir = None,
    output_format: TextOrJsonFormat = TextOrJson.text,
) -> None:
    """Explain the selected policy against the run's evaluated CCS members (AV2f)."""
    from v2f_cli.learn.evaluate import evaluate_policies
    from v2f_cli.report.explain_run import candidates_table, explanation_data, parameters_table

    folder = open_run(run, resolve_runs_dir(runs_dir))
    record = folder.load()
    check_evaluable(record)
    preset = get_preset(record.env)
    shorts = preset.vocabulary.shorts
    dv = parse_per_objective(delta_v, "--delta-v", shorts)
    mv = parse_per_objective(max_v, "--max-v", shorts)
    mc = parse_per_objective(max_count, "--max-count", shorts, integer=True)
    chosen = resolve_policy(folder, record, "selected")
    ids = [resolve_policy(folder, record, s) for s in record.summary.offered]
    with episode_bar(f"evaluating {record.id}") as on_episode:
        evaluated = evaluate_policies(folder, record, ids, episodes, seed, on_episode)
    data = explanation_data(record, preset, chosen, evaluated, episodes, seed, dv, mv, mc)
    if output_format is TextOrJson.json:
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
