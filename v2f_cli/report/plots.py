"""Figures of a run, drawn with matplotlib's Agg backend (no display needed).

:func:`ccs_figure` draws, from the data of :func:`v2f_cli.report.ccs_report.ccs_run_data`:

1. Delta_r against episodes, the paper's Figure 2. An infinite Delta_r (no
   finite optimistic bound yet) is not a number to plot: those segment ends are
   marked as triangles on the top edge, and the legend says so.
2. S as pairwise scatter plots of raw values, one per pair of objectives, with
   the selected policy marked by a star.
3. W, the IORM, as heatmaps at a few moments of training (the end of each phase,
   or evenly spaced iterations), each entry printed.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import numpy as np

from v2f_cli.errors import UserError

MAX_PAIRS = 6
MAX_HEATMAPS = 4


def _w_moments(iorm: list[dict]) -> list[dict]:
    """A few IORM records to show: the first, then the last of each phase; evenly
    spaced ones among those when there are more than ``MAX_HEATMAPS``."""
    if not iorm:
        return []
    ends = [r for r, nxt in zip(iorm, iorm[1:] + [None], strict=True)
            if nxt is None or nxt["phase"] != r["phase"]]  # fmt: skip
    picks = [iorm[0]] + [r for r in ends if r is not iorm[0]]
    if len(picks) <= MAX_HEATMAPS:
        return picks
    idx = np.linspace(0, len(picks) - 1, MAX_HEATMAPS).round().astype(int)
    return [picks[i] for i in sorted(set(idx))]


def ccs_figure(data: dict, path: Path) -> Path:
    """Write the CCS figure of a run to ``path`` (PNG) atomically and return the path."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    shorts = data["shorts"]
    n = len(shorts)
    pairs = list(itertools.combinations(range(n), 2))[:MAX_PAIRS]
    moments = _w_moments(data["iorm"])
    cols = max(len(pairs), len(moments), 2)
    fig = plt.figure(figsize=(3.6 * cols, 11), layout="constrained")
    grid = fig.add_gridspec(3, cols, height_ratios=[1.1, 1, 1])
    fig.suptitle(f"{data['label']} on {data['env']}: run {data['run']}")

    # 1. Delta_r over episodes (paper Figure 2)
    ax = fig.add_subplot(grid[0, :])
    hist = data["history"]
    finite = [(h["episodes"], h["delta_r"]) for h in hist if h["delta_r"] is not None]
    infinite = [h["episodes"] for h in hist if h["delta_r"] is None]
    if finite:
        xs, ys = zip(*finite, strict=True)
        ax.plot(xs, ys, "o-", color="tab:blue", label="Delta_r at a segment end")
    if infinite:
        ax.plot(
            infinite,
            [1.0] * len(infinite),
            "^",
            color="tab:red",
            transform=ax.get_xaxis_transform(),
            clip_on=False,
            label="Delta_r infinite (unbounded optimistic value): marked, not plotted",
        )
    ax.set_xlabel("episodes")
    ax.set_ylabel("Delta_r (max relative improvement)")
    ax.set_title(
        "Delta_r over training (infinite values are marked as red triangles on the top edge, "
        f"not plotted: {len(infinite)} here)",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")

    # 2. S, pairwise, raw values
    members = data["members"]
    raw = np.asarray([m["raw"] for m in members], dtype=float).reshape(-1, n)
    chosen = [k for k, m in enumerate(members) if m["selected"]]
    for c, (i, j) in enumerate(pairs):
        ax = fig.add_subplot(grid[1, c])
        ax.scatter(raw[:, i], raw[:, j], color="tab:blue", label="S (CCS members)")
        for k, m in enumerate(members):
            # Offset, so that the marker does not hide the label's first letters.
            ax.annotate(
                m["snapshot"],
                (raw[k, i], raw[k, j]),
                xytext=(4, 3),
                textcoords="offset points",
                fontsize=7,
                alpha=0.7,
            )
        if chosen:
            k = chosen[0]
            ax.scatter(
                raw[k, i], raw[k, j], marker="*", s=250, color="tab:orange", label="selected"
            )
        ax.set_xlabel(shorts[i])
        ax.set_ylabel(shorts[j])
        ax.grid(alpha=0.3)
        if c == 0:
            ax.set_title("S, raw values")
            ax.legend(fontsize="small")

    # 3. W over time
    for c, r in enumerate(moments):
        ax = fig.add_subplot(grid[2, c])
        w = np.asarray(r["W"], dtype=float)
        ax.imshow(w, vmin=0.0, vmax=1.0, cmap="viridis")
        for (a, b), value in np.ndenumerate(w):
            ax.text(b, a, f"{value:.2f}", ha="center", va="center", fontsize=8,
                    color="white" if value < 0.6 else "black")  # fmt: skip
        ax.set_xticks(range(n), shorts, fontsize=7)
        ax.set_yticks(range(n), [f"row {k} ({s})" for k, s in enumerate(shorts)], fontsize=7)
        ax.set_title(f"W at step {r['step']} (phase {r['phase']})", fontsize=9)
    if not moments:
        ax = fig.add_subplot(grid[2, 0])
        ax.text(0.5, 0.5, "no /iorm records", ha="center", va="center")
        ax.set_axis_off()

    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    try:
        fig.savefig(tmp, dpi=110, format="png")
    except OSError as err:
        raise UserError(f"cannot write plot {path}: {err.strerror}") from None
    finally:
        plt.close(fig)
    os.replace(tmp, path)
    return path
