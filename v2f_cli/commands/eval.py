"""`v2f eval`: not built yet."""

from __future__ import annotations

from v2f_cli.errors import fail


def evaluate() -> None:
    """Not built yet."""
    raise fail("'v2f eval' is not built yet")
