"""`v2f train ENV`: PPO_CCS (V2f-MORL) or single-objective PPO, with a live display."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal, get_args, get_origin

import typer
from rich.console import Console
from rich.live import Live
from rich.progress_bar import ProgressBar
from rich.table import Table

from v2f_cli.commands.console import stdout_console
from v2f_cli.commands.errors import user_errors
from v2f_cli.commands.options import RunsDir
from v2f_cli.config import TrainConfig, build_config, config_toml, load_config_file
from v2f_cli.errors import EXIT_FAILURE, EXIT_INTERRUPTED, UserError
from v2f_cli.number_text import fixed, vector
from v2f_cli.registry.run_record import RunSummary, Totals
from v2f_cli.registry.runs import open_run, resolve_runs_dir, training_lock
from v2f_cli.report.bound_text import bound_meaning, delta_max_text, delta_r_note, delta_r_text

if TYPE_CHECKING:
    from v2f_cli.learn.trainer import Progress


def _fmt(values: list[float] | None, digits: int = 2) -> str:
    return "-" if values is None else vector(values, digits)


def progress_table(p: Progress, names: list[str]) -> Table:
    table = Table(show_header=False, box=None, padding=(0, 1))
    table.add_row("phase", f"{p.phase}/{p.phases} ({p.objective})")
    table.add_row("progress", ProgressBar(total=p.total_steps, completed=p.step, width=40))
    table.add_row("steps", f"{p.step:,} / {p.total_steps:,}  ({p.iteration}/{p.iterations} iters)")
    table.add_row("steps/s", f"{p.steps_per_second:,.0f}")
    table.add_row(f"returns ({', '.join(names)})", _fmt(p.recent_returns))
    table.add_row("IORM row", _fmt(p.weight, 3))
    table.add_row("Delta_r", "-" if p.delta_r is None else fixed(p.delta_r, 4))
    return table


def progress_line(p: Progress) -> str:
    dr = "-" if p.delta_r is None else fixed(p.delta_r, 4)
    return (
        f"iter {p.iteration}/{p.iterations} phase {p.phase}/{p.phases} ({p.objective}) "
        f"step {p.step} sps {p.steps_per_second:.0f} returns {_fmt(p.recent_returns)} "
        f"w {_fmt(p.weight, 3)} delta_r {dr}"
    )


def bound_rows(s: RunSummary) -> list[tuple[str, str]]:
    """AOLS's final bound: the absolute gap and what it means first, Delta_r beside it."""
    whole = s.final_bound is not None  # else a record's bound of its last phase's region
    converged = s.final_bound is not None and s.final_bound.converged
    scope = "whole simplex" if whole else "last phase's region"
    return [
        (f"final Delta_max ({scope})", delta_max_text(s.delta_max)),
        ("  what it means", bound_meaning(s.delta_max, whole, converged)),
        ("  Delta_r", delta_r_text(s.delta_r)),
        *(("", note) for note in delta_r_note(s.delta_max, s.delta_r)),
    ]


#: The summary's names for the purposes of the values' replays (Replays' fields).
VALUE_REPLAYS = {"values": "segment ends", "initial": "untrained", "warm": "part-way"}


def replays_text(totals: Totals) -> str:
    """The replays that steer training, beside the training steps: the values handed to
    AOLS and S (by whose they are), and the selection."""
    steps = totals.replay_steps
    share = f" ({100 * steps / totals.steps:.1f}% of the training steps)" if totals.steps else ""
    counts = totals.replays
    values = {name: getattr(counts, field).steps for field, name in VALUE_REPLAYS.items()}
    parts = ", ".join(f"{name} {n:,}" for name, n in values.items() if n)
    text = f"{steps:,} env steps{share}, {totals.replay_episodes:,} episodes: "
    text += f"values {sum(values.values()):,}"
    text += f" ({parts})" if parts else ""
    return text + f", selection {counts.selection.steps:,}"


def summary_table(record, folder_path) -> Table:
    from v2f_cli.learn.methods import method_of  # loaded with training, not at start-up

    table = Table(title=f"Run {record.id}: {record.label} on {record.env} ({record.status})")
    table.add_column("item")
    table.add_column("value")
    table.add_row("steps", f"{record.totals.steps:,}")
    table.add_row("episodes", f"{record.totals.episodes:,}")
    if record.totals.replay_steps:
        table.add_row("replays", replays_text(record.totals))
    if record.objective_scales:
        table.add_row("objective scales", _fmt(record.objective_scales, 4))
    s = record.summary
    if s.ccs:
        table.add_row("CCS members (S)", str(len(s.ccs)))
        for m in s.ccs:
            mark = " (selected)" if m.snapshot == s.selected else ""
            w = "untrained" if m.weight is None else _fmt(m.weight, 3)
            table.add_row(
                f"  {m.snapshot}{mark}", f"returns {_fmt(m.raw)}  w {w}  U {fixed(m.utility)}"
            )
        for item, value in bound_rows(s):
            table.add_row(item, value)
    elif not method_of(record.algo).has_ccs:
        table.add_row("final bound", "none: single-objective PPO keeps no CCS for AOLS to bound")
    if s.refined is not None:
        r = s.refined
        mark = " (selected)" if r.snapshot == s.selected else ""
        table.add_row(
            f"refined{mark}",
            f"{r.snapshot}: {r.start or 'the policy as it was'} + {r.steps:,} steps under "
            f"--prefer; returns {_fmt(r.raw)}  U {fixed(r.utility)}",
        )
    if s.selected:
        table.add_row("selected policy", s.selected)
    table.add_row("folder", str(folder_path))
    return table


def setting_option(flag: str, name: str, help: str | None = None) -> typer.models.OptionInfo:
    """An option that sets ``TrainConfig.<name>``: its help, choices and the default shown
    come from the config model, so --help says what config.py says. The option's own
    default stays None (not given), so a --config file can set it."""
    field = TrainConfig.model_fields[name]
    text = help or field.description or ""
    choices = get_args(field.annotation) if get_origin(field.annotation) is Literal else ()
    if field.default is not None:
        text += f" \\[default: {field.default}]"
    metavar = "[" + "|".join(choices) + "]" if choices else None
    return typer.Option(flag, help=text, metavar=metavar, show_default=False)


def train_in(folder, trainer, resumed: bool, out: Console):
    """Train ``folder``'s run with progress on the console; a failure is one line, exit 1."""
    from v2f_cli.envs.single import time_limit
    from v2f_cli.learn.methods import method_of
    from v2f_cli.learn.replay_plan import replay_plan_text
    from v2f_cli.learn.session import StopFlag, TrainingFailed, run_training

    record = folder.load()
    out.print(f"run [bold]{record.id}[/] ({record.label} on {record.env})")
    out.print(f"folder {folder.path}")
    if method_of(trainer.cfg.algo).has_ccs:
        limit = time_limit(trainer.preset)
        out.print(replay_plan_text(trainer.cfg, trainer.segments, limit))
    names = trainer.preset.vocabulary.shorts
    err = Console(file=sys.stderr)
    stop = StopFlag(
        lambda: err.print("stopping after this iteration (Ctrl-C again: now)"),
        lambda: err.print("stopping now: the replays in progress play again on --resume"),
    )
    try:
        if out.is_terminal:
            with Live(console=out, refresh_per_second=4, transient=True) as live:
                return run_training(
                    folder, trainer, lambda p: live.update(progress_table(p, names)), stop, resumed
                )
        return run_training(
            folder, trainer, lambda p: print(progress_line(p), flush=True), stop, resumed
        )
    except TrainingFailed as failure:
        print(f"error: {failure}", file=sys.stderr)
        raise typer.Exit(EXIT_FAILURE) from None


@user_errors
def train(
    env: Annotated[
        str | None,
        typer.Argument(help="Environment preset, e.g. ant (see 'v2f envs').", show_default=False),
    ] = None,
    algo: Annotated[str | None, setting_option("--algo", "algo")] = None,
    objective: Annotated[str | None, setting_option("--objective", "objective")] = None,
    weights: Annotated[str | None, setting_option("--weights", "weights")] = None,
    steps: Annotated[int | None, setting_option("--steps", "steps")] = None,
    envs: Annotated[int | None, setting_option("--envs", "num_envs")] = None,
    num_steps: Annotated[int | None, setting_option("--num-steps", "num_steps")] = None,
    seed: Annotated[int | None, setting_option("--seed", "seed")] = None,
    engine: Annotated[str | None, setting_option("--engine", "engine")] = None,
    reuse: Annotated[str | None, setting_option("--reuse", "reuse")] = None,
    refine: Annotated[float | None, setting_option("--refine", "refine_share")] = None,
    warm: Annotated[float | None, setting_option("--warm", "warm_share")] = None,
    value_by: Annotated[str | None, setting_option("--value-by", "value_by")] = None,
    obs: Annotated[str | None, setting_option("--obs", "obs")] = None,
    frame_stack: Annotated[int | None, setting_option("--frame-stack", "frame_stack")] = None,
    device: Annotated[str | None, setting_option("--device", "device")] = None,
    prefer: Annotated[str | None, setting_option("--prefer", "prefer")] = None,
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help="TOML or JSON file of settings; --print-config writes one with every key.",
            show_default=False,
        ),
    ] = None,
    print_config: Annotated[
        bool,
        typer.Option(
            "--print-config",
            help="Print every setting as a TOML file for --config (the defaults, or the "
            "values the other options resolve to) and exit without training.",
        ),
    ] = False,
    resume: Annotated[
        str | None,
        typer.Option("--resume", help="Continue a stopped run (id/path).", show_default=False),
    ] = None,
    runs_dir: RunsDir = None,
) -> None:
    """Train PPO_CCS (one actor, a critic per objective, IORM rows set by AOLS) or PPO."""
    root = resolve_runs_dir(runs_dir)
    out = stdout_console()
    cfg: TrainConfig | None = None
    if resume is not None:
        given: list[object] = [env, algo, objective, weights, steps, envs, num_steps, seed]
        given += [prefer, config]
        given += [engine, reuse, refine, warm, value_by, obs, frame_stack, device]
        if any(x is not None for x in given) or print_config:
            raise UserError("--resume takes the run's own settings; give no other options")
    else:
        if env is None and not print_config:
            raise UserError("name an environment, e.g. 'v2f train ant' (see 'v2f envs')")
        values = load_config_file(config) if config is not None else {}
        cli = {
            "env": env,
            "algo": algo,
            "objective": objective,
            "weights": weights,
            "steps": steps,
            "num_envs": envs,
            "num_steps": num_steps,
            "seed": seed,
            "prefer": prefer,
            "engine": engine,
            "reuse": reuse,
            "refine_share": refine,
            "warm_share": warm,
            "value_by": value_by,
            "obs": obs,
            "frame_stack": frame_stack,
            "device": device,
        }
        values |= {k: v for k, v in cli.items() if v is not None}
        cfg = build_config(values)
        if print_config:
            sys.stdout.write(config_toml(cfg))
            return
    # Training needs torch and the simulators: they load from here on, not at start-up.
    from v2f_cli.learn.session import reopen_run, start_run

    if resume is not None:
        folder = open_run(resume, root)
        with training_lock(folder):  # the status is read under the lock: one resume wins
            resumed = folder.last_checkpoint.is_file()  # else the run starts over
            result = train_in(folder, reopen_run(folder), resumed, out)
    else:
        assert cfg is not None
        folder, trainer = start_run(cfg, root)
        with training_lock(folder):
            result = train_in(folder, trainer, False, out)
    record = folder.load()
    out.print(summary_table(record, folder.path))
    if result.status == "interrupted":
        out.print(f"interrupted; continue with: v2f train --resume {folder.path}")
        raise typer.Exit(EXIT_INTERRUPTED)
