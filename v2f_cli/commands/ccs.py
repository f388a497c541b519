"""`v2f ccs`: not built yet."""

from __future__ import annotations

from v2f_cli.errors import fail


def ccs() -> None:
    """Not built yet."""
    raise fail("'v2f ccs' is not built yet")
