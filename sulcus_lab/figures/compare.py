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
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import LogLocator, ScalarFormatter  # noqa: E402

from sulcus_lab.figures.save import save_figure  # noqa: E402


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
    return save_figure(fig, Path(path), pdf)


_FORM, _VAN = "tab:orange", "deepskyblue"
_STYLE = {"measured": "-", "mapping": "--", "full": ":"}


def _colour_limit(*histories: np.ndarray | None) -> float:
    """Upper end of the common colour scale: the 99.5th percentile of every shown
    value, between 1 (the sheet's peak) and 3 (brighter caustics saturate)."""
    vals = np.concatenate(
        [h[np.isfinite(h)].ravel() for h in histories if h is not None]
    )
    return float(np.clip(np.percentile(vals, 99.5), 1.0, 3.0))


def _event_lines(ax, events, style: str, label_x: float | None, gap, ha="left"):
    """Horizontal lines at each cycle's formation and vanishing step (labelled with
    the gap at ``label_x`` when given)."""
    for e in events:
        for step, colour in ((e.formation_step, _FORM), (e.vanishing_step, _VAN)):
            if step is None:
                continue
            ax.axhline(step, color=colour, lw=1.1, ls=_STYLE[style])
            if label_x is not None:
                ax.text(
                    label_x,
                    step - 0.4,
                    f"{gap[step]:.2f} mm",
                    color=colour,
                    fontsize=6.5,
                    ha=ha,
                    va="bottom",
                )


def _history_panel(ax, img, x, n_steps, norm, title):
    im = ax.imshow(
        img,
        aspect="auto",
        origin="upper",
        cmap="inferno",
        norm=norm,
        extent=(x[0], x[-1], n_steps - 0.5, -0.5),
        interpolation="nearest",
    )
    ax.set_xlabel("screen x (mm)")
    ax.set_title(title, fontsize=9)
    return im


def _gap_panel(ax, fig4):
    """Plate gap per step (the protocol), with the mapping's thresholds."""
    steps = np.arange(fig4.gap_mm.size)
    ax.plot(fig4.gap_mm, steps, "k.-", ms=2.5, lw=0.8)
    lines = [
        (g, colour, name)
        for g, colour, name in (
            (fig4.fold_gap_mm, _FORM, "loading fold"),
            (fig4.sulcus_end_gap_mm, _VAN, "sulcus branch ends"),
        )
        if g is not None
    ]
    for i, (g, colour, name) in enumerate(lines):
        ax.axvline(g, color=colour, lw=0.9, ls="--")
        ax.text(
            0.0,
            1.01 + 0.045 * (len(lines) - 1 - i),
            f"{name} {g:.2f} mm",
            color=colour,
            fontsize=6.5,
            transform=ax.transAxes,
            va="bottom",
        )
    ax.set_xlabel("plate gap (mm)")
    ax.set_ylabel("step (loading cycle, top to bottom)")
    ax.invert_xaxis()


def _ncc_panel(ax, fig4):
    steps = np.arange(fig4.gap_mm.size)
    phase = fig4.phases()
    for k in np.flatnonzero(phase == "during"):
        ax.axhspan(k - 0.5, k + 0.5, color="0.88", lw=0)
    ax.axvline(0.0, color="0.6", lw=0.6)
    ax.plot(fig4.ncc, steps, "k.-", ms=3, lw=0.8)
    means = fig4.ncc_by_phase()
    txt = "\n".join(
        f"{k.split('_')[0]} {'—' if v is None else f'{v:.2f}'}"
        for k, v in means.items()
        if k != "without_sulcus"
    )
    ax.set_xlim(-1.05, 1.05)
    ax.set_xlabel("NCC; mean per phase\n" + txt, fontsize=8)
    ax.set_title("NCC per step\n(1 same shape,\n0 unrelated)", fontsize=8)


def plot_fig4(path: str | os.PathLike[str], fig4, pdf: bool = False) -> list[Path]:
    """The paper's Fig. 4 from :class:`sulcus_lab.compare.caustics.Fig4Data`.

    Panels (rows = steps, shared): the plate gap of each step with the loading fold
    and the end of the sulcus branch; the measured history; the simulated one in the
    camera field; the simulated one on the whole screen (camera field dashed); the
    NCC per step (grey: measured sulcus steps). One colour scale for the three
    histories (intensity / the unshadowed sheet's peak, colour bar). Lines: measured
    formation (orange) and vanishing (blue), solid; simulated from the mapping (the
    fold jump and the end of the sulcus branch), dashed; simulated from the
    full-screen trace, dotted. Red ticks at the camera panel's edges: steps whose
    simulated shadow reaches past the camera field.
    """
    n = fig4.gap_mm.size
    has_full = fig4.full is not None
    has_ncc = fig4.ncc is not None
    widths = [0.45, 1.0, 1.0] + ([1.4] if has_full else []) + ([0.5] if has_ncc else [])
    fig = plt.figure(figsize=(3.0 + 2.3 * sum(widths), 6.6))
    gs = fig.add_gridspec(1, len(widths) + 1, width_ratios=[*widths, 0.05], wspace=0.12)
    axes = [fig.add_subplot(gs[0, 0])]
    axes += [fig.add_subplot(gs[0, i], sharey=axes[0]) for i in range(1, len(widths))]
    cax = fig.add_subplot(gs[0, -1])
    norm = Normalize(0.0, _colour_limit(fig4.measured, fig4.simulated, fig4.full))
    x = fig4.x_mm
    _gap_panel(axes[0], fig4)
    im = _history_panel(axes[1], fig4.measured, x, n, norm, "measured (camera)")
    _event_lines(axes[1], fig4.measured_events, "measured", x[0], fig4.gap_mm)
    _history_panel(axes[2], fig4.simulated, x, n, norm, "simulated (camera field)")
    _event_lines(axes[2], fig4.mapped_events, "mapping", x[0], fig4.gap_mm)
    if fig4.beyond_field is not None:
        _beyond_field_marks(axes[2], fig4.beyond_field, x)
    k = 3
    if has_full:
        _full_screen_panel(axes[k], fig4, n, norm)
        k += 1
    if has_ncc:
        _ncc_panel(axes[k], fig4)
    for ax in axes[1:]:
        ax.tick_params(labelleft=False)
    axes[0].set_ylim(n - 0.5, -0.5)
    cb = fig.colorbar(im, cax=cax, extend="max")
    cb.set_label("intensity / peak of the unshadowed sheet (step 0)", fontsize=8)
    fig.legend(
        handles=_fig4_legend_handles(),
        loc="lower center",
        ncol=4,
        fontsize=7,
        frameon=False,
        bbox_to_anchor=(0.5, -0.1),
    )
    fig.text(0.5, -0.12, fig4.ncc_meaning + ".", ha="center", fontsize=7)
    if fig4.title:
        fig.suptitle(fig4.title, fontsize=10)
    return save_figure(fig, Path(path), pdf)


def _beyond_field_marks(ax, beyond: np.ndarray, x: np.ndarray) -> None:
    """Red carets at both edges of the camera panel on the steps whose simulated
    shadow reaches past the camera field."""
    rows = np.flatnonzero(beyond)
    for xe, mk in ((x[0], 5), (x[-1], 4)):  # caret markers at the edges
        ax.plot(
            np.full(rows.size, xe),
            rows,
            marker=mk,
            ls="none",
            color="red",
            ms=6,
            clip_on=False,
        )


def _full_screen_panel(ax, fig4, n: int, norm) -> None:
    """The simulated history on the whole screen, the camera field dashed, with the
    mapping's events and those read on the whole screen."""
    x, xf = fig4.x_mm, fig4.full_x_mm
    _history_panel(ax, fig4.full, xf, n, norm, "simulated, whole screen")
    for xe in (x[0], x[-1]):
        ax.axvline(xe, color="white", lw=0.8, ls=(0, (4, 3)))
    _event_lines(ax, fig4.mapped_events, "mapping", None, fig4.gap_mm)
    _event_lines(ax, fig4.full_events, "full", xf[-1], fig4.gap_mm, "right")


def _fig4_legend_handles() -> list:
    """The legend of Fig. 4: event line styles and colours, the red carets, the
    camera field."""
    return [
        Line2D([], [], color="0.3", ls=_STYLE["measured"], label="measured event"),
        Line2D(
            [],
            [],
            color="0.3",
            ls=_STYLE["mapping"],
            label="simulated: fold jump / end of sulcus branch (mapping)",
        ),
        Line2D([], [], color="0.3", ls=":", label="simulated: full-screen shadow"),
        Line2D([], [], color=_FORM, label="formation"),
        Line2D([], [], color=_VAN, label="vanishing"),
        Line2D(
            [],
            [],
            color="red",
            marker=4,
            ls="none",
            label="simulated shadow beyond the camera field",
        ),
        Line2D([], [], color="0.5", ls=(0, (4, 3)), label="camera field"),
    ]


def plot_shadow_width(
    path: str | os.PathLike[str], record: dict, pdf: bool = False
) -> list[Path]:
    """The shadow's extent against the plate gap: measured (camera field) against
    simulated on the whole screen, from the ``caustic_history.shadow_width`` record
    of ``comparison.json``; the camera field's width as a line."""
    w = record["shadow_width"]
    gap = np.asarray(w["gap_mm"], dtype=float)

    def arr(key: str) -> np.ndarray:
        return np.array([np.nan if v is None else v for v in w[key]], dtype=float)

    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for key, colour, name in (
        ("measured_mm", "k", "measured"),
        ("simulated_full_screen_mm", "tab:red", "simulated, whole screen"),
    ):
        v = arr(key)
        for c in np.unique(w["cycle"]):
            m = np.asarray(w["cycle"]) == c
            ax.plot(
                gap[m],
                v[m],
                ".-",
                color=colour,
                ms=4,
                lw=0.8,
                alpha=1.0 if c == 0 else 0.5,
                label=f"{name}, cycle {c}",
            )
    lo, hi = record["camera_field_mm"]
    ax.axhline(hi - lo, color="0.5", ls="--", lw=0.8, label="camera field width")
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(plt.NullFormatter())
    ax.set_xlabel("plate gap (mm)")
    ax.set_ylabel("shadow extent between its caustic flanks (mm)")
    ax.set_title("shadow width against gap", fontsize=9)
    ax.legend(fontsize=7)
    return save_figure(fig, Path(path), pdf)
