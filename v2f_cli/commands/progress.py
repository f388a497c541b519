"""The progress bar of long result commands (evaluations), on stderr.

It goes to stderr so that ``--format json`` output on stdout stays parseable,
and it is off when stderr is not a terminal (pipes, CI, test runners).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)


def episode_progress() -> Progress:
    console = Console(stderr=True)
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("episodes"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    )


@contextmanager
def episode_bar(description: str) -> Iterator:
    """A bar over the episodes an evaluation plays; yields the ``on_episode`` callback
    that :func:`v2f_cli.learn.evaluate.evaluate_policies` takes."""
    bar = episode_progress()
    task = bar.add_task(description, total=None)

    def on_episode(policy: str, done: int, total: int) -> None:
        bar.update(task, description=f"evaluating {policy}", completed=done, total=total)

    with bar:
        yield on_episode
