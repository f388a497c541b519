"""`v2f train`: not built yet."""

from __future__ import annotations

from v2f_cli.errors import fail


def train() -> None:
    """Not built yet."""
    raise fail("'v2f train' is not built yet")
