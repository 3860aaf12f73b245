"""Figures of the ray tracer: rays through a section coloured by path family (the SI
ray-tracing figure), one raster, and a raster history (Fig. 4, right). Leaf module:
the only optics code that imports matplotlib."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from optics.trace import FAMILY_NAMES  # noqa: E402
from sulcus_lab.figures.save import write_figure  # noqa: E402

FAMILY_COLOURS = {
    "direct": "0.6",
    "lens": "tab:red",
    "sulcus": "tab:green",
    "ends": "tab:blue",
    "trapped": "tab:purple",
}


def plot_rays(
    section, scene, result, path: str | os.PathLike[str], raster=None, title: str = ""
) -> None:
    """Rays through the section, coloured by family; with ``raster`` (a
    RasterResult) a second panel shows the screen irradiance by family."""
    ncols = 2 if raster is not None else 1
    fig, axes = plt.subplots(1, ncols, figsize=(5.5 * ncols, 5.0), squeeze=False)
    ax = axes[0, 0]
    poly = np.vstack([section.polygon, section.polygon[:1]])
    ax.fill(poly[:, 0], poly[:, 1], color="lightsteelblue", alpha=0.6, lw=0)
    ax.plot(poly[:, 0], poly[:, 1], "k-", lw=0.8)
    if section.slit is not None:
        ax.plot(section.slit[:, 0], section.slit[:, 1], "m-", lw=1.5, label="air slit")
    seen = set()
    for leaf, pts in enumerate(result.paths):
        fam = FAMILY_NAMES[int(result.family[leaf])]
        lab = fam if fam not in seen else None
        seen.add(fam)
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            color=FAMILY_COLOURS[fam],
            lw=0.5,
            alpha=max(0.15, float(min(1.0, result.weight[leaf]))),
            label=lab,
        )
    xmin, ymin = section.polygon.min(axis=0)
    xmax, ymax = section.polygon.max(axis=0)
    span = max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - 0.3 * span, xmax + 0.3 * span)
    ax.set_ylim(ymin - 1.2 * span, ymax + 0.15 * span)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.legend(loc="lower right", fontsize=7)
    ax.set_title(title or "rays by path family")
    if raster is not None:
        ax2 = axes[0, 1]
        for fam, irr in raster.family_irradiance.items():
            if np.any(irr > 0):
                ax2.plot(
                    raster.x_centers_mm,
                    irr,
                    color=FAMILY_COLOURS[fam],
                    lw=0.8,
                    label=fam,
                )
        ax2.plot(raster.x_centers_mm, raster.irradiance, "k-", lw=1.0, label="total")
        ax2.set_xlabel("screen x (mm)")
        ax2.set_ylabel("irradiance (profile intensity units)")
        ax2.set_title(f"screen {scene.screen_y:.1f} mm, {raster.n_rays} rays")
        ax2.legend(fontsize=7)
    fig.tight_layout()
    write_figure(fig, path, dpi=130)


def plot_history(
    x_edges_mm: np.ndarray,
    irradiance: np.ndarray,
    path: str | os.PathLike[str],
    title: str = "",
) -> None:
    """Raster history image: screen x horizontally, state (loading step) vertically."""
    irr = np.asarray(irradiance, dtype=float)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    vmax = np.quantile(irr, 0.995) if irr.size else 1.0
    im = ax.imshow(
        irr,
        aspect="auto",
        origin="upper",
        cmap="inferno",
        extent=(x_edges_mm[0], x_edges_mm[-1], len(irr) - 0.5, -0.5),
        vmin=0,
        vmax=vmax if vmax > 0 else None,
        interpolation="nearest",
    )
    ax.set_xlabel("screen x (mm)")
    ax.set_ylabel("state (loading step)")
    ax.set_title(title or "ray-traced caustic history")
    fig.colorbar(im, ax=ax, label="irradiance (profile intensity units, gamma 0.4)")
    fig.tight_layout()
    write_figure(fig, path, dpi=130, fmt="png")
