"""Benchmark: convergence of the loading-fold strain of the bent strip — a ladder in
the far-field grading alpha, in the augmentation kappa and in the element pair, at
several B; each cell a continuation to the loading fold only.

    python benchmarks/critical_strains.py [--quick] [--B 1e-10 --B 1e-12]
        [--cells alpha|kappa|element ...] [--jobs 2] [--redo] [--out DIR]

The mesh is graded toward X = (0, W): element size max(h_min, alpha r), h_min =
l_r/10 (l_r = B^(1/3)). The fold mode lives at 3-14 l_r (an independent review), where
the size is alpha r, so alpha — not h_min — sets its resolution. Cells:

* alpha ladder 0.3, 0.15, 0.075 (p2p1-aug, kappa = 10): observed order
  p = log2(|s(0.3) - s(0.15)| / |s(0.15) - s(0.075)|) and the Richardson limit
  s(0.075) + (s(0.075) - s(0.15)) / (2^p - 1), with the last difference as its error;
* kappa ladder 10, 30, 100 at alpha = 0.3, 0.15, 0.075: the augmentation is
  consistent only in the limit (J = 1 holds weakly on P2/P1), so its effect — the
  spread on the finest grading where it was measured — is part of the budget;
* h_min l_r/10, /20, /40 (the strain is read at X = 0, where the elements are h_min):
  the fold strains of the T-point cells below (alpha 0.3, kappa 10, ds_max 0.3),
  observed order and Richardson limit, the error in the budget;
* element p2b-p1dg (P2 + bubble / discontinuous P1, no augmentation) at alpha = 0.3
  and 0.15, compared with p2p1-aug on the finest grading where both ran: it enters
  the budget only if it folds near the others there (a fold more than 10 times the
  other budget terms away is a spurious discrete instability of that pair; it is
  reported as ``element_spurious``). Measured: at alpha = 0.3 it folds far too early
  at B = 1e-10 and 1e-12; at alpha = 0.15 next to p2p1-aug at B = 1e-10 but still far
  too early at 1e-12: the unaugmented pair needs a finer far field the smaller B.

The T point (``--cells tpoint``, at B = 1e-8 ... 1e-12): the S-curve followed through
the loading fold and up the self-contacting branch with every corner located one
contact node at a time, until Delta has fallen 0.01 below the largest Delta after the
turn; Delta_T is that largest Delta (the end of the bottom branch followed upward) and
eps_s(Delta_T) the smooth (top) branch's strain at X = 0 there (fixed-Delta Newton).
Ladders: ds_max 1, 0.3, 0.1, 0.03 at h_min = l_r/10 (the located corners make Delta_T
a property of the branch, not of the step), and contact-node density h_min = l_r/10,
/20, /40 at ds_max 0.3 (observed order and Richardson limit in h_min as for alpha);
the B -> 0 limits of the finest cells by ``strip.extrapolate_B`` (exponent estimated),
read a second way by the geometric (Aitken) limit of the last three decades; their
difference enters the total error as the extrapolation's model error.

Every cell is recorded as soon as it ends, with its wall time, unknowns, the command
and the code's commit. A re-run skips recorded cells (the study is hours long on 2
cores); ``--redo`` runs again the selected cells that another commit's code recorded.
``--jobs N`` runs N cells at once (each in its own process). ``--quick``: B = 1e-8,
alpha 0.3 and 0.15 only (a few minutes), to ``critical_strains_quick.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from solver.extrapolation import three_point_limit

ROOT = Path(__file__).resolve().parents[1]
BIOT = 1.0 - 0.5436890127
HALF_SPACE_EPS_C = 0.35247  # the project's half-space value (+- 0.0002)


KAPPA_ALPHAS = (0.3, 0.15, 0.075)  # the kappa ladder at each far-field grading
ELEMENT_ALPHAS = (0.3, 0.15)  # the unaugmented pair at these gradings
TPOINT_B = (1e-8, 1e-9, 1e-10, 1e-11, 1e-12)
TPOINT_DS = (1.0, 0.3, 0.1, 0.03)
TPOINT_H = (10.0, 20.0, 40.0)
TPOINT_MARGIN = 0.01


def tpoint_cells(B: float) -> list[dict]:
    base = {"B": B, "kind": "tpoint", "alpha": 0.3, "kappa": 10.0,
            "element": "p2p1-aug"}  # fmt: skip
    out = [{**base, "ds_max": d, "h_min_factor": 10.0} for d in TPOINT_DS]
    out += [{**base, "ds_max": 0.3, "h_min_factor": f} for f in TPOINT_H[1:]]
    return out


def cells_for(B: float, kinds: list[str], quick: bool) -> list[dict]:
    if kinds == ["tpoint"]:
        return tpoint_cells(B)
    out = []
    alphas = (0.3, 0.15) if quick else (0.3, 0.15, 0.075)
    if "alpha" in kinds:
        out += [{"B": B, "alpha": a, "kappa": 10.0, "element": "p2p1-aug"}
                for a in alphas]  # fmt: skip
    if "kappa" in kinds and not quick:
        # kappa = 10 is the alpha ladder's own cell
        out += [{"B": B, "alpha": a, "kappa": k, "element": "p2p1-aug"}
                for a in KAPPA_ALPHAS for k in (30.0, 100.0)]  # fmt: skip
    if "element" in kinds and not quick:
        out += [{"B": B, "alpha": a, "kappa": 0.0, "element": "p2b-p1dg"}
                for a in ELEMENT_ALPHAS]  # fmt: skip
    return out


def key(c: dict) -> str:
    k = f"B={c['B']:g} alpha={c['alpha']:g} kappa={c['kappa']:g} {c['element']}"
    if c.get("kind") == "tpoint":
        k += f" tpoint ds_max={c['ds_max']:g} h_min=l_r/{c['h_min_factor']:g}"
    return k


def run_tpoint_cell(c: dict) -> dict:
    """One continuation through the loading fold to just past the T point (the
    first step the scene's, or ds_max where that is smaller)."""
    from solver.scenes import strip
    from solver.scenes.strip import StripParams

    t0 = time.perf_counter()
    br = strip.follow_strip(
        c["B"], alpha=c["alpha"], kappa=c["kappa"], element=c["element"],
        ds=min(StripParams.ds, c["ds_max"]), ds_max=c["ds_max"],
        h_min_factor=c["h_min_factor"],
        stop_past_unloading=TPOINT_MARGIN, keep_restart=False,
        max_wall_s=4 * 3600.0, max_steps=5000,
    )  # fmt: skip
    an = strip.analyse_branch(br)
    u = an["unloading"] or {}
    corners = [e for e in br.events if e["kind"] == "corner"]
    return {
        **c,
        **fold_record(br),
        "unknowns": br.n_unknowns,
        "status": br.status,
        "message": br.message,
        "wall_s": time.perf_counter() - t0,
        "points": len(br.points),
        "corners": len(corners),
        "fold_Delta": (an["loading_fold"] or {}).get("Delta"),
        "fold_strain": (an["loading_fold"] or {}).get("strain_X0"),
        "Delta_T": u.get("Delta"),
        "T_kind": u.get("kind"),
        "first_reversal_Delta": u.get("first_reversal_Delta"),
        "n_reversals": u.get("n_reversals"),
        "strain_smooth_at_T": u.get("strain_X0_smooth"),
    }


def fold_record(br) -> dict:
    """The loading fold's search record: located or not (with the bracket and the
    reason), t_Delta at the fold and the search's stop tolerance on it, the
    stability index on its two sides; a fold not located gives no fold values
    (``strip.analyse_branch`` reports it as missing)."""
    folds = [e for e in br.events if e["kind"] == "fold"]
    if not folds:
        return {"fold_located": None}
    e = folds[0]
    return {
        "fold_located": e.get("located"),
        "fold_detail": e.get("detail"),
        "t_Delta": e.get("t_Delta"),
        "t_Delta_tol": e.get("t_Delta_tol"),
        "index_sides": e.get("index_sides"),
    }


def unverified_to_missing(c: dict) -> dict:
    """A cell recorded before the fold search checked its fold (no ``t_Delta``):
    its fold values are kept as ``*_unverified`` and count as missing (such a
    search could return a point that is not the fold, issue 24); its T point stays.
    A fold cell without them is run again."""
    if c.get("fold_strain") is None or "t_Delta" in c:
        return c
    out = dict(c)
    for k in ("fold_strain", "fold_Delta"):
        out[f"{k}_unverified"] = out.pop(k)
        out[k] = None
    return out


def _richardson(v: list) -> dict:
    """Observed order, limit and error of a ladder v(h), v(h/2), v(h/4)
    (:func:`solver.extrapolation.three_point_limit`); where the changes do not shrink
    monotonically, the finest value with the sum of the changes as its error."""
    if any(x is None for x in v):
        return {}
    try:
        lim, p = three_point_limit([1.0, 2.0, 4.0], v)
    except ValueError:
        note = "not converging monotonically: error = sum of changes"
        error = abs(v[0] - v[1]) + abs(v[1] - v[2])
        return {"order": None, "limit": v[2], "error": error, "note": note}
    return {"order": p, "limit": lim, "error": abs(lim - v[2])}


def tpoint_analysis(cells: list[dict]) -> dict:
    """Per B: the step-size spread of Delta_T and of eps_s(Delta_T), the h_min
    ladder's order and limit; over B: the limits B -> 0 (exponent estimated)."""
    from solver.scenes import strip

    def get(B, ds, f, what):
        for c in cells:
            if (
                c.get("kind") == "tpoint"
                and c["B"] == B
                and c["ds_max"] == ds
                and c["h_min_factor"] == f
                and c.get(what) is not None
            ):
                return c[what]  # fmt: skip
        return None

    per_B = []
    for B in sorted({c["B"] for c in cells if c.get("kind") == "tpoint"}, reverse=True):
        row: dict = {"B": B}
        for what in ("Delta_T", "strain_smooth_at_T"):
            ds_vals = [get(B, d, 10.0, what) for d in TPOINT_DS]
            known = [v for v in ds_vals if v is not None]
            h_vals = [get(B, 0.3, f, what) for f in TPOINT_H]
            row[what] = {
                "ds_ladder": ds_vals,
                "ds_spread": (max(known) - min(known)) if len(known) > 1 else None,
                "h_min_ladder": h_vals,
                **{f"h_min_{k}": v for k, v in _richardson(h_vals).items()},
            }
            h_known = [v for v in h_vals if v is not None]
            if "h_min_error" not in row[what] and len(h_known) >= 2:
                # two rungs: the last change stands for the error (no order known)
                row[what]["h_min_error"] = abs(h_known[-1] - h_known[-2])
            budget = [row[what]["ds_spread"] or 0.0, row[what].get("h_min_error", 0.0)]
            row[what]["error_budget"] = (
                math.sqrt(sum(b * b for b in budget))
                if len(known) > 1 or len(h_known) > 1
                else None  # no ladder measured at this B
            )
            row[what]["ladders_measured"] = {
                "ds_max": len(known),
                "h_min": len(h_known),
            }
            finest = next((v for v in h_vals[::-1] if v is not None), None)
            row[what]["best"] = row[what].get("h_min_limit", finest)
        per_B.append(row)
    out: dict = {"per_B": per_B}
    for what in ("Delta_T", "strain_smooth_at_T"):
        Bs = [r["B"] for r in per_B if r[what]["best"] is not None]
        vals = [r[what]["best"] for r in per_B if r[what]["best"] is not None]
        if len(Bs) >= 2:
            ex = strip.extrapolate_B(Bs, vals)
            worst = max((r[what]["error_budget"] or 0.0) for r in per_B)
            ex["discretization_budget"] = worst
            # a second reading of the same data: the geometric (Aitken) limit of
            # the last three decades, which assumes only a constant ratio of
            # successive changes there; the two readings' difference is the
            # extrapolation's model error
            order = sorted(zip(Bs, vals, strict=True), reverse=True)
            geo = None
            if len(order) >= 3:
                try:  # x = 1/l_r = B^(-1/3), geometric: Aitken's delta-squared
                    geo, _ = three_point_limit([b ** (-1 / 3) for b, _ in order[-3:]],
                                               [v for _, v in order[-3:]])  # fmt: skip
                except ValueError:
                    geo = None
            ex["geometric_last3"] = geo
            v_ord = [v for _, v in order]
            ex["change_ratios"] = [
                abs((v_ord[i + 1] - v_ord[i]) / (v_ord[i + 2] - v_ord[i + 1]))
                for i in range(len(v_ord) - 2)
                if v_ord[i + 2] != v_ord[i + 1]
            ]
            ex["model_spread"] = (
                abs(geo - ex["limit"]) if geo is not None and ex.get("limit") else 0.0
            )
            ex["total_error"] = math.sqrt(
                (ex.get("stderr") or 0.0) ** 2 + worst**2 + ex["model_spread"] ** 2
            )
            out[f"{what}_limit"] = ex
    out["half_space_strain"] = HALF_SPACE_EPS_C
    out["literature_strain"] = 0.354
    return out


def run_cell(c: dict) -> dict:
    """One continuation to the loading fold, in this process."""
    from solver.scenes import strip

    t0 = time.perf_counter()
    br = strip.follow_strip(
        c["B"], alpha=c["alpha"], kappa=c["kappa"], element=c["element"],
        stop_at_fold=True, keep_restart=False, max_wall_s=4 * 3600.0,
    )  # fmt: skip
    fold = strip.analyse_branch(br)["loading_fold"]
    return {
        **c,
        **fold_record(br),
        "unknowns": br.n_unknowns,
        "status": br.status,
        "message": br.message,
        "wall_s": time.perf_counter() - t0,
        "points": len(br.points),
        "fold_Delta": None if fold is None else fold["Delta"],
        "fold_strain": None if fold is None else fold["strain_X0"],
    }


def ladder_analysis(cells: list[dict], B: float) -> dict:
    """Observed order, Richardson limit and error budget of the alpha ladder; the
    kappa and element spreads at alpha = 0.3."""

    def get(alpha, kappa=10.0, element="p2p1-aug"):
        for c in cells:
            if (
                c.get("kind") != "tpoint"
                and c["B"] == B
                and c["alpha"] == alpha
                and c["kappa"] == kappa
                and c["element"] == element
                and c.get("fold_strain") is not None
            ):
                return c["fold_strain"]  # fmt: skip
        return None

    s = [get(a) for a in (0.3, 0.15, 0.075)]
    out: dict = {"B": B, "alpha_ladder": s}
    rich = _richardson(s)
    if rich:
        out.update(order=rich["order"], limit=rich["limit"], mesh_error=rich["error"])
        if "note" in rich:
            out["note"] = "non-monotone alpha ladder: error = sum of changes"
    ks = [get(0.3, k) for k in (10.0, 30.0, 100.0)]
    out["kappa_ladder"] = ks
    spreads = {}
    for a in KAPPA_ALPHAS:
        ka = [get(a, k) for k in (10.0, 30.0, 100.0)]
        if all(v is not None for v in ka):
            spreads[a] = max(ka) - min(ka)
    out["kappa_spread_by_alpha"] = [spreads.get(a) for a in KAPPA_ALPHAS]
    if spreads:
        # the augmentation's effect vanishes with the mesh (J = 1 weakly on P2/P1):
        # its budget term is the spread on the finest grading where it was measured
        a_fine = min(spreads)
        out["kappa_spread"] = spreads[a_fine]
        out["kappa_spread_alpha"] = a_fine
    es = [get(a, 0.0, "p2b-p1dg") for a in ELEMENT_ALPHAS]
    out["p2b_p1dg_by_alpha"] = es
    out["p2b_p1dg"] = es[0]
    # the element pair's difference on the finest grading where both were computed
    # (p2p1-aug at kappa = 10 from the alpha ladder)
    pairs = [(a, e, get(a)) for a, e in zip(ELEMENT_ALPHAS, es, strict=True)
             if e is not None and get(a) is not None]  # fmt: skip
    if pairs:
        a_e, e, ref = min(pairs)
        out["element_difference"] = e - ref
        out["element_alpha"] = a_e
    # the near field: the strain is read at X = 0, where the mesh is h_min; the
    # T-point cells (alpha 0.3, kappa 10, ds_max 0.3) give its h_min ladder
    hs = [
        next((c["fold_strain"] for c in cells if c.get("kind") == "tpoint"
              and c["B"] == B and c["ds_max"] == 0.3 and c["h_min_factor"] == f
              and c.get("fold_strain") is not None), None)
        for f in TPOINT_H
    ]  # fmt: skip
    out["h_min_ladder"] = hs
    rich = _richardson(hs)
    h_known = [v for v in hs if v is not None]
    if rich:
        out["h_min_order"], out["h_min_error"] = rich["order"], rich["error"]
    elif len(h_known) >= 2:
        out["h_min_error"] = abs(h_known[-1] - h_known[-2])
    if "limit" in out:
        # the budget: far-field (alpha) and near-field (h_min) discretization and
        # the augmentation's effect; the unaugmented element enters only if its
        # fold is the same branch point (a fold far away is a spurious discrete
        # instability of the pair, not an error bar: reported, excluded)
        budget = [out["mesh_error"], out.get("kappa_spread", 0.0),
                  out.get("h_min_error", 0.0)]  # fmt: skip
        ed = out.get("element_difference")
        spurious = ed is not None and abs(ed) > 10 * max(budget)
        out["element_spurious"] = bool(spurious)
        if ed is not None and not spurious:
            budget.append(abs(ed))
        out["error_budget"] = math.sqrt(sum(b * b for b in budget))
        out["difference_from_biot"] = out["limit"] - BIOT
        out["biot_within_budget"] = (
            abs(out["difference_from_biot"]) <= 2 * out["error_budget"]
        )
    return out


def _chart(record: dict, path: Path) -> None:
    import matplotlib
    from _record import save_figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for an in record["analysis"]:
        B = an["B"]
        rows = [c for c in record["cells"] if c["B"] == B and c["kappa"] == 10.0
                and c["element"] == "p2p1-aug" and c.get("fold_strain")
                and c.get("kind") != "tpoint"]  # fmt: skip
        rows.sort(key=lambda c: -c["alpha"])
        a1.plot([c["alpha"] for c in rows], [c["fold_strain"] for c in rows], "o-",
                label=f"B = {B:g}")  # fmt: skip
        if an.get("limit") is not None:
            a1.errorbar([0.0], [an["limit"]], yerr=[an.get("error_budget", 0)],
                        fmt="s", capsize=3)  # fmt: skip
        a2.loglog([c["wall_s"] for c in rows],
                  [max(abs(c["fold_strain"] - rows[-1]["fold_strain"]), 1e-8)
                   for c in rows], "o-", label=f"B = {B:g}")  # fmt: skip
    a1.axhline(BIOT, color="grey", ls="--", label="Biot 0.4563")
    a1.set_xlabel("far-field grading alpha (element size / r)")
    a1.set_ylabel("strain at X = 0 at the loading fold")
    a1.legend(fontsize=8)
    a2.set_xlabel("wall time to the fold (s)")
    a2.set_ylabel("|change from the finest alpha| (floored 1e-8)")
    a2.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--B", type=float, action="append")
    ap.add_argument(
        "--cells", action="append", choices=("alpha", "kappa", "element", "tpoint")
    )
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--jobs", type=int, default=1, help="cells run at once")
    ap.add_argument("--redo", action="store_true",
                    help="run the selected cells again unless recorded by this "
                    "commit's code")  # fmt: skip
    ap.add_argument("--cell", help=argparse.SUPPRESS)
    ap.add_argument(
        "--analyse-only",
        action="store_true",
        help="rewrite the record's analysis from the recorded cells, run none",
    )
    args = ap.parse_args(argv)
    if args.cell:
        c = json.loads(args.cell)
        run = run_tpoint_cell if c.get("kind") == "tpoint" else run_cell
        print(json.dumps(run(c), default=float))
        return 0
    # (imported here: the analysis functions above load without benchmarks/ on
    # sys.path, e.g. in tests)
    from _record import Run, load_average

    run = Run.start(__file__, argv)
    kinds = args.cells or ["alpha", "kappa", "element"]
    if "tpoint" in kinds and len(kinds) > 1:
        ap.error("--cells tpoint runs alone (its B default differs)")
    default_B = TPOINT_B if kinds == ["tpoint"] else [1e-10, 1e-12]
    Bs = args.B or ([1e-8] if args.quick else list(default_B))
    name = "critical_strains_quick" if args.quick else "critical_strains"
    path = args.out / f"{name}.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    done = {
        key(c): unverified_to_missing(c)
        for c in old.get("cells", [])
        if c.get("Delta_T" if c.get("kind") == "tpoint" else "fold_strain")
        or c.get("fold_strain_unverified")
    }
    commands = old.get("commands", [])
    commands.append(run.command)
    args.out.mkdir(parents=True, exist_ok=True)
    lock = threading.Lock()

    def write():
        cells = list(done.values())
        record = {
            "benchmark": "critical_strains",
            "commands": commands,
            "cells": cells,
            "analysis": [
                ladder_analysis(cells, B)
                for B in sorted(
                    {c["B"] for c in cells if c.get("kind") != "tpoint"}, reverse=True
                )
            ],  # fmt: skip
            "tpoint": tpoint_analysis(cells),
            "biot_strain": BIOT,
        }
        run.write_json(path, record, indent=2)
        _chart(record, args.out / f"{name}.png")
        return record

    todo = [c for B in Bs for c in cells_for(B, kinds, args.quick)]
    if kinds == ["tpoint"]:
        # rung by rung over all B (Delta_T(B) first, then the density ladder, then
        # the step ladder), so a study cut short still has every B on its rungs
        rungs = [(0.3, 10.0), (0.3, 20.0), (0.3, 40.0), (1.0, 10.0), (0.1, 10.0),
                 (0.03, 10.0)]  # fmt: skip
        todo.sort(key=lambda c: rungs.index((c["ds_max"], c["h_min_factor"])))
    if args.analyse_only:
        todo = []

    def recorded(c: dict) -> bool:
        r = done.get(key(c))
        return (
            r is not None
            and "t_Delta" in r  # its fold checked (unverified_to_missing)
            and (not args.redo or r.get("git_commit") == run.commit)
        )

    for c in [c for c in todo if recorded(c)]:
        print("  recorded:", key(c), flush=True)
    todo = [c for c in todo if not recorded(c)]

    def one(c: dict) -> None:
        print("  running:", key(c), flush=True)
        p = subprocess.run([sys.executable, __file__, "--cell", json.dumps(c)],
                           capture_output=True, text=True)  # fmt: skip
        if p.returncode == 0:
            r = json.loads(p.stdout.strip().splitlines()[-1])
        else:
            r = {**c, "status": "error", "message": p.stderr[-1500:]}
        r.update(command=run.command, git_commit=run.commit,
                 load_average=load_average(), jobs=args.jobs)  # fmt: skip
        with lock:
            done[key(c)] = r
            write()
        print(f"    {key(c)} {r.get('status')}: fold strain {r.get('fold_strain')} "
              f"Delta {r.get('fold_Delta')} Delta_T {r.get('Delta_T')} "
              f"({r.get('wall_s', 0):.0f} s, {r.get('unknowns')} unknowns)",
              flush=True)  # fmt: skip

    with ThreadPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
        list(pool.map(one, todo))
    rec = write()
    for an in rec["analysis"]:
        print(json.dumps(an, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
