"""Record: the Rayleigh wave at X = 0 of the bent strip against the exact speed of the
pre-strained half-space (the paper's claim that the surface wave speed vanishes at
X = 0 "just as the critical strain is achieved").

    python benchmarks/rayleigh.py [--diagram B=1e-11/branches.h5] [--B 1e-11]
                                  [--k-X 300 --k-X 1000] [--n-states 8] [--out DIR]

Exact part (:mod:`solver.rayleigh`): v_R(lam) = sqrt(lam^2 - s_*^2 / lam^2) of the
incompressible neo-Hookean half-space (Dowaikh & Ogden's secular equation), its value
at zero strain and the stretch where it vanishes. FE part
(:mod:`solver.scenes.strip_spectrum`): on states of the strip's smooth (top) branch up
to the loading fold, the surface-localized packet at X = 0 of reference wavenumber
k_X (a few values with k W >> 3 and k l_r << 1), its measured wavenumber and phase
speed against v_R(lam_x(0)); the lowest eigenvalue omega^2 (which the fold brings to
zero); the k -> 0 limit of the FE speed from the two wavenumbers (the skin adds
c B k^3 to v^2: bulk energy ~ mu k, skin ~ B k^4 per wavelength); the strain at which
that speed extrapolates to zero (a straight line in v^2 against the strain through the
last three states before the fold; its error adds the fit's and, as a systematic, the
rms strain shift that the FE's departure from the exact speed at those states implies)
against Biot's strain and the fold's.

Without ``--diagram`` the diagram is computed first with
``sulcus-lab solve strip --B B --out TMP`` (restart states kept: they are the states
analysed). Writes ``rayleigh.json`` and ``rayleigh.png``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _record import RESULTS, Run, save_figure

from solver import rayleigh
from solver.scenes.strip.analysis import fold_and_unloading
from solver.scenes.strip_spectrum import (
    state_spectrum,
    stretch_at_x0,
    strip_pencil,
    surface_packet,
)
from sulcus_lab.io.branches import read_branches, read_provenance


def exact_part() -> dict[str, Any]:
    """The exact speeds the FE part is compared with."""
    a, b, g = rayleigh.neohookean_moduli(1.0)
    return {
        "speed_zero_strain": rayleigh.neohookean_speed(1.0),
        "speed_zero_strain_dowaikh_ogden": float(
            np.sqrt(rayleigh.squared_speed(a, b, g))
        ),
        "eta_zero_strain": rayleigh.ETA_RAYLEIGH,
        "s_star": rayleigh.S_STAR,
        "stretch_zero_speed": rayleigh.LAMBDA_BIOT,
        "strain_zero_speed": 1.0 - rayleigh.LAMBDA_BIOT,
        "curve": [
            {"strain": float(e), "speed": rayleigh.neohookean_speed_from_strain(e)}
            for e in np.linspace(0.0, 0.47, 48)
        ],
    }


def pick_states(strain: np.ndarray, i_fold: int, n: int) -> list[int]:
    """n top-branch points: evenly in strain from 0.2 to the fold's, the last
    three at the fold's point and the two before it."""
    top = np.arange(i_fold + 1)
    s = strain[top]
    targets = np.linspace(max(0.2, s.min()), s[i_fold], max(n - 2, 2))
    picks = {int(top[np.argmin(np.abs(s - t))]) for t in targets}
    picks |= {i_fold, max(i_fold - 1, 0), max(i_fold - 2, 0)}
    return sorted(picks)


def zero_crossing(strain: np.ndarray, v2: np.ndarray) -> dict[str, float]:
    """Where a straight line v^2 = a + b strain through the points is zero, with the
    standard error from the fit's covariance (delta method)."""
    A = np.vstack([np.ones_like(strain), strain]).T
    coef, res, *_ = np.linalg.lstsq(A, v2, rcond=None)
    a, b = coef
    dof = max(len(strain) - 2, 1)
    s2 = float(np.sum((A @ coef - v2) ** 2) / dof)
    cov = s2 * np.linalg.inv(A.T @ A)
    x0 = -a / b
    g = np.array([-1.0 / b, a / b**2])
    return {"strain": float(x0), "stderr": float(np.sqrt(g @ cov @ g)),
            "n": len(strain),
            "slope": float(b)}  # fmt: skip


def analyse(path: Path, k_list: list[float], n_states: int, n_modes: int) -> dict:
    """The FE part on the diagram in ``path`` (a branches file with restart)."""
    br = read_branches(path)[0]
    rs = br.restart
    if rs is None:
        raise SystemExit(f"{path}: no restart states (solve without --no-restart)")
    iL, _, _ = fold_and_unloading(br)
    if iL is None:
        raise SystemExit(f"{path}: the branch has no loading fold")
    prob = rs.params.problem()
    l_r = br.B ** (1.0 / 3.0)
    strain = br.column("strain_x0")
    states = []
    for i in pick_states(strain, iL, n_states):
        t0 = time.perf_counter()
        w, act = rs.w[i], rs.active[i]
        lam = stretch_at_x0(prob, w)
        v_exact = rayleigh.neohookean_speed(lam)
        P = strip_pencil(prob, w, act)
        packets = []
        for k in k_list:
            pk = surface_packet(P, prob.mp, k, max(v_exact, 0.05), lam, n_modes=n_modes)
            packets.append({
                "k_asked": k, "k_X": pk.k_X, "k_X_zero": pk.k_X_zero,
                "k_l_r": pk.k_X / lam * l_r, "omega2": pk.omega2, "share": pk.share,
                "phase_speed": pk.phase_speed,
                "phase_speed_error": pk.phase_speed_error,
                "ratio_to_exact": pk.phase_speed / v_exact if v_exact > 0 else None,
                "band": list(pk.band),
            })  # fmt: skip
        # the skin stiffens short waves: v^2(k) = v^2(0) + c B k^3 (bulk energy ~ mu k
        # per wavelength, skin ~ B k^4); two wavenumbers give the k -> 0 limit
        v2_k0 = None
        if len(packets) >= 2:
            (p1, k1), (p2, k2) = [
                (p["phase_speed"] ** 2, p["k_X"]) for p in packets[:2]
            ]
            v2_k0 = (p1 * k2**3 - p2 * k1**3) / (k2**3 - k1**3)
        low = state_spectrum(prob, w, act, k=2)
        states.append({
            "point": i, "Delta": float(rs.delta[i]), "strain_x0": 1.0 - lam,
            "exact_speed": v_exact, "packets": packets, "speed2_k0": v2_k0,
            "ratio_k0_to_exact": None if v2_k0 is None or v_exact == 0
            else float(np.sign(v2_k0) * np.sqrt(abs(v2_k0)) / v_exact),
            "lowest_omega2": low.modes[0].omega2,
            "lowest_complete": low.complete, "wall_s": time.perf_counter() - t0,
        })  # fmt: skip
        print(f"point {i}: strain {1 - lam:.4f} exact {v_exact:.4f} FE "
              + " ".join(f"{p['phase_speed']:.4f}" for p in packets)
              + f" lowest omega2 {low.modes[0].omega2:.3g}", flush=True)  # fmt: skip
    fold = br.points[iL]
    out: dict[str, Any] = {
        "B": br.B, "l_r": l_r, "diagram": str(path),
        "diagram_command": read_provenance(path).get("command_line"),
        "n_unknowns": br.n_unknowns,
        "k_X": k_list, "n_modes": n_modes, "fold_point": iL,
        "fold_Delta": fold.delta, "fold_strain_x0": fold.strain_x0,
        "exact_speed_at_fold": rayleigh.neohookean_speed_from_strain(fold.strain_x0),
        "states": states,
    }  # fmt: skip
    # where the FE speed vanishes: a line in v^2 through the last three states before
    # the fold (excluding the fold point, whose dimple is the fold's own mode); v^2 is
    # curved in the strain (exact: lam^2 - s_*^2/lam^2), so the line is drawn where
    # the extrapolation is shortest (its curvature moves the zero by ~1e-4 there)
    zeros = []
    for j, k in enumerate(k_list):
        pts = [s for s in states if s["point"] < iL][-3:]
        e = np.array([s["strain_x0"] for s in pts])
        v2 = np.array([s["packets"][j]["phase_speed"] ** 2 for s in pts])
        zeros.append({"k_asked": k, **zero_crossing(e, v2)})
    out["fe_zero_speed"] = zeros
    pts = [s for s in states if s["point"] < iL and s["speed2_k0"] is not None][-3:]
    z0 = None
    if len(pts) >= 2:
        e = np.array([s["strain_x0"] for s in pts])
        v2 = np.array([s["speed2_k0"] for s in pts])
        z0 = zero_crossing(e, v2)
        # the packet does not sample the strain at X = 0 alone (it spreads along and
        # into the surface, where the strain is lower): its speed differs from the
        # exact one of the strain at X = 0 by a few per cent. Each fit state's
        # difference, as a shift in strain along the line (dv^2/de = slope), is what
        # that sampling can move the zero by: their rms is the zero's systematic error
        v2_exact = np.array([s["exact_speed"] ** 2 for s in pts])
        shifts = (v2 - v2_exact) / abs(z0["slope"])
        z0["systematic"] = float(np.sqrt(np.mean(shifts**2)))
        z0["total_error"] = float(np.hypot(z0["stderr"], z0["systematic"]))
    out["fe_zero_speed_k0"] = z0
    return out


def summary_of(exact: dict, fe: dict) -> dict[str, Any]:
    """Headline numbers for the claims ledger."""
    ratios = [p["ratio_to_exact"] for s in fe["states"] if s["point"] < fe["fold_point"]
              for p in s["packets"] if p["ratio_to_exact"] is not None]  # fmt: skip
    far = [p["ratio_to_exact"] for s in fe["states"] if s["strain_x0"] < 0.42
           for p in s["packets"] if p["ratio_to_exact"] is not None]  # fmt: skip
    z = fe["fe_zero_speed_k0"] or min(fe["fe_zero_speed"], key=lambda r: r["stderr"])
    biot = exact["strain_zero_speed"]
    k0 = [s["ratio_k0_to_exact"] for s in fe["states"] if s["point"] < fe["fold_point"]
          and s["ratio_k0_to_exact"] is not None]  # fmt: skip
    return {
        "speed_zero_strain": exact["speed_zero_strain"],
        "strain_zero_speed": biot,
        "B": fe["B"],
        "fold_strain_x0": fe["fold_strain_x0"],
        "exact_speed_at_fold": fe["exact_speed_at_fold"],
        "fe_ratio_median": float(np.median(ratios)),
        "fe_ratio_max_dev": float(np.max(np.abs(np.array(ratios) - 1.0))),
        "fe_ratio_far_max_dev": float(np.max(np.abs(np.array(far) - 1.0)))
        if far
        else None,
        "fe_zero_speed_strain": z["strain"],
        "fe_zero_speed_stderr": z["stderr"],
        "fe_zero_speed_systematic": z.get("systematic"),
        "fe_zero_speed_total_error": z.get("total_error", z["stderr"]),
        "fe_zero_speed_k": z.get("k_asked", 0.0),
        "fe_ratio_k0_median": float(np.median(k0)) if k0 else None,
        "fe_ratio_k0_max_dev": float(np.max(np.abs(np.array(k0) - 1.0)))
        if k0
        else None,
        "fe_zero_minus_biot": z["strain"] - biot,
        "fold_before_zero_speed": bool(fe["fold_strain_x0"] < z["strain"]),
        "fold_minus_biot": fe["fold_strain_x0"] - biot,
        "lowest_omega2_at_fold": fe["states"][-1]["lowest_omega2"],
        "lowest_omega2_first": fe["states"][0]["lowest_omega2"],
    }


def main(argv: list[str] | None = None) -> int:
    run = Run.start(__file__, argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--diagram",
        type=Path,
        default=None,
        help="branches.h5 with restart states (default: solve one)",
    )
    ap.add_argument("--B", type=float, default=1e-11)
    ap.add_argument(
        "--k-X",
        type=float,
        action="append",
        default=None,
        help="reference wavenumbers of the packets (1/L_s)",
    )
    ap.add_argument("--n-states", type=int, default=8)
    ap.add_argument("--n-modes", type=int, default=40)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)  # fmt: skip
    k_list = args.k_X or [300.0, 1000.0]
    exact = exact_part()
    solve_cmd = None
    with tempfile.TemporaryDirectory() as tmp:
        path = args.diagram
        if path is None:
            exe = Path(sys.executable).with_name("sulcus-lab")
            solve_cmd = [str(exe), "solve", "strip", "--B", repr(args.B),
                         "--no-progress", "--out", tmp]  # fmt: skip
            subprocess.run(solve_cmd, check=True)
            path = Path(tmp) / f"B={args.B:g}" / "branches.h5"
        fe = analyse(path, k_list, args.n_states, args.n_modes)
    record = {
        "benchmark": "rayleigh",
        "solve_command": None if solve_cmd is None else " ".join(solve_cmd[1:]),
        "exact": exact,
        "strip": fe,
        "summary": summary_of(exact, fe),
    }
    from sulcus_lab.figures.claims import rayleigh_figure

    args.out.mkdir(parents=True, exist_ok=True)
    save_figure(rayleigh_figure(record), args.out / "rayleigh.png", dpi=120)
    run.write_json(args.out / "rayleigh.json", record)
    print(f"wrote {args.out / 'rayleigh.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
