"""Figures of the compressed free beam (``sulcus-lab solve beam``; leaf module:
matplotlib lives here). Lengths in the thickness H, forces in mu0 H per unit
depth, energy densities in mu0.

- ``beam_diagram.png``: (a) end force against end strain Delta/L like the SI's
  sketch: straight branch (solid where stable, dotted where unstable), its linear
  instabilities (red crosses), the buckled branch (stable solid, unstable dotted),
  the sulcus nucleation (fold or contact corner) marked; (b) the inner-face strain
  at the plate against Delta/L with Biot 0.456 and the T-point 0.354.
- ``beam_spectrum.png``: the exact flexural thresholds against aspect ratio
  (n = 1 .. 8) with this beam's FE thresholds.
- ``beam_states.png``: deformed states coloured by the stored-energy density.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402

from solver.stability import is_stable  # noqa: E402
from sulcus_lab.figures.save import write_figure  # noqa: E402

BIOT = 0.456311
T_POINT = 0.354


def _save(fig, path: Path) -> None:
    write_figure(fig, path, dpi=110, fmt="png")


def _stability_lines(
    ax, x: np.ndarray, y: np.ndarray, idx: np.ndarray, colour, label: str
) -> None:
    stable = is_stable(idx)
    first = True
    for i in range(1, x.size):
        ls = "-" if stable[i] and stable[i - 1] else ":"
        ax.plot(x[i - 1 : i + 1], y[i - 1 : i + 1], ls, color=colour,
                label=label if first else None)  # fmt: skip
        first = False


def diagram(
    path: Path,
    summary: dict[str, Any],
    straight: dict[str, np.ndarray],
    buckled: dict[str, np.ndarray],
) -> None:
    """``straight``/``buckled``: arrays strain, end_force, inner_strain, index."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.3))
    for data, col, lab in (
        (straight, "k", "straight"),
        (buckled, "tab:blue", "buckled (n = 1)"),
    ):
        if data["strain"].size > 1:
            _stability_lines(
                ax, data["strain"], data["end_force"], data["index"], col, lab
            )
            _stability_lines(
                ax2, data["strain"], data["inner_strain"], data["index"], col, lab
            )
    s, f = straight["strain"], straight["end_force"]
    for t in summary.get("thresholds", []):
        ax.plot(t["strain"], np.interp(t["strain"], s, f), "x", color="r", ms=9, mew=2)
        ax2.plot(t["strain"], t["strain"], "x", color="r", ms=9, mew=2)
    nuc = summary.get("nucleation")
    if nuc:
        fb = np.interp(nuc["strain"], buckled["strain"], buckled["end_force"])
        ax.plot(
            nuc["strain"],
            fb,
            "o",
            mfc="none",
            color="m",
            ms=10,
            label=f"sulcus: {nuc['kind']}",
        )
        ax2.plot(nuc["strain"], nuc["inner_strain"], "o", mfc="none", color="m", ms=10)
    ax2.axhline(BIOT, color="k", ls="--", lw=0.8, label="Biot 0.456")
    ax2.axhline(T_POINT, color="0.5", ls=":", label="T-point 0.354")
    ax.set_xlabel("end strain Δ/L")
    ax.set_ylabel("end force dE/dΔ (μ₀ H)")
    ax.set_title(
        f"L/H = {summary['aspect']:g}, B = {summary['B']:g} μ₀H³ "
        "(solid stable, dotted unstable; x linear instabilities)",
        fontsize=8,
    )
    ax.legend(fontsize=7)
    ax2.set_xlabel("end strain Δ/L")
    ax2.set_ylabel("inner-face strain at the plate")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def spectrum(
    path: Path,
    aspect: float,
    fe_strains: Sequence[float],
    exact: Callable[[float, int], float],
    n_modes: int = 8,
) -> None:
    """Exact flexural thresholds exact(a, n) against a in [1, 20], FE marked."""
    fig, ax = plt.subplots(figsize=(6, 4.3))
    a = np.geomspace(1.0, 20.0, 120)
    for n in range(1, n_modes + 1):
        ax.plot(
            a, [exact(x, n) for x in a], lw=0.8, color=plt.cm.viridis(n / (n_modes + 1))
        )
    ax.plot(
        [aspect] * len(fe_strains),
        fe_strains,
        "x",
        color="r",
        ms=8,
        label="FE thresholds (this run)",
    )
    ax.axhline(BIOT, color="k", ls="--", lw=0.8, label="Biot 0.456")
    ax.axhline(T_POINT, color="0.5", ls=":", label="T-point 0.354")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("aspect ratio L/H")
    ax.set_ylabel("critical end strain")
    ax.set_title(f"flexural instabilities n = 1 .. {n_modes} (exact)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def states(
    path: Path,
    fields: Sequence[dict[str, Any]],
    titles: Sequence[str],
    zoom: float = 0.4,
) -> None:
    """Deformed meshes coloured by the element stored-energy density (top row)
    and a window of half-width ``zoom`` (H) around each field's ``focus`` (the
    inner corner at the plate X1 = 0, where the sulcus forms; bottom row)."""
    k = len(fields)
    if k == 0:
        return
    fig, axes = plt.subplots(2, k, figsize=(3.2 * k + 1.0, 6.4), squeeze=False)
    vmax = max(float(np.percentile(f["energy_density"], 99.5)) for f in fields)
    vmax = vmax if math.isfinite(vmax) and vmax > 0 else 1.0
    im = None
    for j, (f, t) in enumerate(zip(fields, titles, strict=True)):
        tri = Triangulation(f["x"][0], f["x"][1], f["t"].T)
        for row in (0, 1):
            ax = axes[row, j]
            im = ax.tripcolor(
                tri,
                facecolors=f["energy_density"],
                cmap="magma",
                vmin=0.0,
                vmax=vmax,
                edgecolors="none",
            )
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
        axes[0, j].set_title(t, fontsize=7)
        c = f.get("focus")
        if c is not None:
            axes[1, j].set_xlim(c[0] - 0.25 * zoom, c[0] + 1.75 * zoom)
            axes[1, j].set_ylim(c[1] - zoom, c[1] + zoom)
            axes[1, j].set_title("at the plate (inner corner)", fontsize=7)
    fig.colorbar(im, ax=axes.ravel().tolist(), label="½(|F|²−2) (μ₀)", shrink=0.8)
    _save(fig, path)
