"""Force figures of a processed experiment (leaf module: matplotlib lives here).

- :func:`force_gap_loops`: equilibrated force against gap for every cycle, loading
  (solid) and unloading (dashed), error bars the force's standard deviation in an
  averaging window (as in the paper's SI force–displacement figure).
- :func:`event_traces`: the force around each sulcification event, window means with
  their standard deviation, the raw samples behind them, plate moves shaded and the
  event's half-way time marked (the paper's SI force time-series figure).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from analysis.forcelog import ForceLog  # noqa: E402
from analysis.windows import window_stats  # noqa: E402
from sulcus_lab.figures.save import write_figure  # noqa: E402

#: Seconds shown each side of an event.
EVENT_SPAN_S = 75.0


def force_gap_loops(curve: pd.DataFrame, path: Path) -> Path:
    """Draw the force–gap loops of all cycles into ``path`` (PNG)."""
    fig, ax = plt.subplots(figsize=(6.0, 4.5), constrained_layout=True)
    cycles = sorted(curve["cycle"].unique())
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, max(len(cycles), 1)))
    for colour, c in zip(colours, cycles, strict=True):
        cyc = curve[curve["cycle"] == c]
        for branch, style in (("loading", "-"), ("unloading", "--")):
            b = cyc[cyc["branch"] == branch]
            if branch == "unloading" and len(b):
                # Join the loop at its turning point.
                b = pd.concat([cyc[cyc["branch"] == "loading"].tail(1), b])
            if not len(b):
                continue
            ax.errorbar(
                b["gap_mm"],
                b["force_N"],
                yerr=b["force_std_N"],
                fmt="o" + style,
                ms=3,
                lw=1,
                capsize=2,
                color=colour,
                label=f"cycle {c} {branch}",
            )
    ax.set_xlabel("plate gap Δ (mm)")
    ax.set_ylabel("plate force (N, compressive > 0)")
    ax.set_title("equilibrated force at the end of each dwell")
    ax.invert_xaxis()  # loading (decreasing gap) reads left to right
    ax.legend(fontsize=7)
    write_figure(fig, path, dpi=150)
    return path


def event_traces(
    log: ForceLog,
    steps: pd.DataFrame,
    events: pd.DataFrame,
    path: Path,
    *,
    window_s: float = 1.0,
) -> Path:
    """Draw the force around each event (one panel per event) into ``path``."""
    n = len(events)
    fig, axes = plt.subplots(
        n, 1, figsize=(7.0, 2.6 * n), constrained_layout=True, squeeze=False
    )
    for ax, e in zip(axes[:, 0], events.itertuples(index=False), strict=True):
        a, b = e.time_s - EVENT_SPAN_S, e.time_s + EVENT_SPAN_S
        i0, i1 = np.searchsorted(log.time_s, [a, b])
        t, f = log.time_s[i0:i1], log.force_N[i0:i1]
        ax.plot(t, f, color="0.8", lw=0.4, label="samples")
        w = window_stats(
            t,
            f,
            window_s,
            t0=log.time_s[0] + np.floor((a - log.time_s[0]) / window_s) * window_s,
        )
        ax.errorbar(
            w["t_mid_s"],
            w["mean"],
            yerr=w["std"],
            fmt=".",
            ms=2,
            lw=0.6,
            color="C0",
            label=f"{window_s:g} s means ± std",
        )
        moves = steps.dropna(subset=["move_start_s"])
        first = True
        for m in moves.itertuples(index=False):
            if m.move_end_s >= a and m.move_start_s <= b:
                ax.axvspan(
                    m.move_start_s,
                    m.move_end_s,
                    color="C1",
                    alpha=0.3,
                    lw=0,
                    label="plate move" if first else None,
                )
                first = False
        ax.axvline(e.time_s, color="C3", lw=0.8, label="event (half-way)")
        ax.set_xlim(a, b)
        ax.set_ylabel("force (N)")
        ax.set_title(
            f"cycle {e.cycle}: sulcus at t = {e.time_s:.2f} s, gap {e.gap_mm:.2f} mm, "
            f"jump {e.force_jump_N:+.4f} N",
            fontsize=9,
        )
        ax.legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("time (s)")
    write_figure(fig, path, dpi=150)
    return path
