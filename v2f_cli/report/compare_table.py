"""`v2f compare`: the paper's Table I from the registry, and the same data in five formats.

One row per objective (raw undiscounted returns), then the env's scalar return
and the episode length; one column per method label (``PPO (Rfor)``,
``PPO_CCS``, ...). A cell is the mean ± std (population) over the evaluation
episodes of each run's selected policy, pooled over every run in the column
(several seeds of one method): the header says how many runs and episodes.

Under them, the front quality of each column's evaluated policies (hypervolume, also
in raw units, and expected utility) and, where the env preset has a ``front`` block, the
column at the task's test preferences: its utility at each test weight and its utility
loss against the best policy of the whole table (max and mean over the weights).

The builders here are pure: they take evaluation results and return data, a
``rich.table.Table`` or text. Choosing runs and evaluating them is
:func:`select_runs` and the command's job.
"""

from __future__ import annotations

import csv
import io
import sys
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel
from rich.markup import escape
from rich.table import Table

from v2f_cli.envs.presets import EnvPreset
from v2f_cli.errors import UserError
from v2f_cli.learn.methods import method_of
from v2f_cli.number_text import fixed, general
from v2f_cli.registry.eval_cache import EvalResult
from v2f_cli.registry.run_record import RunRecord
from v2f_cli.registry.runs import RunFolder, open_run, scan_runs, shown_status
from v2f_cli.report.bound_check import NOISE_SE, ColumnBound, column_bound, column_bound_text
from v2f_cli.report.front import (
    FrontQuality,
    FrontScale,
    front_quality,
    front_scale,
    front_test_weights,
    scale_note,
    utilities_at,
    utility_loss,
)

ENV_RETURN = "env return"
#: The row of the PPO_CCS columns' bound check (with_bounds).
BOUND_ROW = "bound false at (test weights)"
LENGTH = "episode length"


# ---------------------------------------------------------------- choosing runs


def _finished(runs: list[tuple[RunFolder, RunRecord]]) -> list[tuple[RunFolder, RunRecord]]:
    return [(f, r) for f, r in runs if r.status == "finished"]


#: Refs that stand for several labels: every finished run whose method matches.
GROUP_LABELS = {"single-objective": lambda record: not method_of(record.algo).has_ccs}
#: Words between refs that only read well ("single-objective vs PPO_CCS").
SEPARATORS = {"vs", "vs.", "versus"}


def _runs_in_group(
    group: str, finished: list[tuple[RunFolder, RunRecord]], env: str | None
) -> list[tuple[RunFolder, RunRecord]]:
    """Every finished run of the group's methods (on ``env`` if given)."""
    member = GROUP_LABELS[group]
    matches = [(f, r) for f, r in finished if member(r) and (env is None or r.env == env)]
    if not matches:
        where = f" on env '{env}'" if env is not None else ""
        raise UserError(
            f"no finished {group} runs{where}; train one, e.g. 'v2f train ant --algo ppo'"
        )
    return matches


def select_runs(refs: list[str], runs_dir, env: str | None) -> list[tuple[RunFolder, RunRecord]]:
    """The runs a comparison is about, oldest first within a label.

    No refs: the latest finished run of each label, on ``env`` or else on the env
    of the latest finished run. A ref is a run id or path, a group label
    (``single-objective``: every single-objective PPO label), else a method label
    (every finished run with that label, on ``env`` if given). ``vs`` between refs
    is read as a separator.
    """
    given = bool(refs)
    refs = [r for r in refs if r.lower() not in SEPARATORS]
    if given and not refs:
        raise UserError(
            "nothing to compare: name runs or labels around 'vs', e.g. "
            "'v2f compare single-objective vs PPO_CCS'"
        )
    listing = scan_runs(runs_dir)
    for why in listing.unreadable:  # as `v2f runs list` does: skipped, never silently
        print(f"warning: {why}", file=sys.stderr)
    finished = _finished(listing.runs)
    if not refs:
        if env is not None:
            finished = [(f, r) for f, r in finished if r.env == env]
        if not finished:
            where = f" on env '{env}'" if env is not None else ""
            raise UserError(
                f"no finished runs{where} in {runs_dir}; train some first, e.g. 'v2f train ant'"
            )
        target = finished[-1][1].env
        latest: dict[str, tuple[RunFolder, RunRecord]] = {}
        for folder, record in finished:
            if record.env == target:
                latest[record.label] = (folder, record)
        return [latest[label] for label in sorted(latest)]

    explicit: dict[str, tuple[RunFolder, RunRecord]] = {}
    names: list[str] = []
    for ref in refs:
        opened: RunFolder | None = None
        if ref.lower() not in GROUP_LABELS:
            try:
                opened = open_run(ref, runs_dir)
            except UserError:
                opened = None
        if opened is None:
            names.append(ref)
            continue
        record = opened.load()
        if record.status != "finished":
            raise UserError(
                f"run {record.id} is {shown_status(record)}; compare takes finished runs"
            )
        explicit[record.id] = (opened, record)
    if env is None and names:
        named_envs = sorted({r.env for _, r in explicit.values()})
        env = named_envs[0] if named_envs else _shared_env(names, finished)
    chosen = dict(explicit)
    for found in _named_runs(names, finished, env):
        chosen[found[1].id] = found
    picked = list(chosen.values())
    envs = sorted({r.env for _, r in picked})
    if env is not None and envs != [env]:
        others = ", ".join(f"{r.id} ({r.env})" for _, r in picked if r.env != env)
        raise UserError(f"--env {env} but these runs are on another env: {others}")
    if len(envs) > 1:
        detail = "; ".join(f"{e}: {sum(1 for _, r in picked if r.env == e)} runs" for e in envs)
        raise UserError(
            f"runs from different envs ({detail}); compare runs of one env, e.g. with --env"
        )
    return picked


def _shared_env(names: list[str], finished: list[tuple[RunFolder, RunRecord]]) -> str:
    """The env that labels and groups are compared on: one every name has runs on, the
    one with the latest of them."""
    shared: set[str] | None = None
    for name in names:
        envs = {r.env for _, r in _named_runs([name], finished, None)}
        shared = envs if shared is None else shared & envs
    if not shared:
        raise UserError(f"{', '.join(names)} have no env with runs of each; name one with --env")
    latest = [r for _, r in _named_runs(names, finished, None) if r.env in shared]
    return max(latest, key=lambda r: (r.created, r.id)).env


def _named_runs(
    names: list[str], finished: list[tuple[RunFolder, RunRecord]], env: str | None
) -> list[tuple[RunFolder, RunRecord]]:
    """The runs that labels and group labels stand for, in the order named, oldest first
    within each."""
    runs: list[tuple[RunFolder, RunRecord]] = []
    for name in names:
        if name.lower() in GROUP_LABELS:
            runs += _runs_in_group(name.lower(), finished, env)
        else:
            runs += _runs_labelled(name, finished, env)
    return runs


def _runs_labelled(
    ref: str, finished: list[tuple[RunFolder, RunRecord]], env: str | None
) -> list[tuple[RunFolder, RunRecord]]:
    """Every finished run whose label is ``ref`` (case-insensitive), on ``env`` if given."""
    matches = [(f, r) for f, r in finished if r.label.lower() == ref.lower()]
    if not matches:
        known = ", ".join(sorted({r.label for _, r in finished})) or "none"
        raise UserError(
            f"'{ref}' is neither a run nor the label of a finished run "
            f"(labels: {known}); see 'v2f runs list'"
        )
    if env is not None:
        matches = [(f, r) for f, r in matches if r.env == env]
        if not matches:
            raise UserError(f"no finished run labelled '{ref}' on env '{env}'")
    return matches


# ---------------------------------------------------------------- the data


@dataclass(frozen=True)
class RunEval:
    """One run's selected policy, evaluated, and the evaluations of every policy it
    offers (its CCS members and the selected one; a PPO run, its one policy): its front
    and, for a PPO_CCS run, the policies its bound is held against."""

    record: RunRecord
    result: EvalResult
    cache_file: str
    folder: RunFolder
    offered: list[EvalResult]

    @property
    def policy_values(self) -> list[list[float]]:
        """The mean returns of each offered policy."""
        return [r.mean for r in self.offered]


def _stats(x: np.ndarray) -> tuple[float, float]:
    return float(x.mean()), float(x.std())


class ComparedRun(BaseModel):
    """One run in a column, and the evaluation its numbers come from."""

    run: str
    seed: int
    policy: str
    episodes: int
    eval_seed: int
    cache_file: str


class ColumnFront(BaseModel):
    """Front quality of a column: per run, mean ± std over its runs, and of the union of
    its runs' policies."""

    per_run: list[FrontQuality]
    hypervolume_mean: float
    hypervolume_std: float
    raw_hypervolume_mean: float
    raw_hypervolume_std: float
    expected_utility_mean: float
    expected_utility_std: float
    union: FrontQuality


class ColumnPreferences(BaseModel):
    """A column at the task's test preferences: per test weight, the best w.z over the
    column's evaluated policies (the union of its runs'), and how far that falls below
    the best policy of the whole table at the weight."""

    utilities: list[float]
    loss: list[float]
    loss_max: float
    loss_mean: float


class ColumnCost(BaseModel):
    """What a column's runs cost in env steps, mean over its runs (run.json's totals):
    training, and the replays that steer it (values for AOLS and S, the selection)."""

    training_steps: float
    replay_steps: float
    replay_share: float  # replay_steps / training_steps


class ComparisonColumn(BaseModel):
    """One method label: mean ± std per row over the pooled episodes of its runs."""

    label: str
    n_runs: int
    n_episodes: int
    runs: list[ComparedRun]
    mean: list[float]
    std: list[float]
    front: ColumnFront
    preferences: ColumnPreferences | None = None
    #: PPO_CCS columns: their final bounds against the table's policies (bound_check).
    bound: ColumnBound | None = None
    cost: ColumnCost


class Comparison(BaseModel):
    """Table I as data: rows are objectives (short names), the env return, the length."""

    env: str
    rows: list[str]
    columns: list[ComparisonColumn]
    front_scale: FrontScale
    test_weights: list[list[float]] | None = None


def column_front(group: list[RunEval], scale: FrontScale) -> ColumnFront:
    per_run = [front_quality(np.asarray(g.policy_values), scale) for g in group]
    hv = np.array([f.hypervolume for f in per_run])
    raw_hv = np.array([f.raw_hypervolume for f in per_run])
    eu = np.array([f.expected_utility for f in per_run])
    union = np.concatenate([np.asarray(g.policy_values, dtype=float) for g in group])
    return ColumnFront(
        per_run=per_run,
        hypervolume_mean=float(hv.mean()),
        hypervolume_std=float(hv.std()),
        raw_hypervolume_mean=float(raw_hv.mean()),
        raw_hypervolume_std=float(raw_hv.std()),
        expected_utility_mean=float(eu.mean()),
        expected_utility_std=float(eu.std()),
        union=front_quality(union, scale),
    )


def column_cost(group: list[RunEval]) -> ColumnCost:
    training = float(np.mean([g.record.totals.steps for g in group]))
    replays = float(np.mean([g.record.totals.replay_steps for g in group]))
    return ColumnCost(
        training_steps=training,
        replay_steps=replays,
        replay_share=replays / training if training else 0.0,
    )


def compare_data(evals: list[RunEval], preset: EnvPreset) -> Comparison:
    """Rows, columns and pooled mean ± std; columns keep the order labels first appear."""
    if not evals:
        raise UserError("nothing to compare")
    every = np.concatenate([np.asarray(e.policy_values, dtype=float) for e in evals])
    scale = front_scale(preset, every)
    first = evals[0].result
    rows = [*first.shorts, ENV_RETURN, LENGTH]
    by_label: dict[str, list[RunEval]] = {}
    for e in evals:
        by_label.setdefault(e.record.label, []).append(e)
    columns = []
    for label, group in by_label.items():
        returns = np.concatenate([np.asarray(g.result.returns, dtype=float) for g in group])
        scalars = np.concatenate([np.asarray(g.result.scalar_returns, dtype=float) for g in group])
        lengths = np.concatenate([np.asarray(g.result.lengths, dtype=float) for g in group])
        cells = [_stats(returns[:, i]) for i in range(returns.shape[1])]
        cells += [_stats(scalars), _stats(lengths)]
        columns.append(
            ComparisonColumn(
                label=label,
                n_runs=len(group),
                n_episodes=int(returns.shape[0]),
                runs=[
                    ComparedRun(
                        run=g.record.id,
                        seed=g.record.seed,
                        policy=g.result.policy,
                        episodes=g.result.episodes,
                        eval_seed=g.result.seed,
                        cache_file=g.cache_file,
                    )
                    for g in group
                ],
                mean=[c[0] for c in cells],
                std=[c[1] for c in cells],
                front=column_front(group, scale),
                cost=column_cost(group),
            )
        )
    data = Comparison(env=evals[0].record.env, rows=rows, columns=columns, front_scale=scale)
    return with_bounds(with_preferences(data, preset, by_label), preset, by_label)


# ---------------------------------------------------------------- test preferences


def column_preferences(
    unions: list[np.ndarray], scale: FrontScale, weights: np.ndarray
) -> list[ColumnPreferences]:
    """Per column (the raw values of its evaluated policies): its utilities at the test
    weights and its loss against the best column at each, with the max and the mean."""
    utilities = np.array([utilities_at(values, scale, weights) for values in unions])
    losses = utility_loss(utilities)
    return [
        ColumnPreferences(
            utilities=u.tolist(),
            loss=loss.tolist(),
            loss_max=float(loss.max()),
            loss_mean=float(loss.mean()),
        )
        for u, loss in zip(utilities, losses, strict=True)
    ]


def with_preferences(
    data: Comparison, preset: EnvPreset, by_label: dict[str, list[RunEval]]
) -> Comparison:
    """``data`` with its columns at the preset's test preferences; unchanged where the
    preset has no front block (it has no test preferences)."""
    if preset.front is None:
        return data
    weights = front_test_weights(preset.front)
    unions = [
        np.concatenate([np.asarray(g.policy_values, dtype=float) for g in group])
        for group in by_label.values()
    ]
    prefs = column_preferences(unions, data.front_scale, weights)
    columns = [
        c.model_copy(update={"preferences": p}) for c, p in zip(data.columns, prefs, strict=True)
    ]
    return data.model_copy(update={"columns": columns, "test_weights": weights.tolist()})


def with_bounds(
    data: Comparison, preset: EnvPreset, by_label: dict[str, list[RunEval]]
) -> Comparison:
    """``data`` with each PPO_CCS column's bound check at the test weights, against
    every policy the table evaluated; unchanged without test weights."""
    if preset.front is None or data.test_weights is None:
        return data
    results = [r for group in by_label.values() for e in group for r in e.offered]
    weights = np.asarray(data.test_weights, dtype=float)
    columns = []
    for column, group in zip(data.columns, by_label.values(), strict=True):
        bound = None
        if method_of(group[0].record.algo).has_ccs:
            runs = [(e.folder, e.record) for e in group]
            bound = column_bound(runs, preset.front, weights, results)
        columns.append(column.model_copy(update={"bound": bound}))
    return data.model_copy(update={"columns": columns})


def weight_text(w: list[float]) -> str:
    return "(" + ", ".join(general(x, 3) for x in w) + ")"


def preference_rows(data: Comparison, digits: int = 4) -> list[tuple[str, list[str]]]:
    """The rows of the test preferences, (name, a cell per column): the utility at each
    test weight, then the utility loss's max and mean; none without test weights."""
    if data.test_weights is None:
        return []
    prefs = [c.preferences for c in data.columns if c.preferences is not None]
    rows = [
        (f"utility at w={weight_text(w)}", [fixed(p.utilities[k], digits) for p in prefs])
        for k, w in enumerate(data.test_weights)
    ]
    rows.append(("utility loss, max", [fixed(p.loss_max, digits) for p in prefs]))
    rows.append(("utility loss, mean", [fixed(p.loss_mean, digits) for p in prefs]))
    if any(c.bound is not None for c in data.columns):
        rows.append((BOUND_ROW, [column_bound_text(c.bound, digits) for c in data.columns]))
    return rows


def preference_csv_rows(data: Comparison) -> list[list[str]]:
    """The test preferences' CSV lines, full precision: (name, label, value, "" for the
    std, n_runs, "" for n_episodes), in the order of :func:`preference_rows`."""
    if data.test_weights is None:
        return []
    lines = []
    for c in data.columns:
        p = c.preferences
        if p is None:
            continue
        named = [
            (f"utility at w={weight_text(w)}", u)
            for w, u in zip(data.test_weights, p.utilities, strict=True)
        ]
        named += [("utility loss, max", p.loss_max), ("utility loss, mean", p.loss_mean)]
        lines += [[name, c.label, repr(v), "", str(c.n_runs), ""] for name, v in named]
        if c.bound is not None:
            lines.append([BOUND_ROW, c.label, str(c.bound.false), "", str(c.n_runs), ""])
    return lines


def preference_note(data: Comparison) -> str:
    """What the test-preference rows mean, or why there are none."""
    if data.test_weights is None:
        return (
            f"no test preferences: env preset '{data.env}' has no front block, so no "
            "utility at test weights or utility loss"
        )
    return (
        f"utility at each of the env preset's {len(data.test_weights)} test weights w (on the "
        "normalised objectives z): the best w.z over the column's evaluated policies, "
        "every run's; utility loss: the best of the whole table at w less the column's, "
        "max and mean over the test weights"
        + (
            f"; {BOUND_ROW}: test weights (x runs) where a policy of the table beats the "
            f"run's final bound (its claim V_US) by more than {general(NOISE_SE)} standard "
            "errors, and the largest excess, as 'v2f ccs RUN --against' shows them"
            if any(c.bound is not None for c in data.columns)
            else ""
        )
    )


def _counts(col: ComparisonColumn) -> str:
    runs = "run" if col.n_runs == 1 else "runs"
    return f"{col.n_runs} {runs}, {col.n_episodes} ep."


def _header(col: ComparisonColumn) -> str:
    return f"{col.label} ({_counts(col)})"


def _cell(col: ComparisonColumn, i: int, digits: int = 2) -> str:
    return f"{fixed(col.mean[i], digits)} ± {fixed(col.std[i], digits)}"


#: The front-quality rows under the objectives: (name, cell of a column).
FRONT_ROWS = (
    (
        "hypervolume",
        lambda c: f"{fixed(c.front.hypervolume_mean, 4)} ± {fixed(c.front.hypervolume_std, 4)}",
    ),
    (
        "expected utility",
        lambda c: (
            f"{fixed(c.front.expected_utility_mean, 4)} ± {fixed(c.front.expected_utility_std, 4)}"
        ),
    ),
    ("hypervolume, union", lambda c: fixed(c.front.union.hypervolume, 4)),
    ("expected utility, union", lambda c: fixed(c.front.union.expected_utility, 4)),
    ("policies, union", lambda c: str(c.front.union.policies)),
    (
        "raw hypervolume",
        lambda c: (
            f"{general(c.front.raw_hypervolume_mean)} ± {general(c.front.raw_hypervolume_std)}"
        ),
    ),
    ("raw hypervolume, union", lambda c: general(c.front.union.raw_hypervolume)),
)
FRONT_CAPTION = (
    "front quality: hypervolume and expected utility of each run's evaluated policies "
    "(its CCS members and selected policy; a PPO run's one policy), mean ± std over the "
    "runs of a column, and of the union of the column's policies; raw hypervolume: the "
    "same in raw units against the reference point (the normalised one times the "
    "product of the spans)"
)


#: The cost rows under the front's: (name, cell of a column), env steps per run.
COST_ROWS = (
    ("training steps", lambda c: f"{c.cost.training_steps:,.0f}"),
    (
        "replay steps",
        lambda c: f"{c.cost.replay_steps:,.0f} ({100 * c.cost.replay_share:.1f}%)",
    ),
)
COST_CAPTION = (
    "steps: env steps per run, mean over a column's runs, of training and of the replays "
    "that steer it (the values handed to AOLS and S, the selection), with their share of "
    "the training steps"
)


def _cost_rows(data: Comparison) -> list[tuple[str, list[str]]]:
    return [(name, [cell(c) for c in data.columns]) for name, cell in COST_ROWS]


def _cost_csv(data: Comparison) -> list[list[object]]:
    """One line per (cost, label): the mean over runs, full precision; std empty."""
    lines: list[list[object]] = []
    for c in data.columns:
        lines.append(["training steps", c.label, repr(c.cost.training_steps), "", c.n_runs, ""])
        lines.append(["replay steps", c.label, repr(c.cost.replay_steps), "", c.n_runs, ""])
    return lines


# ---------------------------------------------------------------- the formats


def compare_table(data: Comparison) -> Table:
    table = Table(title=f"Comparison on {data.env} (selected policy of each run)")
    table.add_column("objective")
    for col in data.columns:
        table.add_column(escape(_header(col)), justify="right")
    for i, row in enumerate(data.rows):
        table.add_row(escape(row), *(_cell(col, i) for col in data.columns))
    table.add_section()
    for name, cell in FRONT_ROWS:
        table.add_row(name, *(cell(col) for col in data.columns))
    add_preference_rows(table, data)
    table.add_section()
    for name, cells in _cost_rows(data):
        table.add_row(name, *cells)
    table.caption = (
        "mean ± std (population) over evaluation episodes of undiscounted raw returns, "
        f"pooled over the runs of a column; {FRONT_CAPTION}; {scale_note(data.front_scale)}; "
        f"{preference_note(data)}; {COST_CAPTION}"
    )
    return table


def add_preference_rows(table: Table, data: Comparison) -> None:
    """The test preferences' rows, in a section of their own; none without test weights."""
    rows = preference_rows(data)
    if rows:
        table.add_section()
    for name, cells in rows:
        table.add_row(escape(name), *cells)


def to_markdown(data: Comparison) -> str:
    def esc(text: str) -> str:
        return text.replace("|", "\\|")

    lines = [
        "| objective | " + " | ".join(esc(_header(c)) for c in data.columns) + " |",
        "|---|" + "---:|" * len(data.columns),
    ]
    for i, row in enumerate(data.rows):
        lines.append(f"| {esc(row)} | " + " | ".join(_cell(c, i) for c in data.columns) + " |")
    for name, cell in FRONT_ROWS:
        lines.append(f"| {name} | " + " | ".join(cell(c) for c in data.columns) + " |")
    for name, cells in preference_rows(data):
        lines.append(f"| {esc(name)} | " + " | ".join(cells) + " |")
    lines += [f"| {name} | " + " | ".join(cells) + " |" for name, cells in _cost_rows(data)]
    return "\n".join(lines) + "\n"


LATEX_SPECIAL = {"&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{",
                 "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                 "\\": r"\textbackslash{}"}  # fmt: skip


def latex_escape(text: str) -> str:
    return "".join(LATEX_SPECIAL.get(ch, ch) for ch in text)


def to_latex(data: Comparison) -> str:
    cols = data.columns
    out = [
        r"\begin{table}[t]",
        r"\centering",
        r"\begin{tabular}{l" + "r" * len(cols) + "}",
        r"\toprule",
        "Objective & " + " & ".join(latex_escape(c.label) for c in cols) + r" \\",
        " & " + " & ".join(f"({_counts(c)})" for c in cols) + r" \\",
        r"\midrule",
    ]
    for i, row in enumerate(data.rows):
        cells = [f"${fixed(c.mean[i])} \\pm {fixed(c.std[i])}$" for c in cols]
        out.append(latex_escape(row) + " & " + " & ".join(cells) + r" \\")
    out.append(r"\midrule")
    for name, cell in FRONT_ROWS:
        cells = [f"${cell(c).replace('±', chr(92) + 'pm')}$" for c in cols]
        out.append(latex_escape(name) + " & " + " & ".join(cells) + r" \\")
    out += preference_latex_rows(data)
    out.append(r"\midrule")
    for name, cost_cells in _cost_rows(data):
        out.append(latex_escape(name) + " & " + " & ".join(map(latex_escape, cost_cells)) + r" \\")
    out += [
        r"\bottomrule",
        r"\end{tabular}",
        f"\\caption{{Mean $\\pm$ std of undiscounted returns on {latex_escape(data.env)}, "
        "selected policy of each run; front quality (hypervolume, expected utility) of "
        "each run's evaluated policies, mean $\\pm$ std over runs, and of their union; "
        "raw hypervolume in raw units against the reference point; "
        f"{latex_escape(preference_note(data))}; "
        "env steps per run of training and of the replays that steer it, mean over runs.}",
        r"\end{table}",
    ]
    return "\n".join(out) + "\n"


def preference_latex_rows(data: Comparison) -> list[str]:
    """The test preferences' LaTeX lines, under a rule; none without test weights."""
    rows = preference_rows(data)
    if not rows:
        return []
    lines = [r"\midrule"]
    for name, cells in rows:
        lines.append(latex_escape(name) + " & " + " & ".join(f"${x}$" for x in cells) + r" \\")
    return lines


CSV_FIELDS = ["objective", "label", "mean", "std", "n_runs", "n_episodes"]


def to_csv(data: Comparison) -> str:
    """Long format: one line per (objective, label), full precision; then the front
    quality, one line per (figure, label): mean and std over runs, and the union's value
    (its std empty); then the env steps per run (:func:`_cost_csv`); n_episodes is empty
    on those lines."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_FIELDS)
    for i, row in enumerate(data.rows):
        for c in data.columns:
            writer.writerow(
                [row, c.label, repr(c.mean[i]), repr(c.std[i]), c.n_runs,
                 c.n_episodes]
            )  # fmt: skip
    for c in data.columns:
        f = c.front
        rows = [
            ("hypervolume", repr(f.hypervolume_mean), repr(f.hypervolume_std)),
            ("expected utility", repr(f.expected_utility_mean), repr(f.expected_utility_std)),
            ("hypervolume, union", repr(f.union.hypervolume), ""),
            ("expected utility, union", repr(f.union.expected_utility), ""),
            ("policies, union", str(f.union.policies), ""),
            ("raw hypervolume", repr(f.raw_hypervolume_mean), repr(f.raw_hypervolume_std)),
            ("raw hypervolume, union", repr(f.union.raw_hypervolume), ""),
        ]
        writer.writerows([name, c.label, mean, std, c.n_runs, ""] for name, mean, std in rows)
    writer.writerows(preference_csv_rows(data))
    writer.writerows(_cost_csv(data))
    return buf.getvalue()
