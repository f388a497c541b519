"""`v2f compare`: not built yet."""

from __future__ import annotations

from v2f_cli.errors import fail


def compare() -> None:
    """Not built yet."""
    raise fail("'v2f compare' is not built yet")
