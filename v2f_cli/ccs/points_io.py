"""Read and check a points file for `v2f ccs --points`, and the default reference point.

Accepted: ``{"objectives": ["a", "b", ...], "points": [[...], ...]}`` or a bare list
of rows (objectives then default to o1..oI). Every problem becomes a UserError that
says what is wrong and how to fix it, so the command prints one line and exits 2.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from v2f_cli.errors import UserError

FIX = 'expected {"objectives": [names], "points": [[numbers], ...]} or [[numbers], ...]'


@dataclass(frozen=True)
class PointSet:
    objectives: list[str]
    points: np.ndarray  # (n, I)


def _is_number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def parse_points(data: object, source: str = "points") -> PointSet:
    """Validate already-decoded JSON into a PointSet."""
    names = None
    if isinstance(data, dict):
        if "points" not in data:
            raise UserError(f"{source}: no 'points' key; {FIX}")
        names, rows = data.get("objectives"), data["points"]
    else:
        rows = data
    if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows):
        raise UserError(f"{source}: points must be a list of lists of numbers; {FIX}")
    if not rows:
        raise UserError(f"{source}: no points; give at least one row")
    width = len(rows[0])
    for k, row in enumerate(rows):
        if len(row) != width:
            raise UserError(
                f"{source}: row {k} has {len(row)} values, row 0 has {width}; "
                "give every row one value per objective"
            )
        if not all(_is_number(x) for x in row):
            raise UserError(f"{source}: row {k} holds a value that is not a number")
        if not all(math.isfinite(x) for x in row):
            raise UserError(f"{source}: row {k} holds NaN or infinity; use finite numbers")
    if width < 2:
        raise UserError(f"{source}: {width} objective(s); a CCS needs at least 2")
    if names is None:
        names = [f"o{i + 1}" for i in range(width)]
    elif not (isinstance(names, list) and all(isinstance(s, str) for s in names)):
        raise UserError(f"{source}: 'objectives' must be a list of names (strings)")
    elif len(names) != width:
        raise UserError(
            f"{source}: {len(names)} objective names for rows of {width} values; "
            "give one name per column"
        )
    return PointSet(list(names), np.array(rows, dtype=float))


def load_points(path: Path) -> PointSet:
    """Read ``path`` and validate it (see :func:`parse_points`)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{path}: no such file; check the --points path") from None
    except (OSError, UnicodeDecodeError) as err:
        raise UserError(f"{path}: cannot read it ({err.__class__.__name__})") from None
    try:
        data = json.loads(text, parse_constant=lambda c: float(c))
    except json.JSONDecodeError as err:
        raise UserError(f"{path}: invalid JSON (line {err.lineno}: {err.msg}); {FIX}") from None
    return parse_points(data, str(path))


def parse_ref(text: str, n_objectives: int) -> np.ndarray:
    """Parse ``--ref "a,b,c"`` into I finite numbers."""
    parts = [p.strip() for p in text.split(",")]
    try:
        ref = np.array([float(p) for p in parts])
    except ValueError:
        raise UserError(f"--ref {text!r}: not a comma-separated list of numbers") from None
    if len(ref) != n_objectives:
        raise UserError(f"--ref has {len(ref)} numbers; give one per objective ({n_objectives})")
    if not np.all(np.isfinite(ref)):
        raise UserError(f"--ref {text!r}: use finite numbers")
    return ref


def default_reference(points: np.ndarray) -> np.ndarray:
    """Component-wise min of all points minus 1% of that objective's range (1 if the range is 0).

    Just below the worst value, so every point, the extremes included, adds volume.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = hi - lo
    return lo - np.where(span > 0, 0.01 * span, 1.0)
