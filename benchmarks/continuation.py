"""Benchmark: the continuation method on the bent strip, two studies that the family
(``benchmarks/strip_family.py``) does not make.

1. Natural-parameter Newton in Delta against pseudo-arclength on a coarse strip mesh
   (B = 1e-7): natural stepping must stop at the loading fold, where the arclength
   branch turns.
2. The loading-fold strain at X = 0 at B = 1e-10 for h_min = l_r/5, /10, /20
   (l_r = B^(1/3); continuation stopped at the fold): how much refining the mesh at
   the skin moves it.

    python benchmarks/continuation.py [--quick] [--out DIR]

Writes ``continuation.json`` (both studies, each row with unknowns and wall time) and
``continuation.png`` (the fold strain against h_min). ``--quick``: the natural-vs-
arclength comparison only, into ``continuation_quick.json``. The six-B family, its
B -> 0 limits and Fig. 2 are recorded by ``benchmarks/strip_family.py``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from _record import RESULTS, Run, save_figure

from solver.scenes import strip


def natural_vs_arclength(B: float = 1e-7) -> dict:
    """On a coarse strip mesh: natural-parameter Newton in Delta (steps of 2e-3 from
    the released horseshoe) against the arclength fold. Natural continuation must
    stop at the loading fold (no convergence, or a jump to another branch)."""
    import numpy as np

    from solver.continuation import (
        ArclengthSettings,
        natural_parameter,
        pseudo_arclength,
    )

    mesh = strip.strip_mesh(B, h_min_factor=1.5, alpha=0.6, h_max=strip.W_DEFAULT / 2)
    prob = strip.StripProblem(mesh, B)
    w, d0, act, _ = strip.bend_into_horseshoe(prob)
    t0 = time.perf_counter()
    seen = {}

    def stop(p):
        if p.label == "fold":
            seen["fold"] = p.lam
            return "fold"
        return None

    arc = pseudo_arclength(
        prob,
        w,
        d0,
        ArclengthSettings(ds=0.05, ds_max=0.5, lam_min=0.1, tol=1e-9),
        active0=act,
        direction=-1.0,
        callback=stop,
    )
    t_arc = time.perf_counter() - t0
    fold = seen.get("fold")
    # start natural stepping close to the fold from the arclength branch
    pts = [p for p in arc.points if p.lam > (fold or 0) + 0.01]
    start = pts[-1]
    lams = np.arange(start.lam, (fold or 0.3) - 0.01, -2e-3)
    t0 = time.perf_counter()
    nat = natural_parameter(
        prob, start.z, lams, active0=start.active, max_jump=0.05, tol=1e-9
    )
    return {
        "B": B,
        "unknowns": prob.size,
        "arclength_fold_Delta": fold,
        "arclength_status": arc.status,
        "arclength_wall_s": t_arc,
        "natural_status": nat.status,
        "natural_message": nat.message,
        "natural_last_Delta": nat.points[-1].lam if nat.points else None,
        "natural_wall_s": time.perf_counter() - t0,
    }


def mesh_ladder(B: float = 1e-10, factors=(5.0, 10.0, 20.0)) -> dict:
    """Loading-fold strain at X = 0 for h_min = l_r/f, f in ``factors`` (continuation
    stopped at the fold): is the gap to Biot's 0.456 a mesh effect?"""
    from solver.continuation import ArclengthSettings, pseudo_arclength

    rows = []
    for f in factors:
        t0 = time.perf_counter()
        prob = strip.StripProblem(strip.strip_mesh(B, h_min_factor=f), B)
        w, d0, act, _ = strip.bend_into_horseshoe(prob)
        hit: dict = {}

        def cb(p, prob=prob, hit=hit):
            if p.label == "fold":
                m = prob.measures(p.z, p.lam, p.active)
                hit.update(Delta=p.lam, strain_X0=m["strain_x0"], h=m["h"])
                return "fold"
            return None

        pseudo_arclength(
            prob,
            w,
            d0,
            ArclengthSettings(ds=0.05, ds_max=1.0, lam_min=0.2, tol=1e-9, max_iter=15),
            active0=act,
            direction=-1.0,
            callback=cb,
        )
        rows.append(
            {
                "h_min_factor": f,
                "h_min": B ** (1 / 3) / f,
                "unknowns": prob.size,
                "wall_time_s": time.perf_counter() - t0,
                **hit,
            }
        )
        print(json.dumps(rows[-1], default=float), flush=True)
    return {"B": B, "rows": rows}


def chart(ladder: dict, path: Path) -> None:
    """Loading-fold strain at X = 0 against h_min (log axis), one point per mesh."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in ladder["rows"] if "strain_X0" in r]
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.semilogx([r["h_min"] for r in rows], [r["strain_X0"] for r in rows], "o-")
    for r in rows:
        ax.annotate(f"l_r/{r['h_min_factor']:g}", (r["h_min"], r["strain_X0"]),
                    fontsize=7, textcoords="offset points", xytext=(4, 4))  # fmt: skip
    ax.set_xlabel("h_min (slab thickness units)")
    ax.set_ylabel("strain at X = 0 at the loading fold")
    ax.set_title(f"strip, B = {ladder['B']:.0e}: mesh refinement at the skin")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="natural vs arclength only")
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    nat = natural_vs_arclength()
    print(json.dumps(nat, default=float), flush=True)
    record = {"benchmark": "continuation", "quick": args.quick,
              "natural_vs_arclength": nat}  # fmt: skip
    if not args.quick:
        record["mesh_ladder"] = mesh_ladder()
    name = "continuation_quick" if args.quick else "continuation"
    run.write_json(args.out / f"{name}.json", record)
    if not args.quick:
        chart(record["mesh_ladder"], args.out / f"{name}.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
