"""Figures of the camera records: raster history, growing shadow, bead scar.

- :func:`raster_history_figure`: the measured caustic raster history (rows = plate
  steps in cycle order, columns = screen x in mm), with the formation and vanishing
  steps of each cycle marked (the paper's Fig. 4, left);
- :func:`shadow_outlines_figure`: the high-speed shadow outlines every ``every_s``
  seconds coloured by time (the SI's growing-caustic figure);
- :func:`beads_figure`: the bead image with the scar edges, and the width profile.

matplotlib (Agg) lives only here. Files are written atomically (temporary name, then
rename).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from analysis.beads import ScarProfile  # noqa: E402
from analysis.caustic import MeasuredHistory  # noqa: E402
from analysis.highspeed import GrowthResult  # noqa: E402
from sulcus_lab.figures.save import save_figure  # noqa: E402


def _save(fig, path: str | Path, formats: Sequence[str]) -> list[Path]:
    return save_figure(fig, path, formats=formats)


def raster_history_figure(
    history: MeasuredHistory,
    events: pd.DataFrame,
    path: str | Path,
    *,
    formats: Sequence[str] = ("png",),
) -> list[Path]:
    """Raster history image with formation (triangle) and vanishing (circle) marked.

    Parameters
    ----------
    history : MeasuredHistory
        From :func:`analysis.caustic.raster_history`.
    events : pandas.DataFrame
        From :func:`analysis.caustic.caustic_events`.
    path : str or Path
        Output file (suffix replaced per format).
    formats : sequence of str
        "png", "pdf", ...

    Returns
    -------
    list of Path
        Files written.
    """
    img = history.image
    steps = history.steps.reset_index(drop=True)
    fig, ax = plt.subplots(figsize=(5.0, 6.0))
    x = history.x_mm
    dx = float(x[1] - x[0]) if x.size > 1 else 1.0
    finite = img[np.isfinite(img)]
    vmax = float(np.percentile(finite, 99.5)) if finite.size else 1.0
    ax.imshow(
        img,
        aspect="auto",
        cmap="gray",
        vmin=0.0,
        vmax=vmax,
        extent=(x[0] - dx / 2, x[-1] + dx / 2, len(steps) - 0.5, -0.5),
        interpolation="nearest",
    )
    row_of = {int(s): r for r, s in enumerate(steps["step"])}
    for _, ev in events.iterrows():
        for key, marker, colour, label in (
            ("formation_step", ">", "tab:orange", "shadow forms"),
            ("vanishing_step", "o", "tab:cyan", "shadow vanishes"),
        ):
            s = int(ev[key])
            if s in row_of:
                r = row_of[s]
                ax.plot(
                    [x[0]],
                    [r],
                    marker=marker,
                    ms=9,
                    color=colour,
                    clip_on=False,
                    label=label if ev["cycle"] == events["cycle"].min() else None,
                )
                ax.axhline(r, color=colour, lw=0.6, ls="--")
    ticks = np.arange(0, len(steps), max(len(steps) // 12, 1))
    ax.set_yticks(ticks)
    ax.set_yticklabels(
        [f"{steps['gap_mm'][t]:.2f} (c{steps['cycle'][t]})" for t in ticks], fontsize=7
    )
    ax.set_xlabel("screen x (mm)")
    ax.set_ylabel("plate gap (mm), steps in cycle order")
    ax.set_title("caustic raster history")
    if ax.get_legend_handles_labels()[0]:  # a cycle without events draws no marker
        ax.legend(loc="lower right", fontsize=7)
    return _save(fig, path, formats)


def shadow_outlines_figure(
    result: GrowthResult,
    path: str | Path,
    *,
    every_s: float = 0.02,
    formats: Sequence[str] = ("png",),
) -> list[Path]:
    """Shadow outlines from nucleation on, one every ``every_s`` s, coloured by time."""
    table = result.table.set_index("frame")
    frames = sorted(result.outlines_mm)
    fig, ax = plt.subplots(figsize=(4.0, 6.0))
    if frames:
        t0 = float(table.loc[frames[0], "time_s"])
        chosen, last = [], -np.inf
        for f in frames:
            t = float(table.loc[f, "time_s"])
            if t - last >= every_s - 1e-9:
                chosen.append(f)
                last = t
        times = np.array([float(table.loc[f, "time_s"]) - t0 for f in chosen])
        norm = plt.Normalize(times.min(), max(times.max(), times.min() + 1e-9))
        cmap = plt.get_cmap("viridis")
        for f, t in zip(chosen, times, strict=True):
            c = result.outlines_mm[f]
            closed = np.vstack([c, c[:1]])
            ax.plot(closed[:, 0], closed[:, 1], color=cmap(norm(t)), lw=1.0)
        sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
        fig.colorbar(sm, ax=ax, label="time after nucleation (s)")
    ax.set_aspect("equal")
    ax.invert_yaxis()
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    ax.set_title(f"growing shadow, every {1000 * every_s:g} ms")
    return _save(fig, path, formats)


def beads_figure(
    image: np.ndarray,
    profile: ScarProfile,
    mm_per_px: float,
    path: str | Path,
    *,
    center_px: tuple[float, float] | None = None,
    formats: Sequence[str] = ("png",),
) -> list[Path]:
    """Bead image with the scar edges (left) and the width along the scar (right)."""
    h, w = image.shape[:2]
    cu, cv = ((w - 1) / 2, (h - 1) / 2) if center_px is None else center_px
    tab = profile.table
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(8.0, 6.0), width_ratios=[1.0, 1.3])
    extent = (
        (-cu - 0.5) * mm_per_px,
        (w - 0.5 - cu) * mm_per_px,
        (h - 0.5 - cv) * mm_per_px,
        (-cv - 0.5) * mm_per_px,
    )
    img = image if profile.scar_direction == "vertical" else image.T
    if profile.scar_direction != "vertical":
        extent = (extent[2], extent[3], extent[1], extent[0])
    ax0.imshow(img, cmap="gray", extent=extent, aspect="equal")
    ax0.plot(tab["left_mm"], tab["z_mm"], ".", color="tab:red", ms=3, label="edges")
    ax0.plot(tab["right_mm"], tab["z_mm"], ".", color="tab:red", ms=3)
    ax0.set_xlabel("across the scar (mm)")
    ax0.set_ylabel("z along the scar (mm)")
    ax0.legend(loc="upper right", fontsize=7)
    ax1.plot(tab["z_mm"], tab["width_mm"], "o-", ms=3)
    ax1.set_xlabel("z along the scar (mm)")
    ax1.set_ylabel("scar width (mm)")
    ax1.set_title(f"bead-free scar (tilt {profile.tilt_deg:.2f} deg)")
    ax1.grid(alpha=0.3)
    return _save(fig, path, formats)
