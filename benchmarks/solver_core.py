"""Speed against accuracy of the solver core (CORE engineer's benchmark).

1. Biot block, element comparison: for each element pair and refinement nx, the first
   zero of the constrained Hessian (critical stretch), its error against
   lam_B = 0.5436890127, the mode number of the critical mode (1 = Biot mode, large
   = mesh-scale spurious mode), unknowns and wall time of the whole scene solve.
2. Rivlin pure bending: moment, shape and pressure errors and observed orders.
3. Newton iteration cost on the strip's graded mesh (grading toward X = (0, W) with
   h_min = l_r / 10, l_r = B^(1/3)): assembly (gradient + Hessian) and sparse LU of the
   Dirichlet-reduced KKT matrix, separately, medians of repeats.

Writes benchmarks/results/solver_core.json and solver_core.png (log-log Biot error vs
wall time, one point per refinement; and time per Newton iteration vs unknowns).

Run: python benchmarks/solver_core.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as sla
from _record import RESULTS, Run, save_figure

from solver import rivlin
from solver.mesh import graded_rect
from solver.mixed import MixedProblem
from solver.scenes import biot


def biot_ladder(quick: bool) -> list[dict]:
    """(element, kappa, nx, top_refinement) ladder; top_refinement = 1 gives square
    top elements (a robustness check: spurious modes depend on the aspect ratio)."""
    configs = [
        ("p2p1", 10.0),
        ("p2p1-aug", 1.0),
        ("p2p1-aug", 10.0),
        ("p2p1-aug", 100.0),
        ("p2b-p1dg", 10.0),
        ("p2b-p1dg-aug", 10.0),
    ]
    runs = [(e, k, nx, 4) for e, k in configs for nx in (2, 4, 8)]
    if not quick:
        runs += [(e, 10.0, 16, 4) for e in ("p2p1-aug", "p2b-p1dg")]
        runs += [(e, 10.0, 8, 1) for e in ("p2p1-aug", "p2b-p1dg", "p2b-p1dg-aug")]
    rows = []
    for element, kappa, nx, top in runs:
        r = biot.solve(element=element, kappa=kappa, nx=nx, top_refinement=top)
        row = r.summary() | {"top_refinement": top}
        rows.append(row)
        print(
            f"{element:13s} kappa={row['kappa']:6.1f} nx={nx:3d} top={top} "
            f"n={row['unknowns']:6d} lam_c={row['critical_stretch']:.7f} "
            f"err={row['error']:+.2e} m={row['mode_number']:3d} "
            f"t={row['wall_time_s']:.1f}s",
            flush=True,
        )
    return rows


def newton_cost(quick: bool, repeats: int = 5) -> list[dict]:
    """Assembly and factorization per Newton iteration on strip meshes."""
    W = 1.0 / 9.0
    B = 1e-12
    l_r = B ** (1.0 / 3.0)
    alphas = [0.6, 0.3] if quick else [1.2, 0.6, 0.3, 0.15]
    rows = []
    for alpha in alphas:
        mesh = graded_rect(
            0.5, W, focus=(0.0, W), h_min=l_r / 10, alpha=alpha, h_max=W / 3
        )
        P = MixedProblem(mesh, "p2p1-aug", kappa=10.0)
        z = P.homogeneous(0.8)
        fixed = np.unique(
            np.concatenate(
                [P.boundary_dofs("symmetry", 0), P.boundary_dofs("outer", 1)[:1]]
            )
        )
        free = np.setdiff1d(np.arange(P.n), fixed)
        t_asm, t_lu = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            g = P.gradient(z)
            H = P.hessian(z)
            t1 = time.perf_counter()
            Hf = H[free][:, free].tocsc()
            lu = sla.splu(Hf)
            lu.solve(-g[free])
            t2 = time.perf_counter()
            t_asm.append(t1 - t0)
            t_lu.append(t2 - t1)
        row = {
            "alpha": alpha,
            "h_min": l_r / 10,
            "n_elements": int(mesh.t.shape[1]),
            "unknowns": int(P.n),
            "assembly_s": float(np.median(t_asm)),
            "factorization_s": float(np.median(t_lu)),
        }
        rows.append(row)
        print(
            f"strip mesh alpha={alpha}: n={P.n} elements={mesh.t.shape[1]} "
            f"assembly={row['assembly_s'] * 1e3:.1f} ms "
            f"factor+solve={row['factorization_s'] * 1e3:.1f} ms",
            flush=True,
        )
    return rows


def rivlin_ladder(quick: bool) -> list[dict]:
    """Pure bending (alpha = 0.6, a = 1, half length 1): moment and shape errors."""
    ns = [2, 4, 8] if quick else [2, 4, 8, 16]
    rows = []
    for element in ("p2p1-aug", "p2b-p1dg-aug"):
        for n in ns:
            t0 = time.perf_counter()
            r = rivlin.solve(n=n, element=element)
            wall = time.perf_counter() - t0
            row = {
                "element": element,
                "n": n,
                "h": r.h,
                "unknowns": int(r.n_unknowns),
                "status": r.status,
                "moment": r.moment,
                "moment_exact": r.moment_exact,
                "moment_error": r.moment_error,
                "shape_error_max": r.shape_error,
                "shape_error_l2": r.shape_error_l2,
                "pressure_error_l2": r.pressure_error_l2,
                "newton_iterations": r.iterations,
                "wall_time_s": wall,
            }
            rows.append(row)
            print(
                f"rivlin {element:13s} n={n:3d} unknowns={row['unknowns']:6d} "
                f"dM={r.moment_error:+.2e} shape={r.shape_error:.2e} "
                f"L2={r.shape_error_l2:.2e} p={r.pressure_error_l2:.2e} "
                f"t={wall:.2f}s {r.status}",
                flush=True,
            )
    for element in ("p2p1-aug", "p2b-p1dg-aug"):
        rs = [r for r in rows if r["element"] == element]
        h = np.log([r["h"] for r in rs])
        for key in ("moment_error", "shape_error_l2", "pressure_error_l2"):
            rate = np.polyfit(h, np.log(np.abs([r[key] for r in rs])), 1)[0]
            print(f"rivlin {element} observed order of {key}: {rate:.2f}")
    return rows


def skfem_comparison(repeats: int = 3) -> dict:
    """The u-u Hessian block assembled by a scikit-fem BilinearForm (same pointwise
    tangent) against MixedProblem.hessian (full KKT Hessian), on the alpha = 0.6 strip
    mesh; both medians of ``repeats``."""
    import skfem
    from skfem.helpers import grad

    from solver import neohookean as nh

    W = 1.0 / 9.0
    mesh = graded_rect(0.5, W, focus=(0.0, W), h_min=1e-5, alpha=0.6, h_max=W / 3)
    P = MixedProblem(mesh, "p2p1-aug", kappa=10.0)
    lam = 0.8
    vb = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTriP2()), intorder=4)
    pb = skfem.Basis(mesh, skfem.ElementTriP1(), intorder=4)
    uh = vb.interpolate(
        vb.project(lambda x: np.array([(lam - 1) * x[0], (1 / lam - 1) * x[1]]))
    )
    ph = pb.interpolate(np.full(pb.N, 1 / lam**2))

    @skfem.BilinearForm
    def hess(du, v, w):
        F = np.eye(2)[:, :, None, None] + grad(w["u"])
        Fq = np.moveaxis(F, (0, 1), (-2, -1))
        A, _ = nh.second_derivatives(Fq, w["p"], 10.0)
        A = A.reshape(Fq.shape[:-2] + (2, 2, 2, 2))
        return np.einsum("...ijkl,ij...,kl...->...", A, grad(v), grad(du))

    t_sk, t_own = [], []
    z = P.homogeneous(lam)
    for _ in range(repeats):
        t0 = time.perf_counter()
        K = hess.assemble(vb, u=uh, p=ph)
        t1 = time.perf_counter()
        H = P.hessian(z)
        t2 = time.perf_counter()
        t_sk.append(t1 - t0)
        t_own.append(t2 - t1)
    Kuu = H[: P.n_u][:, : P.n_u]
    row = {
        "unknowns": int(P.n),
        "skfem_uu_block_s": float(np.median(t_sk)),
        "own_full_hessian_s": float(np.median(t_own)),
        "abs_sum_relative_difference": float(
            abs(abs(K).sum() - abs(Kuu).sum()) / abs(Kuu).sum()
        ),
    }
    print(
        f"skfem BilinearForm u-u block {row['skfem_uu_block_s']:.3f} s, own full "
        f"Hessian {row['own_full_hessian_s']:.3f} s",
        flush=True,
    )
    return row


def chart(
    biot_rows: list[dict], newton_rows: list[dict], rivlin_rows: list[dict], path: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(16, 4.5))
    ladder = [r for r in biot_rows if r["top_refinement"] == 4]
    keys = sorted({(r["element"], r["kappa"]) for r in ladder})
    for element, kappa in keys:
        rs = [r for r in ladder if r["element"] == element and r["kappa"] == kappa]
        t = np.array([r["wall_time_s"] for r in rs])
        e = np.abs(np.array([r["error"] for r in rs]))
        spur = np.array([r["spurious"] for r in rs])
        label = element + (f" k={kappa:g}" if element.endswith("aug") else "")
        (ln,) = ax1.loglog(t, e, "o-", label=label)
        ax1.loglog(t[spur], e[spur], "x", color=ln.get_color(), ms=10)
    ax1.axhline(1e-3, color="gray", lw=0.8, ls="--")
    ax1.axhline(1e-4, color="gray", lw=0.8, ls=":")
    ax1.set_xlabel("wall time of the Biot solve (s)")
    ax1.set_ylabel("|lam_c - lam_B| (first zero; x = spurious mode)")
    ax1.set_title("Biot critical stretch: error vs time")
    ax1.legend(fontsize=7)
    n = np.array([r["unknowns"] for r in newton_rows])
    ax2.loglog(n, [r["assembly_s"] for r in newton_rows], "o-", label="assembly")
    ax2.loglog(n, [r["factorization_s"] for r in newton_rows], "s-", label="LU+solve")
    ax2.axhline(0.1, color="gray", lw=0.8, ls="--")
    ax2.set_xlabel("unknowns (strip mesh, B = 1e-12 grading)")
    ax2.set_ylabel("time per Newton iteration (s, median)")
    ax2.legend()
    for element in sorted({r["element"] for r in rivlin_rows}):
        rs = [r for r in rivlin_rows if r["element"] == element]
        t = [r["wall_time_s"] for r in rs]
        ax3.loglog(t, [abs(r["moment_error"]) for r in rs], "o-", label=f"{element} M")
        ax3.loglog(t, [r["shape_error_l2"] for r in rs], "s--", label=f"{element} x L2")
    ax3.set_xlabel("wall time of the bending solve (s)")
    ax3.set_ylabel("error")
    ax3.set_title("Rivlin pure bending (alpha = 0.6)")
    ax3.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller ladders")
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    t0 = time.perf_counter()
    newton_rows = newton_cost(args.quick)
    skfem_row = skfem_comparison()
    rivlin_rows = rivlin_ladder(args.quick)
    biot_rows = biot_ladder(args.quick)
    result = {
        "benchmark": "solver_core",
        "quick": args.quick,
        "exact_biot_stretch": biot.LAMBDA_BIOT,
        "biot": biot_rows,
        "newton_iteration": newton_rows,
        "assembly_vs_skfem_forms": skfem_row,
        "rivlin": rivlin_rows,
        "total_wall_time_s": time.perf_counter() - t0,
    }
    path = run.write_json(args.out / "solver_core.json", result)
    chart(biot_rows, newton_rows, rivlin_rows, args.out / "solver_core.png")
    wall = result["total_wall_time_s"]
    print(f"wrote {path} and .png in {wall:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
