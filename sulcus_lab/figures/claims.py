"""Figures of the claims ledger (docs/claims.md): the Rayleigh wave at X = 0, the
middle branch's pendant against l_r, the shrinking sulcus on the bottom branch
(leaf module: matplotlib only here). Each takes the record its benchmark writes
(``benchmarks/rayleigh.py``, ``benchmarks/claims_computations.py``)."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


def rayleigh_figure(record: dict[str, Any]) -> Figure:
    """(left) phase speed at X = 0 against the local strain: the exact half-space
    speed, the FE packets of the strip, Biot's strain and the fold's; (right) the
    lowest omega^2 of the strip's smooth states against the strain."""
    ex, fe = record["exact"], record["strip"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    e = [c["strain"] for c in ex["curve"]]
    a.plot(e, [c["speed"] for c in ex["curve"]], "k-", label="exact, half-space")
    marks = ["o", "s", "^", "v"]
    for j, k in enumerate(fe["k_X"]):
        s = [st["strain_x0"] for st in fe["states"]]
        v = [st["packets"][j]["phase_speed"] for st in fe["states"]]
        dv = [st["packets"][j]["phase_speed_error"] for st in fe["states"]]
        a.errorbar(s, v, yerr=dv, fmt=marks[j % 4], ms=4, capsize=2,
                   label=f"FE strip, k_X = {k:g} / L_s")  # fmt: skip
    k0 = [(st["strain_x0"], st["speed2_k0"]) for st in fe["states"]
          if st.get("speed2_k0") is not None]  # fmt: skip
    if k0:
        a.plot([e for e, _ in k0], [np.sign(v) * np.sqrt(abs(v)) for _, v in k0],
               "D", mfc="none", ms=6, label="FE, k → 0 (skin removed)")  # fmt: skip
    z0 = fe.get("fe_zero_speed_k0")
    if z0:
        a.errorbar([z0["strain"]], [0.0], xerr=[z0["stderr"]], fmt="D", color="k")
    a.axvline(ex["strain_zero_speed"], color="C3", ls="--", label="Biot (v_R = 0)")
    a.axvline(fe["fold_strain_x0"], color="C2", ls=":", label="loading fold")
    for z in fe["fe_zero_speed"]:
        a.errorbar([z["strain"]], [0.0], xerr=[z["stderr"]], fmt="x", color="C4")
    a.set_xlabel("compressive strain 1 - λ_x at X = 0")
    a.set_ylabel("phase speed / sqrt(μ0/ρ)")
    a.set_title(f"Rayleigh wave at X = 0, B = {fe['B']:g}")
    a.legend(fontsize=7)
    a.set_ylim(bottom=-0.02)
    s = [st["strain_x0"] for st in fe["states"]]
    w2 = [st["lowest_omega2"] for st in fe["states"]]
    b.semilogy(s, np.maximum(np.abs(w2), 1e-12), "o-")
    b.axvline(fe["fold_strain_x0"], color="C2", ls=":")
    b.set_xlabel("compressive strain at X = 0")
    b.set_ylabel("|lowest ω²| of the smooth state")
    b.set_title("the fold: the lowest eigenvalue goes to zero")
    fig.tight_layout()
    return fig


def pendant_figure(record: dict[str, Any]) -> Figure:
    """Pendant half-width over l_r along the middle branch (fraction of the way
    from the loading fold to the T point), one curve per B; and the profiles."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for row in record["per_B"]:
        fr = [p["fraction"] for p in row["middle"]]
        hw = [p["half_width_over_l_r"] for p in row["middle"]]
        a.semilogy(fr, hw, "o-", ms=3, label=f"B = {row['B']:g}")
        prof = row.get("profile_mid")
        if prof:
            b.plot(np.asarray(prof["X1_over_l_r"]), np.asarray(prof["u2_over_depth"]),
                   label=f"B = {row['B']:g}")  # fmt: skip
    a.axhline(1.0, color="k", lw=0.5)
    a.set_xlabel("(Δ - Δ_fold) / (Δ_T - Δ_fold) along the middle branch")
    a.set_ylabel("pendant half-width / l_r")
    a.legend(fontsize=7)
    b.set_xlim(0, 40)
    b.set_xlabel("X1 / l_r")
    b.set_ylabel("dip / depth (middle-branch state at fraction 0.5)")
    fig.tight_layout()
    return fig


def shrink_figure(record: dict[str, Any]) -> Figure:
    """l(Delta) along the bottom branch (log-log against Delta_T - Delta) and the
    collapse of the rescaled sulcus profiles."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    br = record["bottom"]
    d = np.asarray(br["distance_to_T"])
    for key, mk in (("depth", "o"), ("contact_length", "s")):
        a.loglog(d, np.asarray(br[key]) / record["l_r"], mk, ms=3, label=key)
    near = record.get("law_near_T") or {}
    sel = (d > 0) & (np.asarray(br["Delta"]) >= record["Delta_fold"])
    sel &= d <= 0.25 * (record["Delta_T"] - record["Delta_fold"])
    if near and np.any(sel):
        x = np.geomspace(d[sel].min(), d[sel].max(), 20)
        for key, ls in (("depth", "k--"), ("contact_length", "k:")):
            f = near[key]
            a.loglog(x, f["prefactor"] * x ** f["exponent"] / record["l_r"], ls,
                     label=f"{key} ∝ (Δ_T - Δ)^{f['exponent']:.3f}")  # fmt: skip
    a.axhline(1.0, color="k", lw=0.5)
    a.set_xlabel("Δ_T - Δ")
    a.set_ylabel("sulcus size / l_r")
    a.set_title(f"bottom branch, B = {record['B']:g}")
    a.legend(fontsize=7)
    for p in record["collapse"]["profiles"]:
        b.plot(p["x1_over_l"], p["x2_over_l"], lw=1, label=f"Δ = {p['Delta']:.4f}")
    b.set_aspect("equal")
    b.set_xlabel("x1 / l")
    b.set_ylabel("(x2 - x_s2(X = 0)) / l")
    b.set_title("surface near X = 0 rescaled by l = contact length")
    b.legend(fontsize=6)
    fig.tight_layout()
    return fig
