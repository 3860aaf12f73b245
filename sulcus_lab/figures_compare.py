"""Figures of the experiment-simulation comparison (leaf module: matplotlib lives here).

- :func:`plot_force_fit`: the paper's SI force figure: measured loops (equilibrated
  force ± window std per dwell), the fitted compression curve
  ``scale * F_model(gap) + offset_N`` and the simulated unloading (sulcus) curve with
  the same scale and offset.
- :func:`plot_caustic_comparison`: the paper's Fig. 4 side by side: measured and
  simulated raster histories (step × screen x), formation and vanishing steps marked.

Each writes PNG (and PDF when asked) atomically and returns the paths written.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sulcus_lab.atomic import atomic_path  # noqa: E402


def _save(fig, path: Path, pdf: bool) -> list[Path]:
    out = []
    for suffix in (".png", ".pdf") if pdf else (".png",):
        final = path.with_suffix(suffix)
        with atomic_path(final) as tmp:
            fig.savefig(tmp, dpi=150, bbox_inches="tight", format=suffix[1:])
        out.append(final)
    plt.close(fig)
    return out


def plot_force_fit(
    path: str | os.PathLike[str],
    loops: Sequence[dict],
    scale: float,
    offset_N: float,
    model_gap_mm: np.ndarray,
    model_f: np.ndarray,
    fitted_gap_mm: np.ndarray | None = None,
    unloading_gap_mm: np.ndarray | None = None,
    unloading_f: np.ndarray | None = None,
    title: str = "",
    pdf: bool = False,
) -> list[Path]:
    """Measured loops with error bars, fitted compression curve, simulated unloading.

    Parameters
    ----------
    loops : one dict per cycle with arrays ``gap_mm``, ``force_N``, ``std_N`` and a
        boolean ``loading`` (N, mm).
    scale, offset_N : the fit (``force_N = scale * f + offset_N``).
    model_gap_mm, model_f : the compression model curve.
    fitted_gap_mm : the gaps the fit used (drawn as filled markers).
    unloading_gap_mm, unloading_f : the simulated unloading (sulcus) branch, in the
        model's unit, drawn with the same scale and offset.
    """
    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    colours = plt.cm.Greens(np.linspace(0.5, 0.95, max(len(loops), 1)))
    for k, loop in enumerate(loops):
        g = np.asarray(loop["gap_mm"])
        f = np.asarray(loop["force_N"])
        s = np.asarray(loop["std_N"])
        ld = np.asarray(loop["loading"], dtype=bool)
        for mask, marker, lab in ((ld, "v", "loading"), (~ld, "^", "unloading")):
            if mask.any():
                ax.errorbar(
                    g[mask],
                    f[mask],
                    yerr=s[mask],
                    fmt=marker + "-",
                    ms=3,
                    lw=0.8,
                    capsize=2,
                    color=colours[k],
                    label=f"cycle {k} {lab}",
                )
    gmin = min(np.min(lp["gap_mm"]) for lp in loops) if loops else model_gap_mm[0]
    gmax = max(np.max(lp["gap_mm"]) for lp in loops) if loops else model_gap_mm[-1]
    m = (model_gap_mm >= gmin - 0.3) & (model_gap_mm <= gmax + 0.3)
    ax.plot(
        model_gap_mm[m],
        scale * model_f[m] + offset_N,
        color="tab:red",
        lw=1.5,
        label="fitted compression (smooth) branch",
    )
    if unloading_gap_mm is not None and unloading_f is not None:
        mu = (unloading_gap_mm >= gmin - 0.3) & (unloading_gap_mm <= gmax + 0.3)
        ax.plot(
            unloading_gap_mm[mu],
            scale * unloading_f[mu] + offset_N,
            color="black",
            lw=1.2,
            label="simulated unloading (sulcus) branch",
        )
    if fitted_gap_mm is not None and len(fitted_gap_mm):
        ax.plot(
            fitted_gap_mm,
            scale * np.interp(fitted_gap_mm, model_gap_mm, model_f) + offset_N,
            "o",
            ms=3,
            mfc="none",
            color="tab:red",
            label="points fitted",
        )
    ax.set_xlabel("plate gap Δ (mm)")
    ax.set_ylabel("plate force (N)")
    ax.set_title(title or f"force fit: scale {scale:.4g}, offset {offset_N:.3g} N")
    ax.legend(fontsize=7)
    return _save(fig, Path(path), pdf)


def plot_caustic_comparison(
    path: str | os.PathLike[str],
    measured: np.ndarray,
    measured_x_mm: np.ndarray,
    simulated: np.ndarray,
    simulated_x_mm: np.ndarray,
    step_gap_mm: np.ndarray,
    measured_events: tuple[int | None, int | None] = (None, None),
    simulated_events: tuple[int | None, int | None] = (None, None),
    ncc: np.ndarray | None = None,
    pdf: bool = False,
) -> list[Path]:
    """Fig. 4 side by side: raster histories (rows = steps, columns = screen x).

    ``*_events`` are (formation step, vanishing step), drawn as horizontal lines and
    labelled with their gap; ``ncc`` (per step) is drawn in a narrow third panel.
    """
    ncols = 3 if ncc is not None else 2
    widths = [1, 1, 0.35][:ncols]
    fig, axes = plt.subplots(
        1, ncols, figsize=(7.5, 5.0), sharey=True, width_ratios=widths
    )
    steps = np.arange(measured.shape[0])
    panels = (
        (axes[0], measured, measured_x_mm, measured_events, "measured"),
        (axes[1], simulated, simulated_x_mm, simulated_events, "simulated"),
    )
    for ax, img, x, ev, title in panels:
        ax.imshow(
            img,
            aspect="auto",
            origin="upper",
            cmap="gray",
            extent=(x[0], x[-1], steps[-1] + 0.5, -0.5),
            interpolation="nearest",
        )
        for step, name, colour in zip(
            ev, ("formation", "vanishing"), ("tab:orange", "tab:cyan"), strict=True
        ):
            if step is not None:
                ax.axhline(step, color=colour, lw=1)
                ax.text(
                    x[0],
                    step - 0.6,
                    f"{name} {step}: {step_gap_mm[step]:.2f} mm",
                    color=colour,
                    fontsize=7,
                )
        ax.set_xlabel("screen x (mm)")
        ax.set_title(title)
    axes[0].set_ylabel("step")
    if ncc is not None:
        axes[2].plot(ncc, steps, "k.-", ms=3, lw=0.8)
        axes[2].set_xlabel("NCC")
        axes[2].set_xlim(-1.05, 1.05)
    return _save(fig, Path(path), pdf)
