"""Fig. 2 of the paper from a ``sulcus-lab solve strip`` output folder (leaf module:
matplotlib lives here).

(a) h against Delta for every B: stable points (index 0) solid, unstable dotted,
    B coloured yellow (1e-7) to magenta (1e-12); folds and reversing corners marked.
    Delta decreases to the right (compression increases to the right).
(b) against B: compressive strain 1 - lambda_x at X = 0 on the smooth branch at the
    loading fold and at the unloading corner, and the largest 1 - lambda_x on the free
    surface outside self-contact at the unloading corner; dashed: Biot 0.456 and the
    T point 0.354; dotted: the extrapolated limits of the summary.
(c) energy barrier E_unstable - E_stable at Delta evenly between the folds, against B.
Also plate force against Delta (``strip_force.png``).
Lengths in L_s, energies in mu0 L_s^2, forces in mu0 L_s (per unit depth).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.tri import Triangulation  # noqa: E402

from solver.branch import Branch  # noqa: E402
from solver.scenes.strip_fields import state_picture  # noqa: E402
from solver.stability import is_stable  # noqa: E402
from sulcus_lab.errors import PipelineInputError  # noqa: E402
from sulcus_lab.figures.save import write_figure  # noqa: E402
from sulcus_lab.io.branches import read_branches  # noqa: E402

BIOT = 0.456311
T_POINT = 0.354


# six B apart at a glance, yellow (1e-7) to magenta (1e-12) as in the paper
_PALETTE = ("#c99a00", "#ee7d00", "#e4521b", "#d0306a", "#b0209e", "#7a1fc2")


def colour(B: float) -> str:
    """The colour of skin stiffness B: the nearest of six steps from yellow-orange
    (B = 1e-7) to magenta (B = 1e-12)."""
    if not B > 0:
        return "k"  # the skinless strip (B = 0)
    k = int(np.clip(round(-math.log10(B)) - 7, 0, len(_PALETTE) - 1))
    return _PALETTE[k]


def _runs(mask: np.ndarray) -> list[slice]:
    """Maximal runs of equal values of ``mask`` as slices, overlapping by one point
    so the drawn curve is continuous."""
    out, start = [], 0
    for i in range(1, mask.size + 1):
        if i == mask.size or mask[i] != mask[start]:
            out.append(slice(max(start - 1, 0), i))
            start = i
    return out


def _fold_and_unloading(b: Branch) -> tuple[int | None, int | None]:
    """Point indices of the loading fold (first fold) and the T point (largest Delta
    after it, once the branch has turned back)."""
    ev = getattr(b, "events", [])
    folds = [e["point_index"] for e in ev if e["kind"] == "fold"]
    if not folds:
        return None, None
    iL = folds[0]
    turned = any(
        e["point_index"] > iL and (e["kind"] == "fold" or e.get("reverses")) for e in ev
    )
    if not turned:
        return iL, None
    return iL, iL + int(np.argmax(b.column("delta")[iL:]))


def draw_asymptote(ax, branches: list[Branch]) -> None:
    """The T-shaped limit (thick grey): the smallest B's top (smooth) branch down to
    its loading fold, labelled Biot point, and its bottom (self-contacting) branch
    from its T point (largest Delta after the turn)."""
    done = [b for b in branches if None not in _fold_and_unloading(b)]
    if not done:
        return
    b = min(done, key=lambda br: br.B)
    iL, iU = _fold_and_unloading(b)
    d, h = b.column("delta"), b.column("h")
    grey = {"color": "0.6", "lw": 6, "alpha": 0.45, "solid_capstyle": "round"}
    ax.plot(d[: iL + 1], h[: iL + 1], zorder=0, **grey)
    ax.plot(d[iU:], h[iU:], zorder=0, label=f"T-shaped limit (B = {b.B:.0e})", **grey)
    for i, name, dy in ((iL, "Biot point", 12), (iU, "T point", -16)):
        ax.annotate(f"{name}\nΔ = {d[i]:.4f}", (d[i], h[i]), xytext=(0, dy),
                    textcoords="offset points", ha="center", fontsize=7,
                    va="bottom" if dy > 0 else "top",
                    arrowprops={"arrowstyle": "-", "color": "0.4"})  # fmt: skip


def draw_h_delta(ax, branches: list[Branch]) -> None:
    for b in branches:
        d, h, idx = b.column("delta"), b.column("h"), b.column("index")
        if d.size == 0:
            continue
        stable = is_stable(idx, b.column("index_upper"))
        c = colour(b.B)
        for sl in _runs(stable):
            ls = "-" if stable[sl.stop - 1] else ":"
            ax.plot(d[sl], h[sl], ls, color=c, lw=1.5)
        ax.plot([], [], "-", color=c, label=f"B = {b.B:.0e}")
        for ev in getattr(b, "events", []):
            if ev["kind"] == "fold" or ev.get("reverses"):
                p = b.points[ev["point_index"]]
                ax.plot(p.delta, p.h, "o" if ev["kind"] == "fold" else "s", color=c,
                        ms=4, mec="k", mew=0.5)  # fmt: skip
    draw_asymptote(ax, branches)
    for fmt, label in (("o", "fold"), ("s", "reversing corner (self-contact)")):
        ax.plot([], [], fmt, color="w", mec="k", mew=0.7, ms=4, label=label)
    ax.plot([], [], "-", color="k", lw=1, label="stable")
    ax.plot([], [], ":", color="k", lw=1, label="unstable")
    _interesting_range(ax, branches)
    ax.set_xlabel("plate separation Δ (L_s)  — compression →")
    ax.set_ylabel("minimum height h (L_s)")
    ax.set_title("(a) bifurcation diagrams: solid stable, dotted unstable")
    ax.legend(fontsize=6, ncol=2)


def _interesting_range(ax, branches: list[Branch]) -> None:
    """Delta from beyond the largest T point to the smallest Delta traced (the plate
    contact corners at large Delta are left out); inverted: compression grows to
    the right."""
    lo, hi = [], []
    for b in branches:
        iL, iU = _fold_and_unloading(b)
        d = b.column("delta")
        if d.size == 0:
            continue
        lo.append(d.min())
        hi.append(d[iU] if iU is not None else d.max())
    if lo:
        span = max(hi) - min(lo)
        ax.set_xlim(max(hi) + 0.35 * span, min(lo) - 0.03 * span)
        pts = [(p.delta, p.h) for b in branches for p in b.points]
        x0, x1 = sorted(ax.get_xlim())
        hv = [hh for dd, hh in pts if x0 <= dd <= x1]
        if hv:
            pad = 0.05 * (max(hv) - min(hv) + 1e-12)
            ax.set_ylim(min(hv) - pad, max(hv) + 3 * pad)
    else:
        ax.invert_xaxis()


def inset_states(b: Branch) -> list[tuple[str, int]]:
    """(label, point index) of a top-, a middle- and a bottom-branch state of ``b``
    at the Delta halfway between its loading fold and its T point."""
    iL, iU = _fold_and_unloading(b)
    if iL is None or iU is None or iL == 0:
        return []
    d = b.column("delta")
    mid = 0.5 * (d[iL] + d[iU])
    out = []
    parts = (("top", 0, iL), ("middle", iL + 1, iU), ("bottom", iU + 1, d.size))
    for name, lo, hi in parts:
        if hi > lo:
            out.append((name, lo + int(np.argmin(np.abs(d[lo:hi] - mid)))))
    return out


def draw_inset(ax, prob, w: np.ndarray, B: float, title: str) -> None:
    """The mirrored strip near X = 0 coloured by strain-energy density, in a window
    of half-width 6 l_r (l_r = B^(1/3)) or 1.5 times the self-contact depth,
    whichever is larger, so every inset has the same size on the page; colour from
    0 (black) to the window's 99th percentile of W (light)."""
    pic = state_picture(prob, w)
    z = prob.full_z(w)
    top = prob.mp.positions(z, "upper")  # ordered by X1: [0] is X = 0
    on_plane = top[np.abs(top[:, 0]) < 1e-9 * max(1.0, abs(top[0, 1]))]
    depth = float(np.ptp(on_plane[:, 1])) if on_plane.shape[0] > 1 else 0.0
    # the skinless strip (B = 0) has no l_r: its window is W/20 at least
    l_r = B ** (1.0 / 3.0) if B > 0 else float(np.ptp(top[:, 1])) / 120.0
    half = max(6.0 * l_r, 1.5 * depth, 1e-12)
    cx, cy = 0.0, float(top[0, 1] + 0.5 * depth)
    x, tri, e = pic["x"], pic["tri"], pic["energy_density"]
    cen = x[tri].mean(axis=1)
    keep = np.all(np.abs(cen - [cx, cy]) < 1.6 * half, axis=1)
    tr = Triangulation(x[:, 0], x[:, 1], tri[keep])
    vmax = float(np.percentile(e[keep], 99)) if np.any(keep) else 1.0
    ax.tripcolor(tr, facecolors=e[keep], cmap="magma", vmin=0.0, vmax=vmax,
                 edgecolors="none")  # fmt: skip
    ax.set_xlim(cx - half, cx + half)
    ax.set_ylim(cy - half, cy + half)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=7)
    ax.text(0.02, 0.02, f"W ≤ {vmax:.2g} μ0, window {2 * half:.2g} L_s",
            transform=ax.transAxes, fontsize=5, color="w")  # fmt: skip


def fig2a(branches: list[Branch], path: Path) -> None:
    """Fig. 2(a) with the insets (when a branch carries its states)."""
    with_states = [b for b in branches if b.restart is not None and inset_states(b)]
    if not with_states:
        fig, ax = plt.subplots(figsize=(6, 4.5))
        draw_h_delta(ax, branches)
        fig.tight_layout()
        _save(fig, path)
        return
    fig = plt.figure(figsize=(8.5, 4.5))
    gs = fig.add_gridspec(3, 2, width_ratios=(3.2, 1.0))
    ax = fig.add_subplot(gs[:, 0])
    draw_h_delta(ax, branches)
    b = min(with_states, key=lambda br: br.B)
    prob = b.restart.params.problem()  # the problem the branch was computed on
    for k, (name, i) in enumerate(inset_states(b)):
        axi = fig.add_subplot(gs[k, 1])
        p = b.points[i]
        draw_inset(axi, prob, np.asarray(b.restart.w[i], float), b.B,
                   f"{'abc'[k]}: {name}, B = {b.B:.0e}, Δ = {p.delta:.4f}")  # fmt: skip
        ax.annotate("abc"[k], (p.delta, p.h), xytext=(4, 4), textcoords="offset points",
                    fontsize=8, weight="bold")  # fmt: skip
    fig.tight_layout()
    _save(fig, path)


def draw_strains(ax, summary: dict[str, Any]) -> None:
    B = np.asarray(summary["B"], float)
    series = (
        ("loading_fold_strain", "o-", "at X = 0, loading fold"),
        ("unloading_strain_X0_smooth", "s-", "at X = 0 (smooth branch), unloading"),
        ("unloading_max_strain_free", "^-", "max outside contact, unloading corner"),
    )
    pos = B > 0  # B = 0 (the skinless strip) cannot sit on the log axis: a line
    for (key, fmt, label), col in zip(series, ("C0", "C1", "C2"), strict=True):
        y = np.asarray(summary.get(key, [np.nan] * B.size), float)
        o = np.argsort(B[pos])
        ax.plot(B[pos][o], y[pos][o], fmt, label=label, ms=4, color=col)
        for y0 in y[~pos]:
            if np.isfinite(y0):
                ax.axhline(y0, color=col, lw=1.2, alpha=0.6,
                           label=f"skinless B = 0: {y0:.5f}")  # fmt: skip
    ax.axhline(BIOT, ls="--", color="k", lw=0.8, label="Biot 0.456")
    ax.axhline(T_POINT, ls="--", color="grey", lw=0.8, label="T point 0.354")
    limits = (("biot_limit", "k"), ("t_point_limit", "grey"),
              ("t_point_smooth_strain_limit", "tab:blue"))  # fmt: skip
    for key, col in limits:
        rec = summary.get(key, {}) or {}
        lim = rec.get("limit")
        if lim is not None:
            how = rec.get("method", "fit")
            if how == "power law" and rec.get("exponent_in_l_r") is not None:
                how += f", q = {rec['exponent_in_l_r']:.2f} in l_r"
            err = rec.get("stderr")
            pm = "" if err is None else f" ± {err:.1g}"
            ax.axhline(lim, ls=":", color=col, lw=0.8,
                       label=f"B → 0: {lim:.4f}{pm} ({how})")  # fmt: skip
    ax.set_xscale("log")
    ax.invert_xaxis()
    ax.set_xlabel("skin stiffness B (mu0 L_s^3)")
    ax.set_ylabel("compressive strain 1 − λx")
    ax.set_title("(b) critical strains")
    ax.legend(fontsize=6)
    draw_residuals(ax, summary)


def draw_residuals(ax, summary: dict[str, Any]) -> None:
    """The extrapolation fits' residuals (data − model, s0 + c l_r^q with q
    estimated) in a strip under panel (b), so a reader sees whether the fitted law
    describes the data or a plateau was reported instead."""
    keys = ("biot_limit", "t_point_limit", "t_point_smooth_strain_limit")
    fits = [(k, summary.get(k) or {}) for k in keys]
    fits = [(k, r) for k, r in fits if r.get("residuals") and r.get("B_used")]
    if not fits:
        return
    axr = ax.inset_axes((0.08, 0.06, 0.4, 0.22))
    names = {"biot_limit": "loading fold", "t_point_limit": "max free, T",
             "t_point_smooth_strain_limit": "smooth at T"}  # fmt: skip
    colours = {"biot_limit": "k", "t_point_limit": "grey",
               "t_point_smooth_strain_limit": "tab:blue"}  # fmt: skip
    for k, r in fits:
        axr.plot(r["B_used"], r["residuals"], "o-", color=colours[k], ms=2.5, lw=0.7,
                 label=f"{names[k]} ({r.get('method', 'fit')})")  # fmt: skip
    axr.axhline(0.0, color="0.7", lw=0.5)
    axr.set_xscale("log")
    axr.invert_xaxis()
    axr.tick_params(labelsize=5)
    axr.set_title("fit residuals (data − model)", fontsize=5)
    axr.legend(fontsize=4)


def draw_barrier(ax, summary: dict[str, Any]) -> None:
    rows = summary.get("energy_barrier", [])
    if not rows:
        ax.text(
            0.5,
            0.5,
            "no barrier (no complete S-curve)",
            ha="center",
            transform=ax.transAxes,
        )
    else:
        fr = rows[0]["fractions"]
        B = np.array([r["B"] for r in rows])
        dE = np.array([[np.nan if v is None else v for v in r["dE"]] for r in rows])
        o = np.argsort(B)
        for j, f in enumerate(fr):
            y = np.asarray(dE[o, j], dtype=float)
            if not np.any(y > 0):  # the fold itself: zero by definition
                continue
            ax.plot(
                B[o],
                np.where(y > 0, y, np.nan),
                "o-",
                ms=3,
                label=f"{f:.2f} of the way",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.invert_xaxis()
        ax.legend(fontsize=6)
    ax.set_xlabel("skin stiffness B (mu0 L_s^3)")
    ax.set_ylabel("ΔE = E_unstable − E_stable (mu0 L_s^2)")
    ax.set_title("(c) energy barrier between the folds")


def draw_force(ax, branches: list[Branch]) -> None:
    for b in branches:
        d, f, idx = b.column("delta"), b.column("plate_force"), b.column("index")
        if d.size == 0:
            continue
        stable = is_stable(idx, b.column("index_upper"))
        for sl in _runs(stable):
            ls = "-" if stable[sl.stop - 1] else ":"
            ax.plot(d[sl], f[sl], ls, color=colour(b.B))
        ax.plot([], [], "-", color=colour(b.B), label=f"B = {b.B:.0e}")
    ax.invert_xaxis()
    ax.set_xlabel("plate separation Δ (L_s)")
    ax.set_ylabel("plate force (mu0 L_s)")
    ax.legend(fontsize=7)


def _save(fig, path: Path) -> None:
    write_figure(fig, path, dpi=150)


def figures(folder: str | os.PathLike[str]) -> list[Path]:
    """Draw Fig. 2 (a)-(c) and the force curves of ``folder`` (a solve strip output:
    ``branches.h5`` and ``summary.json``); return the written files."""
    folder = Path(folder)
    h5 = folder / "branches.h5"
    sj = folder / "summary.json"
    for f in (h5, sj):
        if not f.exists():
            raise PipelineInputError(
                f"{f}: not found; run `sulcus-lab solve strip --B 1e-7 --out "
                f"{folder}` first"
            )
    branches = read_branches(h5)
    summary = json.loads(sj.read_text())
    summary = summary.get("summary", summary)
    fig2a(branches, folder / "fig2a_h_delta.png")
    out = [folder / "fig2a_h_delta.png"]
    for name, draw, data in (
        ("fig2b_strains.png", draw_strains, summary),
        ("fig2c_barrier.png", draw_barrier, summary),
        ("strip_force.png", draw_force, branches),
    ):
        fig, ax = plt.subplots(figsize=(6, 4.5))
        draw(ax, data)
        fig.tight_layout()
        _save(fig, folder / name)
        out.append(folder / name)
    return out
