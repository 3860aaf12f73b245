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

from solver.branch import Branch  # noqa: E402
from sulcus_lab.errors import PipelineInputError  # noqa: E402
from sulcus_lab.io.atomic import atomic_path  # noqa: E402
from sulcus_lab.io.branches import read_branches  # noqa: E402

BIOT = 0.456311
T_POINT = 0.354


def colour(B: float) -> tuple[float, float, float, float]:
    """Yellow for B = 1e-7 to magenta for B = 1e-12 (the paper's palette)."""
    f = (math.log10(B) + 12.0) / 5.0
    # stop short of pure yellow, which is invisible on white
    return plt.cm.spring(0.85 * float(np.clip(f, 0.0, 1.0)))


def _runs(mask: np.ndarray) -> list[slice]:
    """Maximal runs of equal values of ``mask`` as slices, overlapping by one point
    so the drawn curve is continuous."""
    out, start = [], 0
    for i in range(1, mask.size + 1):
        if i == mask.size or mask[i] != mask[start]:
            out.append(slice(max(start - 1, 0), i))
            start = i
    return out


def draw_h_delta(ax, branches: list[Branch]) -> None:
    for b in branches:
        d, h, idx = b.column("delta"), b.column("h"), b.column("index")
        if d.size == 0:
            continue
        stable = idx == 0
        c = colour(b.B)
        for sl in _runs(stable):
            ls = "-" if stable[sl.stop - 1] else ":"
            ax.plot(d[sl], h[sl], ls, color=c, lw=1.5)
        ax.plot([], [], "-", color=c, label=f"B = {b.B:.0e}")
        for ev in getattr(b, "events", []):
            if ev["kind"] == "fold" or ev.get("reverses"):
                p = b.points[ev["point_index"]]
                ax.plot(
                    p.delta,
                    p.h,
                    "o" if ev["kind"] == "fold" else "s",
                    color=c,
                    ms=4,
                    mec="k",
                    mew=0.5,
                )
    ax.invert_xaxis()
    ax.set_xlabel("plate separation Δ (L_s)  — compression →")
    ax.set_ylabel("minimum height h (L_s)")
    ax.set_title("(a) bifurcation diagrams: solid stable, dotted unstable")
    ax.legend(fontsize=7)


def draw_strains(ax, summary: dict[str, Any]) -> None:
    B = np.asarray(summary["B"], float)
    series = (
        ("loading_fold_strain", "o-", "at X = 0, loading fold"),
        ("unloading_strain_X0_smooth", "s-", "at X = 0 (smooth branch), unloading"),
        ("unloading_max_strain_free", "^-", "max outside contact, unloading corner"),
    )
    for key, fmt, label in series:
        y = np.asarray(summary.get(key, [np.nan] * B.size), float)
        o = np.argsort(B)
        ax.plot(B[o], y[o], fmt, label=label, ms=4)
    ax.axhline(BIOT, ls="--", color="k", lw=0.8, label="Biot 0.456")
    ax.axhline(T_POINT, ls="--", color="grey", lw=0.8, label="T point 0.354")
    for key, col in (("biot_limit", "k"), ("t_point_limit", "grey")):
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
        stable = idx == 0
        for sl in _runs(stable):
            ls = "-" if stable[sl.stop - 1] else ":"
            ax.plot(d[sl], f[sl], ls, color=colour(b.B))
        ax.plot([], [], "-", color=colour(b.B), label=f"B = {b.B:.0e}")
    ax.invert_xaxis()
    ax.set_xlabel("plate separation Δ (L_s)")
    ax.set_ylabel("plate force (mu0 L_s)")
    ax.legend(fontsize=7)


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150, format=path.suffix.lstrip("."))
    plt.close(fig)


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
    out = []
    for name, draw, data in (
        ("fig2a_h_delta.png", draw_h_delta, branches),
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
