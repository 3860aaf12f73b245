"""Benchmark: the zero-energy crease strain of the half-space scene, converged in
block size (block/L) and mesh, with its wall time.

Runs ``solver.scenes.halfspace.solve`` on a block ladder at one graded mesh and a
mesh ladder at one block, extrapolates the block ladder with its observed order, and
writes ``benchmarks/results/halfspace.json`` (every root with unknowns, Newton
iterations, wall time and time per Newton iteration; machine and versions) and
``benchmarks/results/halfspace.png`` (log–log error of the crease strain against
wall time, one point per resolution: block-ladder errors against the extrapolated
limit, mesh-ladder errors against the finest mesh).

Usage: ``python benchmarks/halfspace.py [--quick]`` from the repository root.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _record import RESULTS, Run, save_figure

from solver.extrapolation import three_point_limit
from solver.scenes.halfspace import QUICK, crease_root, solve

FULL = {
    "blocks": (8.0, 16.0, 32.0, 64.0),
    "h_tip": 0.05,
    "alpha": 0.3,
    "mesh_block": 64.0,
    "mesh_factors": (2.0, 0.6),
}


def _progress(done: int, total: int | None, message: str) -> None:
    print(f"[{done}/{total}] {message}", flush=True)


def _chart(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    v_inf = summary["block_extrapolated_strain"]
    rows = [r for r in summary["block_ladder"] if r["status"] == "converged"]
    t = [r["wall_s"] for r in rows]
    e = [abs(r["crease_strain"] - v_inf) for r in rows]
    ax.loglog(t, e, "o-", label="block ladder: |ε(N) − ε∞|")
    for r, ti, ei in zip(rows, t, e, strict=True):
        ax.annotate(f"N={r['block_over_L']:g}", (ti, ei), fontsize=8)
    mesh = summary["mesh_ladder"] + [
        r for r in summary["block_ladder"] if r["block_over_L"] == summary["mesh_block"]
    ]
    mesh = [r for r in mesh if r["status"] == "converged"]
    limit = summary.get("mesh_limit_at_mesh_block", float("nan"))
    if len(mesh) >= 2:
        finest = min(mesh, key=lambda r: r["h_tip_over_L"])
        ref = limit if np.isfinite(limit) else finest["crease_strain"]
        others = sorted(
            (r for r in mesh if np.isfinite(limit) or r is not finest),
            key=lambda r: r["h_tip_over_L"],
        )
        tm = [r["wall_s"] for r in others]
        em = [abs(r["crease_strain"] - ref) for r in others]
        what = "mesh limit" if np.isfinite(limit) else "finest mesh"
        ax.loglog(
            tm, em, "s--", label=f"mesh ladder at N={summary['mesh_block']:g} vs {what}"
        )
        for r, ti, ei in zip(others, tm, em, strict=True):
            ax.annotate(f"h={r['h_tip_over_L']:g}", (ti, ei), fontsize=8)
    ax.axhline(0.002, color="0.6", lw=0.8, ls=":", label="goal ±0.002")
    ax.set_xlabel("wall time per crease root (s)")
    ax.set_ylabel("error of the crease strain")
    ax.set_title(
        f"zero-energy crease strain {summary['crease_strain']:.4f} ± "
        f"{summary['crease_strain_error']:.4f}"
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def _crosscheck(block: float, cfg: dict, summary: dict) -> dict:
    """Mesh ladder at a second block: how much the mesh correction depends on N."""
    levels = [crease_root(block, cfg["h_tip"], cfg["alpha"])]
    for f in cfg["mesh_factors"]:
        print(f"[crosscheck] block/L = {block:g}, h_tip = {cfg['h_tip'] * f:g}")
        levels.append(crease_root(block, cfg["h_tip"] * f, cfg["alpha"] * f))
    levels.sort(key=lambda r: -r.h_tip)
    v = np.array([r.strain_c for r in levels])
    lim, q = three_point_limit(np.array([1.0 / r.h_tip for r in levels[-3:]]), v[-3:])
    ref = next(r for r in levels if r.h_tip == cfg["h_tip"])
    corr = lim - ref.strain_c
    dcorr = abs(corr - summary["mesh_correction"])
    return {
        "block_over_L": block,
        "levels": [
            {
                "h_tip_over_L": r.h_tip,
                "alpha": r.alpha,
                "unknowns": int(r.n_unknowns),
                "crease_strain": r.strain_c,
                "newton_iterations": int(r.newton_iterations),
                "wall_s": r.wall_s,
                "status": r.status,
            }
            for r in levels
        ],
        "mesh_limit": lim,
        "mesh_order": q,
        "mesh_correction": corr,
        "change_of_mesh_correction": dcorr,
        "crease_strain_error_with_crosscheck": summary["crease_strain_error"] + dcorr,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small ladder (~1 minute)")
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    ap.add_argument(
        "--crosscheck-block",
        type=float,
        default=None,
        help="also run the mesh ladder at this block: the change of the mesh "
        "correction between blocks is added to the error bar",
    )
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    cfg = QUICK if args.quick else FULL
    t0 = time.perf_counter()
    res = solve(**cfg, progress=_progress)
    summary = res.summary()
    summary["mesh_block"] = cfg["mesh_block"]
    if args.crosscheck_block is not None:
        summary["crosscheck"] = _crosscheck(args.crosscheck_block, cfg, summary)
    for r in summary["block_ladder"] + summary["mesh_ladder"]:
        r["s_per_newton_iteration"] = r["wall_s"] / max(r["newton_iterations"], 1)
    record = {
        "benchmark": "halfspace",
        "mode": "quick" if args.quick else "full",
        "config": {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()},
        "summary": summary,
        "total_wall_s": time.perf_counter() - t0,
        "repeats": 1,
        "note": (
            "one run per resolution (a crease root is tens of Newton solves; its "
            "wall time is itself a sum of many iterations); times on a shared "
            "2-core machine"
        ),
    }
    name = "halfspace_quick" if args.quick else "halfspace"
    run.write_json(args.out / f"{name}.json", record, indent=2)
    _chart(summary, args.out / f"{name}.png")
    print(
        f"crease strain {summary['crease_strain']:.5f} ± "
        f"{summary['crease_strain_error']:.5f} (block-extrapolated "
        f"{summary['block_extrapolated_strain']:.5f} ± "
        f"{summary['block_extrapolation_error']:.5f}, order "
        f"{summary['block_extrapolation_order']:.2f}; mesh correction "
        f"{summary['mesh_correction']:+.2e}, mesh error {summary['mesh_error']:.1e}, "
        f"order {summary['mesh_order']:.2f}); wall {record['total_wall_s']:.0f} s"
    )
    if "crosscheck" in summary:
        cc = summary["crosscheck"]
        print(
            f"crosscheck at N={cc['block_over_L']:g}: mesh correction "
            f"{cc['mesh_correction']:+.2e} (order {cc['mesh_order']:.2f}); change "
            f"{cc['change_of_mesh_correction']:.1e} -> error bar with crosscheck "
            f"{cc['crease_strain_error_with_crosscheck']:.5f}"
        )
    for r in summary["block_ladder"] + summary["mesh_ladder"]:
        print(
            f"  N={r['block_over_L']:>4g} h_tip={r['h_tip_over_L']:<6g} "
            f"alpha={r['alpha']:<5g} n={r['unknowns']:>6d} "
            f"strain={r['crease_strain']:.6f} its={r['newton_iterations']:>4d} "
            f"t={r['wall_s']:.1f}s gap={r['min_gap']:.1e} "
            f"mu_fold={r['min_fold_multiplier']:.1e} {r['status']}"
        )
    return 0 if np.isfinite(summary["crease_strain"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
