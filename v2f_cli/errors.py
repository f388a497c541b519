"""User errors: one line on stderr, exit code 2, never a traceback.

Library code raises :class:`UserError` with a message that says what is wrong
and how to fix it; the command layer turns it into that one line.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import TypeVar

import typer

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

F = TypeVar("F", bound=Callable)


class UserError(Exception):
    """A mistake the user can fix: bad input, a missing run, an unknown name."""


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
