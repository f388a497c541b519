"""Figures of a run, drawn with matplotlib's Agg backend (no display needed).

:func:`ccs_figure` draws, from the data of :func:`v2f_cli.report.ccs_report.ccs_run_data`:

1. Delta_r against episodes, the paper's Figure 2. An infinite Delta_r (no
   finite optimistic bound yet) is not a number to plot: those segment ends are
   marked as triangles on the top edge, and the legend says so.
2. S as pairwise scatter plots, one per pair of objectives, of the raw values S
   keeps: what AOLS got at each member's segment end (the ``/ccs`` records'
   ``measured_raw``; at the defaults, value_by = eval, deterministic replays, not
   training returns), with the selected policy marked by a star.
3. W, the IORM, as heatmaps: the end of every phase, and the first record where
   there is room. More phases than :data:`MAX_HEATMAPS` leave some out, and the
   figure and :func:`w_note` name them.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from v2f_cli.errors import UserError
from v2f_cli.number_text import fixed

MAX_PAIRS = 6
#: Room for every phase's end of a preset with up to 6 objectives, and the first record.
MAX_HEATMAPS = 7


@dataclass(frozen=True)
class WMoments:
    """The IORM records the figure shows (the first, if there was room, then the phase
    ends), and the phases whose end it leaves out."""

    first: dict | None
    ends: list[dict]
    left_out: list[int]

    @property
    def shown(self) -> list[dict]:
        return ([] if self.first is None else [self.first]) + self.ends


def w_moments(iorm: list[dict]) -> WMoments:
    """Every phase's last IORM record, and the first record if there is room; evenly
    spaced phase ends (the first and the last among them) when there are more than
    ``MAX_HEATMAPS``, with the phases left out."""
    if not iorm:
        return WMoments(None, [], [])
    ends = [r for r, nxt in zip(iorm, iorm[1:] + [None], strict=True)
            if nxt is None or nxt["phase"] != r["phase"]]  # fmt: skip
    if len(ends) > MAX_HEATMAPS:
        idx = sorted(set(np.linspace(0, len(ends) - 1, MAX_HEATMAPS).round().astype(int)))
        left_out = [r["phase"] for k, r in enumerate(ends) if k not in idx]
        return WMoments(None, [ends[i] for i in idx], left_out)
    room = iorm[0] is not ends[0] and len(ends) < MAX_HEATMAPS
    return WMoments(iorm[0] if room else None, ends, [])


def w_note(data: dict) -> str | None:
    """Which phase ends the W heatmaps leave out, and why; None when they show all."""
    left_out = w_moments(data["iorm"]).left_out
    if not left_out:
        return None
    phases = ", ".join(str(p) for p in left_out)
    return (
        f"W heatmaps leave out the end of phase{'s' if len(left_out) > 1 else ''} {phases}: "
        f"the figure has room for {MAX_HEATMAPS}"
    )


def s_points(data: dict) -> tuple[np.ndarray, str]:
    """S's points as the figure draws them (raw values S keeps, one row per member) and
    what measured them."""
    from v2f_cli.report.ccs_report import kept_values

    n = len(data["shorts"])
    raw = np.asarray([m["raw"] for m in data["members"]], dtype=float).reshape(-1, n)
    return raw, f"the values it keeps, mean raw returns {kept_values(data)}"


def ccs_figure(data: dict, path: Path) -> Path:
    """Write the CCS figure of a run to ``path`` (PNG) atomically and return the path."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    shorts = data["shorts"]
    n = len(shorts)
    pairs = list(itertools.combinations(range(n), 2))[:MAX_PAIRS]
    moments = w_moments(data["iorm"])
    cols = max(len(pairs), len(moments.shown), 2)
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
        f"Delta_r over training (relative; infinite ones: red triangles on the top edge, "
        f"{len(infinite)} here)",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")

    # 2. S, pairwise, the raw values S keeps
    members = data["members"]
    raw, measured = s_points(data)
    chosen = [k for k, m in enumerate(members) if m["selected"]]
    outside = "" if chosen or not data["selected"] else f"; selected {data['selected']}: not in S"
    for c, (i, j) in enumerate(pairs):
        span = cols // len(pairs)  # fewer pairs than heatmaps: each pair gets more width
        ax = fig.add_subplot(grid[1, c * span : (c + 1) * span])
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
        ax.set_xlabel(f"{shorts[i]} (raw)")
        ax.set_ylabel(f"{shorts[j]} (raw)")
        ax.grid(alpha=0.3)
        if c == 0:
            ax.set_title(f"S: {measured}{outside}", fontsize=8, loc="left", wrap=True)
            ax.legend(fontsize="small")

    # 3. W over time
    for c, r in enumerate(moments.shown):
        ax = fig.add_subplot(grid[2, c])
        w = np.asarray(r["W"], dtype=float)
        ax.imshow(w, vmin=0.0, vmax=1.0, cmap="viridis")
        for (a, b), value in np.ndenumerate(w):
            ax.text(b, a, fixed(value), ha="center", va="center", fontsize=8,
                    color="white" if value < 0.6 else "black")  # fmt: skip
        ax.set_xticks(range(n), shorts, fontsize=7)
        ax.set_yticks(range(n), [f"row {k} ({s})" for k, s in enumerate(shorts)], fontsize=7)
        when = "first record, phase" if r is moments.first else "end of phase"
        ax.set_title(f"W, {when} {r['phase']}\n(step {r['step']})", fontsize=9)
    note = w_note(data)
    if note is not None:
        fig.supxlabel(note, fontsize=9, color="tab:red")  # the layout keeps room for it
    if not moments.shown:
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
