"""`v2f envs`: not built yet."""

from __future__ import annotations

from v2f_cli.errors import fail


def envs() -> None:
    """Not built yet."""
    raise fail("'v2f envs' is not built yet")
