"""`v2f explain`: not built yet."""

from __future__ import annotations

from v2f_cli.errors import fail


def explain() -> None:
    """Not built yet."""
    raise fail("'v2f explain' is not built yet")
