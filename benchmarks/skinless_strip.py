"""Benchmark: the skinless bent strip's loading fold (B = 0), its error budget, the
aspect-ratio family and the skin family converging to it (issue 24, part 3).

    python benchmarks/skinless_strip.py [--groups alpha aspect hmin kappa element
        B] [--max-wall-s S] [--redo] [--out DIR]

The scene of :mod:`solver.scenes.strip` with the skin switched off (``B = 0``: no
skin term, ``sulcus-lab solve strip --B 0``), on a mesh whose smallest element h_min
is given in L_s (``--h-min``; default 1e-5 L_s) instead of from l_r = B^(1/3), graded
toward X = (0, W) with slope alpha. Each cell is a continuation from Rivlin's bent
start to the located loading fold only (``stop_at_fold``), in its own process, and
records:

* the fold: Delta, Delta/W_s, the strain at X = 0, t_Delta there and the fold
  search's stop tolerance on it (a fold is recorded only when |t_Delta| is within
  it), the stability index on its two sides (0 -> 1: the lowest constrained
  eigenvalue through zero);
* the null vector's half-width ell*: the fold's tangent t_w (t_Delta ~ 0, so the
  Jacobian's null vector) restricted to the upper surface Gamma, |t_u|(X1), and ell*
  the X1 where it has fallen to half its peak (linear interpolation; the peak is at
  X1 = 0 for a mode at the mouth);
* the geometry there: the inner radius R_in = 1/|x''| of Gamma at X = 0 (its
  discrete curvature), and the decay of the compressive strain along Gamma over
  ell* (strain(ell*) / strain(0)).

Groups (run in this order; a study cut short keeps what finished):

* ``alpha``  W = 1/9, alpha 0.3, 0.15, 0.075: observed order and Richardson limit;
* ``aspect`` L_s/W_s = 6, 12, 18 on the same alpha ladder (9 from ``alpha``);
* ``hmin``   h_min 4e-5, 2.5e-6 at alpha 0.3 (with 1e-5 from ``alpha``);
* ``kappa``  augmentation 30, 100 at alpha 0.3 and 0.15;
* ``element`` p2b-p1dg (unaugmented) at alpha 0.15 and 0.075;
* ``B``      the skin family B = 1e-10, 1e-12, 1e-14, 1e-16 on the l_r/10 rule at
  alpha 0.3 and 0.15: the fold's shift from the skinless value and ell*/l_r.

The budget of the skinless fold strain (W = 1/9): the alpha Richardson error, the
kappa spread on the finest grading where it was measured, the h_min ladder's
change from the default 1e-5 to 2.5e-6, and the element difference on the finest
grading where both pairs ran (excluded, and reported, when it is more than 10
times the other terms: a spurious discrete instability of the unaugmented pair).
``--max-wall-s`` starts no new cell after that many seconds; a re-run skips
recorded cells (``--redo``: again those recorded by another commit).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

from solver.extrapolation import three_point_limit

ROOT = Path(__file__).resolve().parents[1]
BIOT = 1.0 - 0.5436890127
ALPHAS = (0.3, 0.15, 0.075)
ASPECTS = (6.0, 9.0, 12.0, 18.0)
H_MIN = 1e-5
H_LADDER = (4e-5, 1e-5, 2.5e-6)
KAPPAS = (10.0, 30.0, 100.0)
FAMILY_B = (1e-10, 1e-12, 1e-14, 1e-16)
GROUPS = ("alpha", "aspect", "hmin", "kappa", "element", "B")


def _cell(**kw) -> dict:
    c = {"B": 0.0, "aspect": 9.0, "alpha": 0.3, "kappa": 10.0,
         "element": "p2p1-aug", "h_min": H_MIN}  # fmt: skip
    c.update(kw)
    if c["B"] > 0:
        c["h_min"] = None  # the l_r/10 rule
    return c


def cells_of(group: str) -> list[dict]:
    if group == "alpha":
        return [_cell(alpha=a) for a in ALPHAS]
    if group == "aspect":
        # coarse gradings first: a study cut short has every ratio on them
        return [_cell(aspect=r, alpha=a) for a in ALPHAS for r in ASPECTS if r != 9.0]
    if group == "hmin":
        return [_cell(h_min=h) for h in H_LADDER if h != H_MIN]
    if group == "kappa":
        return [_cell(alpha=a, kappa=k) for a in (0.3, 0.15) for k in KAPPAS[1:]]
    if group == "element":
        return [_cell(alpha=a, kappa=0.0, element="p2b-p1dg") for a in (0.15, 0.075)]
    if group == "B":
        return [_cell(B=b, alpha=a) for a in (0.3, 0.15) for b in FAMILY_B]
    raise ValueError(group)


def key(c: dict) -> str:
    h = "l_r/10" if c["h_min"] is None else f"{c['h_min']:g}"
    return (f"B={c['B']:g} L/W={c['aspect']:g} alpha={c['alpha']:g} "
            f"kappa={c['kappa']:g} {c['element']} h_min={h}")  # fmt: skip


def _half_width(S, m) -> tuple[float | None, float]:
    """(X1 where m has fallen to half its peak beyond the peak, the peak's X1)."""
    import numpy as np

    o = np.argsort(S)
    S, m = np.asarray(S)[o], np.asarray(m)[o]
    i = int(np.argmax(m))
    half = 0.5 * m[i]
    for j in range(i + 1, S.size):
        if m[j] <= half:
            t = (m[j - 1] - half) / (m[j - 1] - m[j])
            return float(S[j - 1] + t * (S[j] - S[j - 1])), float(S[i])
    return None, float(S[i])


def run_cell(c: dict) -> dict:
    """One continuation to the located loading fold; its fold, null vector and
    geometry (see the module docstring)."""
    import numpy as np

    from solver.scenes import strip

    t0 = time.perf_counter()
    kw = {"W": 1.0 / c["aspect"], "alpha": c["alpha"], "kappa": c["kappa"],
          "element": c["element"]}  # fmt: skip
    if c["h_min"] is not None:
        kw["h_min"] = c["h_min"]
    br = strip.follow_strip(c["B"], stop_at_fold=True, keep_restart=True,
                           max_wall_s=3 * 3600.0, **kw)  # fmt: skip
    an = strip.analyse_branch(br)
    out = {**c, "unknowns": br.n_unknowns, "status": br.status,
           "message": br.message, "points": len(br.points)}  # fmt: skip
    folds = [e for e in br.events if e["kind"] == "fold"]
    if folds:
        e = folds[0]
        out.update(fold_located=e.get("located"), fold_detail=e.get("detail"),
                   t_Delta=e.get("t_Delta"), t_Delta_tol=e.get("t_Delta_tol"),
                   index_sides=e.get("index_sides"))  # fmt: skip
    lf = an["loading_fold"]
    if lf is not None:
        i = next(e["point_index"] for e in folds)
        prob = br.restart.params.problem()
        tw = np.asarray(br.restart.tangent_w[i], dtype=float)
        w = np.asarray(br.restart.w[i], dtype=float)
        tz = prob.full_z(tw)
        sk = prob.skin
        d1, d2 = sk.dofs_x1, sk.dofs_x2
        S = prob.upper_X1
        m = np.hypot(tz[d1], tz[d2])
        ell, peak = _half_width(S, m)
        x = sk.positions(prob.full_z(w))
        kap = sk.curvature_vector(prob.full_z(w))  # first row: X1 = 0
        # strain along Gamma: 1 - |dx/dS| from the first differences
        o = np.argsort(S)
        so, xo = S[o], x[o]
        stretch = np.hypot(*np.diff(xo, axis=0).T) / np.diff(so)
        mid = 0.5 * (so[1:] + so[:-1])
        strain = 1.0 - stretch
        s_at_ell = float(np.interp(ell, mid, strain)) if ell is not None else None
        W = 1.0 / c["aspect"]
        out.update(
            fold_Delta=lf["Delta"], fold_strain=lf["strain_X0"],
            Delta_over_W=lf["Delta"] / W, ell_star=ell, ell_peak_X1=peak,
            ell_star_over_W=None if ell is None else ell / W,
            ell_star_over_l_r=(None if ell is None or c["B"] == 0
                               else ell / c["B"] ** (1 / 3)),
            R_inner=float(1.0 / np.hypot(*kap[0])), R_inner_over_W=float(
                1.0 / np.hypot(*kap[0]) / W),
            surface_strain_0=float(strain[0]), surface_strain_at_ell=s_at_ell,
        )  # fmt: skip
    out["wall_s"] = time.perf_counter() - t0
    return out


def _richardson(v: list) -> dict:
    if len(v) != 3 or any(x is None for x in v):
        return {}
    try:
        lim, p = three_point_limit([1.0, 2.0, 4.0], v)
    except ValueError:
        err = abs(v[0] - v[1]) + abs(v[1] - v[2])
        note = "not converging monotonically: error = sum of changes"
        return {"order": None, "limit": v[2], "error": err, "note": note}
    return {"order": p, "limit": lim, "error": abs(lim - v[2])}


def _get(cells, what="fold_strain", **kw):
    base = _cell(**kw)
    for c in cells:
        if key(c) == key(base) and c.get(what) is not None:
            return c[what]
    return None


def analysis(cells: list[dict]) -> dict:
    """The skinless budget at W = 1/9, the aspect-ratio family, the skin family."""
    out: dict = {}
    s = [_get(cells, alpha=a) for a in ALPHAS]
    sk: dict = {"alpha_ladder": s, **{f"alpha_{k}": v for k, v in
                                      _richardson(s).items()}}  # fmt: skip
    for what in ("fold_Delta", "Delta_over_W", "ell_star", "ell_star_over_W",
                 "R_inner_over_W", "surface_strain_at_ell"):  # fmt: skip
        sk[f"{what}_ladder"] = [_get(cells, what, alpha=a) for a in ALPHAS]
    sk["W_over_ell_ladder"] = [None if v is None else 1.0 / v
                               for v in sk["ell_star_over_W_ladder"]]  # fmt: skip
    sk["index_sides"] = [_get(cells, "index_sides", alpha=a) for a in ALPHAS]
    hs = [_get(cells, h_min=h) for h in H_LADDER]
    sk["h_min_ladder"] = hs
    # the study's value is at H_MIN: its error is the change to the finer rung
    i = H_LADDER.index(H_MIN)
    finer = hs[i + 1] if i + 1 < len(hs) else None
    sk["h_min_error"] = (
        abs(finer - hs[i]) if finer is not None and hs[i] is not None else None
    )
    spreads = {}
    for a in (0.3, 0.15):
        ka = [_get(cells, alpha=a, kappa=k) for k in KAPPAS]
        if all(v is not None for v in ka):
            spreads[a] = max(ka) - min(ka)
    sk["kappa_ladders"] = [[_get(cells, alpha=a, kappa=k) for k in KAPPAS]
                           for a in (0.3, 0.15)]  # fmt: skip
    sk["kappa_spread_by_alpha"] = [spreads.get(a) for a in (0.3, 0.15)]
    sk["kappa_spread"] = spreads[min(spreads)] if spreads else None
    pairs = [(a, _get(cells, alpha=a, kappa=0.0, element="p2b-p1dg"),
              _get(cells, alpha=a)) for a in (0.15, 0.075)]  # fmt: skip
    pairs = [p for p in pairs if p[1] is not None and p[2] is not None]
    sk["p2b_p1dg_by_alpha"] = [
        _get(cells, alpha=a, kappa=0.0, element="p2b-p1dg") for a in (0.15, 0.075)
    ]
    if "alpha_limit" in sk:
        terms = [sk["alpha_error"], sk["kappa_spread"] or 0.0, sk["h_min_error"] or 0.0]
        ed = None
        if pairs:
            a, e, r = min(pairs)
            ed = e - r
        spurious = ed is not None and abs(ed) > 10 * max(terms)
        sk["element_difference"] = ed
        sk["element_spurious"] = bool(spurious)
        if ed is not None and not spurious:
            terms.append(abs(ed))
        # a term not measured (yet) is None, not 0: the budget is that of the
        # measured terms
        e_term = None if ed is None or spurious else abs(ed)
        kap, hmin = sk["kappa_spread"], sk["h_min_error"]
        sk["budget_terms"] = {"alpha": terms[0], "kappa": kap, "h_min": hmin,
                              "element": e_term}  # fmt: skip
        sk["budget_unmeasured"] = (
            ", ".join(k for k, v in sk["budget_terms"].items() if v is None) or "none"
        )
        sk["error_budget"] = math.sqrt(sum(t * t for t in terms))
        sk["difference_from_biot"] = sk["alpha_limit"] - BIOT
    out["skinless"] = sk
    fam = []
    for r in ASPECTS:
        v = [_get(cells, aspect=r, alpha=a) for a in ALPHAS]
        row = {"aspect": r, "alpha_ladder": v,
               **{f"alpha_{k}": x for k, x in _richardson(v).items()}}  # fmt: skip
        for what in ("Delta_over_W", "ell_star_over_W", "R_inner_over_W"):
            row[what] = [_get(cells, what, aspect=r, alpha=a) for a in ALPHAS]
        row["W_over_ell"] = [None if v is None else 1.0 / v
                             for v in row["ell_star_over_W"]]  # fmt: skip
        fam.append(row)
    out["aspect_family"] = fam
    bf = []
    for a in (0.3, 0.15):
        ref = _get(cells, alpha=a)
        for b in FAMILY_B:
            v = _get(cells, B=b, alpha=a)
            bf.append({"B": b, "alpha": a, "fold_strain": v,
                       "shift_from_skinless": None if v is None or ref is None
                       else v - ref,
                       "ell_star": _get(cells, "ell_star", B=b, alpha=a),
                       "ell_star_over_l_r": _get(cells, "ell_star_over_l_r", B=b,
                                                 alpha=a)})  # fmt: skip
    out["B_family"] = bf
    # the B -> 0 fit of the family, checked against the skinless value
    from solver.scenes.strip import extrapolate_B

    fits = []
    for a in (0.3, 0.15):
        rows = [r for r in bf if r["alpha"] == a and r["fold_strain"] is not None]
        ref = _get(cells, alpha=a)
        if len(rows) >= 2:
            ex = extrapolate_B([r["B"] for r in rows], [r["fold_strain"] for r in rows])
            ex["skinless"] = ref
            ex["fit_minus_skinless"] = (
                None if ex.get("limit") is None or ref is None else ex["limit"] - ref
            )
            ex["alpha"] = a
            fits.append(ex)
    out["B_fit_vs_skinless"] = fits
    out["biot_strain"] = BIOT
    return out


def _chart(record: dict, path: Path) -> None:
    """Fig. 2(b) with the skinless limit: the loading-fold strain against B (the
    family on l_r/10 at each alpha), the skinless value with its budget as a band,
    and Biot's strain."""
    import matplotlib
    from _record import save_figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    an = record["analysis"]
    sk = an["skinless"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    coarse = {r["B"]: r["fold_strain"] for r in an["B_family"] if r["alpha"] == 0.3}
    for a, mk in ((0.3, "o-"), (0.15, "s-")):
        rows = [r for r in an["B_family"] if r["alpha"] == a and r["fold_strain"]]
        if rows:
            # error bars on the finer grading: its change from the coarser one
            err = [abs(r["fold_strain"] - coarse[r["B"]]) if a == 0.15
                   and coarse.get(r["B"]) else 0.0 for r in rows]  # fmt: skip
            lab = f"skin family, alpha = {a:g} (h_min = l_r/10)"
            a1.errorbar([r["B"] for r in rows], [r["fold_strain"] for r in rows],
                        yerr=err, fmt=mk, capsize=3, label=lab)  # fmt: skip
            a1.set_xscale("log")
    if sk.get("alpha_limit") is not None:
        lim, err = sk["alpha_limit"], sk.get("error_budget") or 0.0
        a1.axhspan(lim - err, lim + err, color="C2", alpha=0.3)
        lab = f"skinless B = 0: {lim:.6f} ± {err:.1e} (alpha -> 0)"
        a1.axhline(lim, color="C2", label=lab)
    a1.axhline(BIOT, color="grey", ls="--", label=f"Biot {BIOT:.4f}")
    a1.set_xlabel("skin stiffness B (mu0 L_s^3)")
    a1.set_ylabel("strain at X = 0 at the loading fold")
    a1.legend(fontsize=7)
    for row in an["aspect_family"]:
        pts = [(a, v) for a, v in zip(ALPHAS, row["alpha_ladder"], strict=True) if v]
        if pts:
            a2.plot(*zip(*pts, strict=True), "o-", label=f"L_s/W_s = {row['aspect']:g}")
    a2.axhline(BIOT, color="grey", ls="--")
    a2.set_xlabel("far-field grading alpha")
    a2.set_ylabel("skinless fold strain")
    a2.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", nargs="+", choices=GROUPS, default=list(GROUPS))
    ap.add_argument("--max-wall-s", type=float, default=math.inf,
                    help="start no new cell after this many seconds")  # fmt: skip
    ap.add_argument("--redo", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--cell", help=argparse.SUPPRESS)
    ap.add_argument("--analyse-only", action="store_true")
    args = ap.parse_args(argv)
    if args.cell:
        print(json.dumps(run_cell(json.loads(args.cell)), default=float))
        return 0
    from _record import Run, load_average

    run = Run.start(__file__, argv)
    path = args.out / "skinless_strip.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    done = {key(c): c for c in old.get("cells", []) if c.get("status") != "error"}
    commands = old.get("commands", []) + [run.command]
    args.out.mkdir(parents=True, exist_ok=True)

    def write() -> dict:
        cells = list(done.values())
        rec = {"benchmark": "skinless_strip", "commands": commands, "cells": cells,
               "analysis": analysis(cells)}  # fmt: skip
        run.write_json(path, rec, indent=2)
        _chart(rec, args.out / "skinless_strip.png")
        return rec

    todo = [] if args.analyse_only else [c for g in args.groups for c in cells_of(g)]
    t0 = time.perf_counter()
    for c in todo:
        r = done.get(key(c))
        if r is not None and (not args.redo or r.get("git_commit") == run.commit):
            print("  recorded:", key(c), flush=True)
            continue
        if time.perf_counter() - t0 > args.max_wall_s:
            print(f"  --max-wall-s reached: not started: {key(c)}", flush=True)
            continue
        print("  running:", key(c), flush=True)
        p = subprocess.run([sys.executable, __file__, "--cell", json.dumps(c)],
                           capture_output=True, text=True)  # fmt: skip
        if p.returncode == 0:
            r = json.loads(p.stdout.strip().splitlines()[-1])
        else:
            r = {**c, "status": "error", "message": p.stderr[-1500:]}
        r.update(command=run.command, git_commit=run.commit,
                 load_average=load_average())  # fmt: skip
        done[key(c)] = r
        write()
        print(f"    {r.get('status')}: fold strain {r.get('fold_strain')} Delta/W "
              f"{r.get('Delta_over_W')} ell* {r.get('ell_star')} t_Delta "
              f"{r.get('t_Delta')} index {r.get('index_sides')} "
              f"({r.get('wall_s', 0):.0f} s, {r.get('unknowns')} unknowns)",
              flush=True)  # fmt: skip
    rec = write()
    print(json.dumps(rec["analysis"]["skinless"], default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
