"""`v2f ccs`: the convex coverage set of a set of value vectors.

Thin: read and check the points, hand them to the CCS engine, print a table or one
JSON object. `v2f ccs RUN`: the CCS a PPO_CCS run found, from its log (see
:mod:`v2f_cli.report.ccs_report`), optionally as a figure (``--plot``); with
``--against RUN``, its final bound held against those runs' evaluated policies at the
test weights (:mod:`v2f_cli.report.bound_check`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape
from rich.table import Table

from v2f_cli.commands.console import print_json, stdout_console
from v2f_cli.commands.errors import fail, user_errors
from v2f_cli.commands.options import (
    EPISODES,
    SEED,
    Episodes,
    RunsDir,
    Seed,
    TableOrJson,
    TableOrJsonFormat,
)
from v2f_cli.commands.progress import episode_bar
from v2f_cli.errors import UserError
from v2f_cli.number_text import general
from v2f_cli.registry.runs import open_run, resolve_runs_dir

if TYPE_CHECKING:
    import numpy as np


def ccs_result(objectives: list[str], points: np.ndarray, ref: np.ndarray | None) -> dict:
    """The CCS of ``points`` as the JSON object `v2f ccs --format json` prints."""
    # The CCS engine (numpy, scipy's LP for the corners) loads only when used.
    from v2f_cli.ccs.corners import corner_weights
    from v2f_cli.ccs.metrics import hypervolume
    from v2f_cli.ccs.points_io import default_reference
    from v2f_cli.ccs.prune import ccs_indices

    keep = ccs_indices(points)
    members = points[keep]
    corners = corner_weights(members)
    ref = default_reference(points) if ref is None else ref
    return {
        "objectives": list(objectives),
        "ccs": [int(i) for i in keep],
        "corner_weights": corners.weights.tolist(),
        "values_at_corners": corners.values.tolist(),
        "hypervolume": hypervolume(members, ref),
        "reference_point": [float(x) for x in ref],
    }


def ccs_table(result: dict, points: np.ndarray) -> Table:
    """The CCS members, one row each, with their values per objective."""
    table = Table(title=f"CCS: {len(result['ccs'])} of {len(points)} points")
    table.add_column("index", justify="right")
    for name in result["objectives"]:
        table.add_column(escape(name), justify="right")
    for i in result["ccs"]:
        table.add_row(str(i), *(general(x, 6) for x in points[i]))
    return table


def corners_table(result: dict) -> Table:
    """The corner weights of V*_CCS with the value reached at each."""
    from v2f_cli.report.corner_table import corner_weights_table

    values = [general(c, 6) for c in result["values_at_corners"]]
    return corner_weights_table(
        "Corner weights", result["objectives"], result["corner_weights"], {"V*(w)": values}
    )


@user_errors
def ccs(
    run: Annotated[
        str | None,
        typer.Argument(
            help="A PPO_CCS run (id or folder): its CCS, corner weights and Delta_r history.",
            show_default=False,
        ),
    ] = None,
    points: Annotated[
        Path | None,
        typer.Option(
            "--points",
            help='JSON file: {"objectives": [...], "points": [[...], ...]} or [[...], ...]. '
            "Values are maximised.",
            show_default=False,
        ),
    ] = None,
    output_format: TableOrJsonFormat = TableOrJson.table,
    ref: Annotated[
        str | None,
        typer.Option(
            "--ref",
            help='Hypervolume reference point, e.g. "0,0,-1". Default: the component-wise '
            "min of the points minus 1% of the range (minus 1 where the range is 0).",
            show_default=False,
        ),
    ] = None,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            help="With RUN: write a PNG of Delta_r over episodes, S pairwise and W over time.",
            show_default=False,
        ),
    ] = None,
    against: Annotated[
        list[str] | None,
        typer.Option(
            "--against",
            help="With RUN: hold its final bound against these runs' evaluated policies "
            "(of the same task) at the test weights (repeatable).",
            show_default=False,
        ),
    ] = None,
    episodes: Episodes = EPISODES,
    seed: Seed = SEED,
    runs_dir: RunsDir = None,
) -> None:
    """The CCS of a run (S, corner weights, Delta_r) or of value vectors (--points)."""
    if run is not None and points is not None:
        raise UserError("give a RUN or --points FILE, not both")
    if run is not None:
        if ref is not None:
            raise UserError("--ref is for --points")
        return _ccs_of_run(run, output_format, plot, runs_dir, episodes, seed, against or [])
    if against:
        raise UserError("--against is for 'v2f ccs RUN'")
    if plot is not None:
        raise UserError("--plot is for 'v2f ccs RUN'")
    if points is None:
        raise fail("give a RUN, or --points FILE (a JSON list of value vectors)")
    from v2f_cli.ccs.points_io import load_points, parse_ref

    data = load_points(points)
    ref_point = None if ref is None else parse_ref(ref, data.points.shape[1])
    result = ccs_result(data.objectives, data.points, ref_point)
    if output_format is TableOrJson.json:
        print_json(result)
        return
    console = stdout_console()
    console.print(ccs_table(result, data.points))
    console.print(corners_table(result))
    ref_text = ", ".join(general(x, 6) for x in result["reference_point"])
    console.print(f"hypervolume {general(result['hypervolume'], 6)} (reference point {ref_text})")


def _ccs_of_run(
    run: str,
    output_format: TableOrJson,
    plot: Path | None,
    runs_dir,
    episodes: int,
    seed: int,
    against: list[str],
) -> None:
    from v2f_cli.report import ccs_report

    folder = open_run(run, resolve_runs_dir(runs_dir))
    record = folder.load()
    data = ccs_report.ccs_run_data(folder, record)
    # refused before anything is evaluated
    check = _BoundCheck(folder, record, against, runs_dir, episodes) if against else None
    data["front"] = None  # a run still training has no final CCS to evaluate yet
    data["bound_check"] = None
    if record.status == "finished" and record.summary.ccs:
        from v2f_cli.envs.presets import get_preset

        done = _evaluate(folder, record, episodes, seed)
        data["front"] = ccs_report.front_data(get_preset(record.env), done, episodes, seed)
        if check is not None:
            data["bound_check"] = check.rows({record.id: done}, seed)
    if plot is not None:
        from v2f_cli.report.plots import ccs_figure

        ccs_figure(data, plot)
    if output_format is TableOrJson.json:
        print_json(data | {"plot": None if plot is None else str(plot)})
        return
    console = stdout_console()
    console.print(ccs_report.members_table(data))
    console.print(ccs_report.corners_table(data))
    console.print(ccs_report.history_table(data))
    for line in ccs_report.summary_lines(data):
        console.print(line)
    if data["bound_check"] is not None:
        from v2f_cli.report.bound_check import BoundRow, bound_table

        rows = [BoundRow.model_validate(r) for r in data["bound_check"]["rows"]]
        console.print(bound_table(rows, data["shorts"]))
    if plot is not None:
        from v2f_cli.report.plots import w_note

        console.print(f"plot written to {plot}")
        note = w_note(data)
        if note is not None:
            console.print(note)


def _evaluate(folder, record, episodes: int, seed: int) -> dict:
    """Every policy the run offers, evaluated (from its eval cache where it is there)."""
    from v2f_cli.learn.evaluate import evaluate_policies
    from v2f_cli.registry.eval_cache import resolve_policy

    offered = [resolve_policy(folder, record, p) for p in record.summary.offered]
    with episode_bar(f"evaluating {record.id}") as on_episode:
        return evaluate_policies(folder, record, offered, episodes, seed, on_episode)


class _BoundCheck:
    """``--against``: the run's final bound and the other runs, checked on creation (one
    line for a preset without a front block, a run of another task, too few episodes)."""

    def __init__(self, folder, record, against: list[str], runs_dir, episodes: int):
        from v2f_cli.envs.presets import get_preset
        from v2f_cli.report.bound_check import MIN_EPISODES, check_against, final_aols

        where = resolve_runs_dir(runs_dir)
        self.others = [(f, f.load()) for f in (open_run(a, where) for a in against)]
        self.front = check_against(record, get_preset(record.env), [r for _, r in self.others])
        if episodes < MIN_EPISODES:
            raise UserError(
                f"--against needs --episodes {MIN_EPISODES} or more (a standard error), "
                f"got {episodes}"
            )
        if record.objective_scales is None:
            raise UserError(f"run {record.id} has no objective scales in its record")
        self.record, self.episodes = record, episodes
        self.aols = final_aols(folder, record)

    def rows(self, done: dict[str, dict], seed: int) -> dict:
        """The table's data: ``done`` holds the run's own evaluations; the other runs'
        offered policies are evaluated here."""
        import numpy as np

        from v2f_cli.report.bound_check import NOISE_SE, bound_rows
        from v2f_cli.report.front import front_test_weights

        for folder, other in self.others:
            if other.id not in done:
                done[other.id] = _evaluate(folder, other, self.episodes, seed)
        results = [e.result for evaluated in done.values() for e in evaluated.values()]
        weights = front_test_weights(self.front)
        scales = np.asarray(self.record.objective_scales, dtype=float)
        rows = bound_rows(self.aols, scales, self.front, weights, results)
        return {
            "runs": list(done),
            "episodes": self.episodes,
            "seed": seed,
            "noise_se": NOISE_SE,
            "front": self.front.model_dump(),
            "rows": [r.model_dump() for r in rows],
        }
