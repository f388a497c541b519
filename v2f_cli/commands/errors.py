"""How a command reports a user's mistake: ``error: ...`` on stderr and exit code 2."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import TypeVar

import typer

from v2f_cli.errors import EXIT_USAGE, UserError

F = TypeVar("F", bound=Callable)


def fail(message: str) -> typer.Exit:
    """Print ``error: message`` to stderr and return the exit to raise."""
    print(f"error: {message}", file=sys.stderr)
    return typer.Exit(EXIT_USAGE)


def user_errors(fn: F) -> F:
    """Decorate a typer command so a :class:`UserError` becomes one line and exit 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except UserError as err:
            raise fail(str(err)) from None

    return wrapper  # type: ignore[return-value]
