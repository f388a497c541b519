"""The corner-weights table both views of `v2f ccs` print (a run's CCS, or --points).

Its own module so that `v2f ccs --points` does not load the run-report machinery
(the log reader, the learner's records) to print it.
"""

from __future__ import annotations

from rich.markup import escape
from rich.table import Table

from v2f_cli.number_text import fixed


def corner_weights_table(
    title: str, names: list[str], weights: list, extra: dict[str, list[str]]
) -> Table:
    """One row per corner weight: its components, then the ``extra`` columns (cells)."""
    if any(len(cells) != len(weights) for cells in extra.values()):
        raise ValueError("every extra column needs one cell per corner weight")
    table = Table(title=title)
    for name in names:
        table.add_column(escape(f"w({name})"), justify="right")
    for header in extra:
        table.add_column(header, justify="right")
    for k, w in enumerate(weights):
        table.add_row(*(fixed(x, 4) for x in w), *(cells[k] for cells in extra.values()))
    return table
