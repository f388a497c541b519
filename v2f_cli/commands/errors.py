"""How a command reports what went wrong: ``error: ...`` on stderr, one line.

A user's mistake exits with code 2; a file v2f could not write (a full disk, an
I/O error) with code 1, since it is not the user's mistake.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import TypeVar

import typer

from v2f_cli.errors import EXIT_FAILURE, EXIT_USAGE, StorageError, UserError

F = TypeVar("F", bound=Callable)


def fail(message: str) -> typer.Exit:
    """Print ``error: message`` to stderr and return the exit to raise."""
    print(f"error: {message}", file=sys.stderr)
    return typer.Exit(EXIT_USAGE)


def user_errors(fn: F) -> F:
    """Decorate a typer command so a :class:`UserError` becomes one line and exit 2, and
    a :class:`StorageError` one line (the file, the cause, the fix) and exit 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except UserError as err:
            raise fail(str(err)) from None
        except StorageError as err:
            print(f"error: {err}; {err.fix} and run the command again", file=sys.stderr)
            raise typer.Exit(EXIT_FAILURE) from None

    return wrapper  # type: ignore[return-value]
