"""Record: the pendant on the strip's middle branch against l_r for every B, the
cavity it closes to at the T point, and the shrinking sulcus on the bottom branch
(claims 2, 8 and 10 of docs/claims.md).

    python benchmarks/claims_computations.py [--diagrams DIR] [--B 1e-7 ... ]
                                             [--out DIR]

``DIR`` holds ``B=<value>/branches.h5`` with restart states (``sulcus-lab solve strip
--B ... --out DIR``); without it the family is solved first into a temporary folder.

Shapes are those of the upper surface x(X1) (lengths in L_s, l_r = B^(1/3)); the
smooth state x_s at the same Delta is the linear interpolation in Delta between the
two top-branch states around it (the top branch is smooth in Delta; its points are
0.2 % of Delta apart or closer).

* Pendant (middle branch, loading fold -> T point): the dip u(X1) = x2_s - x2 of the
  surface below the smooth state at the same Delta; its depth u(0) and its
  half-width, the X1 where u falls to u(0)/2, both over l_r, at fractions of the way
  (Delta - Delta_fold) / (Delta_T - Delta_fold).
* Cavity at the T point: the same at the T point (the branch's largest Delta after
  the fold, where the pendant's surface first touches its mirror image).
* Shrinking sulcus (bottom branch, smallest B): the contact length L_c (largest X1 in
  self-contact) and the depth u(0) against Delta_T - Delta; the laws L_c, u(0) ~
  (Delta_T - Delta)^beta by least squares in log-log on the states with Delta in
  [Delta_fold, Delta_T) and both sizes above ``--fit-min-lr`` l_r, and on the quarter
  of that interval nearest Delta_T (the law near the T point); the collapse of
  v(Y) = (x(l Y) - x_s(l Y)) / l, l = L_c, between five states (rms spread of v over
  Y in [0, 2] against its rms); the ratio of the sizes at the loading fold's Delta and
  at the T point (the largest and smallest sulci of the branch), and the Delta where
  the sulcus is 6.5 times smaller than at the loading fold's Delta (the paper's scale
  factor between its insets b and c, whose Delta it does not give).

Writes ``claims_computations.json`` (and ``pendant.png``, ``shrinking_sulcus.png``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from _record import RESULTS, Run, save_figure

from solver.scenes.strip.analysis import fold_and_unloading
from sulcus_lab.io.branches import read_branches, read_provenance

FAMILY = (1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)
FRACTIONS = (0.03, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0)  # 0.03: just past the fold
PAPER_SCALE_FACTOR = 6.5  # the paper's relative scale of insets b and c (a target)


class Surfaces:
    """Upper-surface positions of every stored state of one diagram."""

    def __init__(self, path: Path):
        self.branch = br = read_branches(path)[0]
        if br.restart is None:
            raise SystemExit(f"{path}: no restart states (solve without --no-restart)")
        self.B = br.B
        self.l_r = br.B ** (1.0 / 3.0)
        self.rs = br.restart
        self.prob = self.rs.params.problem()
        mp = self.prob.mp
        d = mp.boundary_dofs("upper", 0)
        self.X1 = mp.node_X(d)[:, 0]
        self.delta = np.asarray(self.rs.delta, float)
        iL, iU, _ = fold_and_unloading(br)
        if iL is None or iU is None:
            raise SystemExit(f"{path}: no loading fold and T point on the branch")
        self.iL, self.iU = iL, iU
        self.n_self = br.column("n_active_self")

    def x(self, i: int) -> np.ndarray:
        """(k, 2) positions of the upper surface of point i, ordered by X1."""
        return self.prob.mp.positions(self.prob.full_z(self.rs.w[i]), "upper")

    def smooth_at(self, delta: float) -> np.ndarray:
        """The smooth (top-branch) surface at ``delta`` by linear interpolation."""
        top = np.arange(self.iL + 1)
        d = self.delta[top]
        o = np.argsort(d)
        d, top = d[o], top[o]
        if not d[0] <= delta <= d[-1]:
            raise ValueError(f"Delta {delta} outside the top branch [{d[0]}, {d[-1]}]")
        j = int(np.clip(np.searchsorted(d, delta), 1, d.size - 1))
        t = (delta - d[j - 1]) / (d[j] - d[j - 1]) if d[j] > d[j - 1] else 0.0
        return (1 - t) * self.x(int(top[j - 1])) + t * self.x(int(top[j]))

    def contact_length(self, i: int) -> float:
        """Largest reference X1 of an active self-contact row at point i (0: none)."""
        act = np.asarray(self.rs.active[i], bool)
        sel = act[self.prob.is_self]
        return float(self.prob.self_X1[sel].max()) if np.any(sel) else 0.0


def dip(S: Surfaces, i: int) -> dict[str, Any]:
    """Depth and half-width of the dip of point i below the smooth state."""
    xs = S.smooth_at(float(S.delta[i]))
    x = S.x(i)
    u = xs[:, 1] - x[:, 1]
    depth = float(u[0])
    below = np.flatnonzero(u < 0.5 * depth)
    if depth <= 0 or below.size == 0:
        hw = float("nan")
    else:
        j = int(below[0])
        hw = float(np.interp(0.5 * depth, [u[j], u[j - 1]], [S.X1[j], S.X1[j - 1]]))
    return {"depth": depth, "half_width": hw, "depth_over_l_r": depth / S.l_r,
            "half_width_over_l_r": hw / S.l_r, "u": u}  # fmt: skip


def pendant(S: Surfaces) -> dict[str, Any]:
    """The middle branch's dip at FRACTIONS of the way from the fold to the T point."""
    mid = np.arange(S.iL, S.iU + 1)
    dL, dT = S.delta[S.iL], S.delta[S.iU]
    frac = (S.delta[mid] - dL) / (dT - dL)
    rows, profile = [], None
    for f in FRACTIONS:
        i = int(mid[np.argmin(np.abs(frac - f))])
        r = dip(S, i)
        u = r.pop("u")
        rows.append({"fraction": f, "point": i, "Delta": float(S.delta[i]),
                     "fraction_actual": float((S.delta[i] - dL) / (dT - dL)),
                     "n_active_self": int(S.n_self[i]), **r})  # fmt: skip
        if f == 0.5 and r["depth"] > 0:
            keep = S.X1 <= 60 * S.l_r
            profile = {"X1_over_l_r": (S.X1[keep] / S.l_r).tolist(),
                       "u2_over_depth": (u[keep] / r["depth"]).tolist()}  # fmt: skip
    t = rows[-1]
    return {
        "B": S.B, "l_r": S.l_r, "Delta_fold": float(dL), "Delta_T": float(dT),
        "middle": rows, "profile_mid": profile,
        "cavity_depth_over_l_r": t["depth_over_l_r"],
        "cavity_half_width_over_l_r": t["half_width_over_l_r"],
        "fold_half_width_over_l_r": rows[0]["half_width_over_l_r"],
        "mid_half_width_over_l_r": rows[3]["half_width_over_l_r"],
    }  # fmt: skip


def _on(d: np.ndarray, y: np.ndarray, idx: np.ndarray, at: float) -> float:
    """y of the points ``idx`` interpolated (in Delta) at ``at``; nan outside."""
    dd, yy = d[idx], y[idx]
    o = np.argsort(dd)
    return float(np.interp(at, dd[o], yy[o], left=np.nan, right=np.nan))


def jumps_and_shape(S: Surfaces) -> dict[str, Any]:
    """The plate-force jumps and the S-curve's shape of one diagram.

    Loading: at the fold's Delta the state leaves the top branch for the bottom one:
    jump F_bottom(Delta_fold) - F_top(Delta_fold). Unloading: at Delta_T it leaves the
    bottom branch for the top one: jump F_top(Delta_T) - F_bottom(Delta_T) (h the
    same). Shape: at the middle Delta of the hysteresis, how far down the middle
    branch lies between the top and the bottom ones,
    g = (h_top - h_mid) / (h_top - h_bottom) (0: the unstable branch at the top)."""
    br = S.branch
    d = np.asarray(br.column("delta"), float)
    F = np.asarray(br.column("plate_force"), float)
    h = np.asarray(br.column("h"), float)
    top = np.arange(S.iL + 1)
    mid = np.arange(S.iL, S.iU + 1)
    bottom = np.arange(S.iU, d.size)
    dL, dT = float(d[S.iL]), float(d[S.iU])
    F_top_L, F_bot_L = float(F[S.iL]), _on(d, F, bottom, dL)
    F_top_T, F_bot_T = _on(d, F, top, dT), float(F[S.iU])
    h_top_T, h_bot_T = _on(d, h, top, dT), float(h[S.iU])
    dm = 0.5 * (dL + dT)
    ht, hm, hb = _on(d, h, top, dm), _on(d, h, mid, dm), _on(d, h, bottom, dm)
    return {
        "F_top_at_fold": F_top_L, "F_bottom_at_fold": F_bot_L,
        "jump_loading": F_bot_L - F_top_L,
        "jump_loading_relative": (F_bot_L - F_top_L) / F_top_L,
        "F_top_at_T": F_top_T, "F_bottom_at_T": F_bot_T,
        "jump_unloading": F_top_T - F_bot_T,
        "jump_unloading_relative": (F_top_T - F_bot_T) / F_top_T,
        "jump_ratio_unloading_to_loading": (F_top_T - F_bot_T) / (F_bot_L - F_top_L),
        "h_jump_unloading": h_top_T - h_bot_T,
        "h_jump_loading": _on(d, h, bottom, dL) - float(h[S.iL]),
        "middle_depth_fraction": (ht - hm) / (ht - hb),
    }  # fmt: skip


def loglog_fit(x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """y = c x^beta by least squares in log-log, with the slope's standard error."""
    A = np.vstack([np.ones_like(x), np.log(x)]).T
    coef, *_ = np.linalg.lstsq(A, np.log(y), rcond=None)
    r = np.log(y) - A @ coef
    dof = max(x.size - 2, 1)
    cov = float(r @ r) / dof * np.linalg.inv(A.T @ A)
    return {"exponent": float(coef[1]), "exponent_stderr": float(np.sqrt(cov[1, 1])),
            "prefactor": float(np.exp(coef[0])), "n": int(x.size),
            "rms_log_residual": float(np.sqrt(np.mean(r**2)))}  # fmt: skip


def shrinking(S: Surfaces, fit_min_lr: float) -> dict[str, Any]:
    """The bottom branch of the diagram ``S`` (module docstring)."""
    dT, dL = float(S.delta[S.iU]), float(S.delta[S.iL])
    bottom = [i for i in range(S.iU, S.rs.n_points) if S.n_self[i] > 0]
    rows = []
    for i in bottom:
        d = float(S.delta[i])
        Lc = S.contact_length(i)
        depth = dip(S, i)["depth"] if d >= dL else float("nan")
        rows.append((d, Lc, depth, i))
    rows.sort()
    d = np.array([r[0] for r in rows])
    Lc = np.array([r[1] for r in rows])
    depth = np.array([r[2] for r in rows])
    dist = dT - d
    # both sizes fitted on the same states: Delta in [Delta_fold, Delta_T) (where the
    # smooth state exists), sizes above fit_min_lr l_r; and again on the part nearest
    # the T point (the last quarter of the interval): the law near Delta_T
    base = (
        (dist > 0)
        & (d >= dL)
        & (Lc > fit_min_lr * S.l_r)
        & (depth > fit_min_lr * S.l_r)
    )
    near = base & (dist <= 0.25 * (dT - dL))

    def fits(sel: np.ndarray) -> dict[str, Any] | None:
        if np.count_nonzero(sel) < 3:
            return None
        return {"contact_length": loglog_fit(dist[sel], Lc[sel]),
                "depth": loglog_fit(dist[sel], depth[sel])}  # fmt: skip

    law_all, law_near = fits(base), fits(near)
    law = None if law_near is None else law_near["contact_length"]
    law_depth = None if law_near is None else law_near["depth"]
    # collapse: v(Y) = (x(l Y) - x_s(l Y)) / l on Y in [0, 2], l = L_c, for states
    # with Delta in the top branch's range and L_c > fit_min_lr l_r
    Y = np.linspace(0.0, 2.0, 81)
    cand = [r for r in rows if r[0] >= dL and r[1] > fit_min_lr * S.l_r]
    picks = (
        [cand[j] for j in np.unique(np.linspace(0, len(cand) - 1, 5).astype(int))]
        if cand
        else []
    )
    vs, profiles = [], []
    for dd, l, _, i in picks:
        x = S.x(i)
        xs = S.smooth_at(dd)
        v = (x - xs) / l
        v1 = np.interp(Y, S.X1 / l, v[:, 0])
        v2 = np.interp(Y, S.X1 / l, v[:, 1])
        vs.append(np.concatenate([v1, v2]))
        keep = S.X1 <= 2.0 * l
        profiles.append({"Delta": dd, "l": l, "point": i,
                         "x1_over_l": ((x[keep, 0]) / l).tolist(),
                         "x2_over_l": ((x[keep, 1] - xs[0, 1]) / l).tolist(),
                         })  # fmt: skip
    if len(vs) >= 2:
        V = np.array(vs)
        spread = float(np.sqrt(np.mean((V - V.mean(axis=0)) ** 2)))
        size = float(np.sqrt(np.mean(V.mean(axis=0) ** 2)))
        collapse = {"rms_spread": spread, "rms_size": size, "relative": spread / size}
    else:
        collapse = {"rms_spread": None, "rms_size": None, "relative": None}
    # sizes at the loading fold's Delta and at the T point
    at_L = float(np.interp(dL, d, Lc)) if d.min() <= dL <= d.max() else float("nan")
    j_T = int(np.argmax(d))
    at_T = float(Lc[j_T])
    target = at_L / PAPER_SCALE_FACTOR
    above = np.flatnonzero((Lc <= target) & (d >= dL))
    d_65 = float(d[above].min()) if above.size else None
    out = {
        "B": S.B, "l_r": S.l_r, "Delta_T": dT, "Delta_fold": dL,
        "bottom": {"Delta": d.tolist(), "distance_to_T": dist.tolist(),
                   "contact_length": Lc.tolist(), "depth": depth.tolist()},
        "law": law, "law_depth": law_depth, "fit_min_l_r": fit_min_lr,
        "law_whole_interval": law_all, "law_near_T": law_near,
        "collapse": {**collapse, "Y_max": 2.0, "l": "contact length",
                     "profiles": profiles},
        "size_at_fold_Delta_over_l_r": at_L / S.l_r,
        "size_at_T_over_l_r": at_T / S.l_r,
        "ratio_fold_to_T": at_L / at_T if at_T > 0 else None,
        "paper_scale_factor": PAPER_SCALE_FACTOR,
        "Delta_at_paper_scale_factor": d_65,
        "fraction_at_paper_scale_factor":
            None if d_65 is None else (d_65 - dL) / (dT - dL),
    }  # fmt: skip
    return out


def l_r_um(B: float) -> float:
    """l_r = B^(1/3) L_s in micrometres for the bundled sample's slab (L_s its
    [sample] length_mm, the length the mapping scales by)."""
    import tomllib

    import sulcus_lab

    toml = Path(sulcus_lab.__file__).parent / "data" / "sample-a" / "experiment.toml"
    length_mm = float(tomllib.loads(toml.read_text())["sample"]["length_mm"])
    return B ** (1.0 / 3.0) * length_mm * 1e3


def main(argv: list[str] | None = None) -> int:
    run = Run.start(__file__, argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--diagrams",
        type=Path,
        default=None,
        help="folder of B=<value>/branches.h5 with restart states",
    )
    ap.add_argument("--B", type=float, action="append", default=None)
    ap.add_argument(
        "--fit-min-lr",
        type=float,
        default=5.0,
        help="fit the bottom-branch law where the sulcus exceeds this many l_r",
    )
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)  # fmt: skip
    Bs = sorted(args.B or FAMILY, reverse=True)
    solve_cmd = None
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.diagrams
        if folder is None:
            exe = Path(sys.executable).with_name("sulcus-lab")
            solve_cmd = [str(exe), "solve", "strip",
                         *[a for b in Bs for a in ("--B", repr(b))],
                         "--no-progress", "--out", tmp]  # fmt: skip
            subprocess.run(solve_cmd, check=True)
            folder = Path(tmp)
        per_B, surfaces, diagram_commands = [], {}, {}
        for b in Bs:
            path = folder / f"B={b:g}" / "branches.h5"
            S = Surfaces(path)
            diagram_commands[b] = read_provenance(path).get("command_line")
            surfaces[b] = S
            per_B.append({**pendant(S), **jumps_and_shape(S)})
            print(f"B={b:g}: pendant half-width / l_r at fold "
                  f"{per_B[-1]['fold_half_width_over_l_r']:.2f}, mid "
                  f"{per_B[-1]['mid_half_width_over_l_r']:.2f}, cavity depth "
                  f"{per_B[-1]['cavity_depth_over_l_r']:.2f}", flush=True)  # fmt: skip
        shrink = shrinking(surfaces[min(Bs)], args.fit_min_lr)
    mids = np.array([r["mid_half_width_over_l_r"] for r in per_B])
    cav = np.array([r["cavity_depth_over_l_r"] for r in per_B])
    folds = np.array([r["fold_half_width_over_l_r"] for r in per_B])
    ratio_un = np.array([r["jump_ratio_unloading_to_loading"] for r in per_B])
    gfrac = np.array([r["middle_depth_fraction"] for r in per_B])
    rel_load = np.array([r["jump_loading_relative"] for r in per_B])
    law = shrink["law"] or {}
    law_d = shrink["law_depth"] or {}
    summary = {
        "B": Bs,
        "fold_half_width_over_l_r": folds.tolist(),
        "mid_half_width_over_l_r": mids.tolist(),
        "mid_half_width_min": float(mids.min()),
        "mid_half_width_max": float(mids.max()),
        "fold_half_width_min": float(folds.min()),
        "fold_half_width_max": float(folds.max()),
        "cavity_depth_over_l_r": cav.tolist(),
        "cavity_depth_min": float(cav.min()), "cavity_depth_max": float(cav.max()),
        "cavity_depth_last3_spread": float(np.ptp(cav[-3:])),
        "jump_loading_relative": rel_load.tolist(),
        "jump_loading_relative_smallest_B": float(rel_load[-1]),
        "jump_ratio_unloading_to_loading": ratio_un.tolist(),
        "jump_ratio_largest_B": float(ratio_un[0]),
        "jump_ratio_smallest_B": float(ratio_un[-1]),
        "middle_depth_fraction": gfrac.tolist(),
        "middle_depth_fraction_largest_B": float(gfrac[0]),
        "middle_depth_fraction_smallest_B": float(gfrac[-1]),
        "l_r_um_at_B_1e-11": l_r_um(1e-11),
        "shrink_B": shrink["B"],
        "shrink_exponent": law.get("exponent"),
        "shrink_exponent_stderr": law.get("exponent_stderr"),
        "shrink_fit_n": law.get("n"),
        "shrink_depth_exponent": law_d.get("exponent"),
        "shrink_depth_exponent_stderr": law_d.get("exponent_stderr"),
        "collapse_relative_spread": shrink["collapse"]["relative"],
        "ratio_fold_to_T": shrink["ratio_fold_to_T"],
        "size_at_T_over_l_r": shrink["size_at_T_over_l_r"],
        "size_at_fold_Delta_over_l_r": shrink["size_at_fold_Delta_over_l_r"],
        "Delta_at_paper_scale_factor": shrink["Delta_at_paper_scale_factor"],
        "fraction_at_paper_scale_factor": shrink["fraction_at_paper_scale_factor"],
    }  # fmt: skip
    record = {
        "benchmark": "claims_computations",
        "solve_command": None if solve_cmd is None else " ".join(solve_cmd[1:]),
        "diagrams": None if args.diagrams is None else str(args.diagrams),
        "diagram_commands": {f"{b:g}": diagram_commands.get(b) for b in Bs},
        "per_B": per_B,
        "shrinking": shrink,
        "summary": summary,
    }
    from sulcus_lab.figures.claims import pendant_figure, shrink_figure

    args.out.mkdir(parents=True, exist_ok=True)
    save_figure(pendant_figure(record), args.out / "pendant.png", dpi=120)
    save_figure(shrink_figure(shrink), args.out / "shrinking_sulcus.png", dpi=120)
    run.write_json(args.out / "claims_computations.json", record)
    print(f"wrote {args.out / 'claims_computations.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
