"""Numbers as a user reads them: never a negative zero.

Python prints a negative number that rounds to zero as "-0.00" (and -0.0 itself as
"-0"): a standing robot read "stand in place (-0.00 m/s, ...)". Every table and
sentence formats its numbers here, so a figure that rounds to zero prints as zero.
Machine-readable output (JSON, CSV) keeps the full values and does not come here.
"""

from __future__ import annotations

from collections.abc import Iterable


def _unsigned_zero(text: str) -> str:
    """``text`` without its minus sign where it reads as zero ("-0.00", "-0", "-0e+00")."""
    if text.startswith("-") and float(text) == 0:
        return text[1:]
    return text


def fixed(x: float, decimals: int = 2) -> str:
    """``x`` to ``decimals`` places: ``1.50``; ``0.00`` for -0.001."""
    return _unsigned_zero(f"{float(x):.{decimals}f}")


def signed(x: float, decimals: int = 2) -> str:
    """``x`` to ``decimals`` places with an explicit sign: ``+1.93``, ``-0.42``; a change
    that rounds to zero has none (``0.00``)."""
    text = fixed(abs(float(x)), decimals)
    if float(text) == 0:
        return text
    return ("+" if x > 0 else "-") + text


def general(x: float, digits: int = 4) -> str:
    """``x`` to ``digits`` significant digits (``:g``): ``0.01172``, ``1e-09``; ``0`` for
    -0.0."""
    return _unsigned_zero(f"{float(x):.{digits}g}")


def vector(xs: Iterable[float], decimals: int = 2) -> str:
    """``[1.00, 0.00]``: each entry by :func:`fixed`."""
    return "[" + ", ".join(fixed(x, decimals) for x in xs) + "]"
