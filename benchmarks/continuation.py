"""Benchmark: one full loading-unloading S-curve of the bent strip per B, and the
family; errors of the two critical strains against Biot (0.456311) and the T point
(0.354), against wall time.

    python benchmarks/continuation.py [--quick] [--B 1e-7 --B 1e-8 ...] [--out DIR]

``--quick``: h_min = l_r/3 and B in {1e-7, 1e-8}; default h_min = l_r/10 and
B in {1e-7, ..., 1e-12}. Writes benchmarks/results/continuation.json and .png (one
point per B: a single run each, the runs being minutes long); with ``--out`` also
DIR/branches.h5 and DIR/summary.json as ``sulcus-lab solve strip`` does, so that
``sulcus-lab figures DIR`` draws Fig. 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from solver.scenes import strip  # noqa: E402
from sulcus_lab.io.atomic import atomic_file, atomic_path  # noqa: E402
from sulcus_lab.io.branches import write_branches  # noqa: E402
from sulcus_lab.io.provenance import machine, provenance, versions  # noqa: E402

FAMILY = (1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)


def natural_vs_arclength(B: float = 1e-7) -> dict:
    """On a coarse strip mesh: natural-parameter Newton in Delta (steps of 2e-3 from
    the released horseshoe) against the arclength fold. Natural continuation must
    stop at the loading fold (no convergence, or a jump to another branch)."""
    import numpy as np

    from solver.continuation import natural_parameter, pseudo_arclength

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
        active0=act,
        direction=-1.0,
        ds=0.05,
        ds_max=0.5,
        lam_min=0.1,
        tol=1e-9,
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
    from solver.continuation import pseudo_arclength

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
            active0=act,
            direction=-1.0,
            ds=0.05,
            ds_max=1.0,
            lam_min=0.2,
            tol=1e-9,
            max_iter=15,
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
    return {"B": B, "rows": rows, "machine": machine(), "versions": versions()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--B", type=float, action="append")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--max-wall", type=float, default=600.0, help="s per B")
    ap.add_argument(
        "--natural-only",
        action="store_true",
        help="only the natural-parameter vs arclength comparison",
    )
    ap.add_argument("--no-natural", action="store_true")
    ap.add_argument("--tag", default="", help="suffix of the results files")
    ap.add_argument(
        "--merge",
        type=Path,
        nargs="+",
        default=None,
        help="merge the --out folders of earlier --tag runs (folder name = tag)",
    )
    ap.add_argument(
        "--resume",
        action="store_true",
        help="with --merge: first resume the branches that did not complete",
    )
    ap.add_argument(
        "--resample",
        action="store_true",
        help="with --merge: recompute the barrier samples from the stored states",
    )
    ap.add_argument(
        "--mesh-ladder",
        action="store_true",
        help="only the loading-fold strain at B=1e-10 for h_min = l_r/5, /10, /20",
    )
    args = ap.parse_args(argv)
    if args.mesh_ladder:
        rec = mesh_ladder()
        with atomic_file(
            ROOT / "benchmarks" / "results" / "continuation_mesh.json"
        ) as fh:
            json.dump(rec, fh, indent=1, default=float)
        return 0
    if args.merge:
        return merge(args)
    nat = None if args.no_natural else natural_vs_arclength()
    print(json.dumps(nat, default=float), flush=True)
    if args.natural_only:
        return 0
    Bs = args.B or ([1e-7, 1e-8] if args.quick else list(FAMILY))
    h_min_factor = 3.0 if args.quick else 10.0
    rows = []
    branches = []
    t_all = time.perf_counter()
    for B in Bs:
        t0 = time.perf_counter()

        def progress(done, total, msg, B=B):
            print(f"  [{B:.0e}] {done:4d} {msg}", file=sys.stderr, flush=True)

        res = strip.solve(
            B=B,
            h_min_factor=h_min_factor,
            max_wall_s=args.max_wall,
            progress=progress,
        )
        wall = time.perf_counter() - t0
        br = res.branches[0]
        branches.append(br)
        s = res.summary()
        lf = s["loading_fold_strain"][0]
        uf = s["unloading_max_strain_free"][0]
        us = s["unloading_strain_X0_smooth"][0]
        rows.append(
            {
                "B": B,
                "h_min": B ** (1 / 3) / h_min_factor,
                "unknowns": br.n_unknowns,
                "points": len(br.points),
                "status": br.status,
                "message": br.message,
                "wall_time_s": wall,
                "loading_fold_strain": lf,
                "loading_fold_error": None if lf != lf else lf - strip.BIOT_STRAIN,
                "unloading_max_strain_free": uf,
                "unloading_error": None if uf != uf else uf - strip.T_POINT_STRAIN,
                "unloading_strain_X0_smooth": us,
                "energy_barrier": s["energy_barrier"],
            }
        )
        print(json.dumps(rows[-1], default=float), flush=True)
    family = strip.StripResult(branches, {"B": Bs, "h_min_factor": h_min_factor})
    family.wall_time_s = time.perf_counter() - t_all
    summ = family.summary()
    out = {
        "benchmark": "continuation",
        "quick": args.quick,
        "h_min_factor": h_min_factor,
        "rows": rows,
        "family_wall_time_s": family.wall_time_s,
        "biot_limit": summ["biot_limit"],
        "t_point_limit": summ["t_point_limit"],
        "natural_vs_arclength": nat,
        "machine": machine(),
        "versions": versions(),
    }
    res_dir = ROOT / "benchmarks" / "results"
    name = "continuation" + (f"_{args.tag}" if args.tag else "")
    with atomic_file(res_dir / f"{name}.json") as fh:
        json.dump(out, fh, indent=1, default=float)
    chart(rows, h_min_factor, res_dir / f"{name}.png")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        prov = provenance(
            parameters={"scene": "strip", "B": Bs, "h_min_factor": h_min_factor}
        )
        write_branches(args.out / "branches.h5", branches, provenance=prov)
        with atomic_file(args.out / "summary.json") as fh:
            json.dump(
                {"summary": summ, "provenance": prov}, fh, indent=1, default=float
            )
    print(
        json.dumps(
            {k: out[k] for k in ("biot_limit", "t_point_limit", "family_wall_time_s")},
            default=float,
        )
    )
    return 0


def row_of(br) -> dict:
    """The benchmark row of one branch (from its own analysis)."""
    s = strip.StripResult([br], {}).summary()
    lf = s["loading_fold_strain"][0]
    uf = s["unloading_max_strain_free"][0]
    hmf = float("nan") if br.restart is None else br.restart.params.h_min_factor
    return {
        "B": br.B,
        "h_min": br.B ** (1 / 3) / float(hmf),
        "unknowns": br.n_unknowns,
        "points": len(br.points),
        "status": br.status,
        "message": br.message,
        "wall_time_s": br.wall_time_s,
        "loading_fold_strain": lf,
        "loading_fold_error": None if lf != lf else lf - strip.BIOT_STRAIN,
        "unloading_max_strain_free": uf,
        "unloading_error": None if uf != uf else uf - strip.T_POINT_STRAIN,
        "unloading_strain_X0_smooth": s["unloading_strain_X0_smooth"][0],
        "energy_barrier": s["energy_barrier"],
    }


def resume(folder: Path, max_wall: float) -> None:
    """Resume every branch of folder/branches.h5 that did not complete, from its
    last stored point, and rewrite the folder."""
    from sulcus_lab.io.branches import read_branches

    branches = read_branches(folder / "branches.h5")
    out = []
    for br in branches:
        if br.status != "complete" and br.restart is not None:
            print(
                f"resuming B={br.B:g} from Delta={br.points[-1].delta:.5f}",
                file=sys.stderr,
                flush=True,
            )
            br = strip.resume_strip(br, -1, prior=br, max_wall_s=max_wall)
        out.append(br)
    prov = provenance(
        parameters={"scene": "strip", "B": [b.B for b in out], "resumed": True}
    )
    write_branches(folder / "branches.h5", out, provenance=prov)


def resample(br) -> None:
    """Recompute the fixed-Delta barrier samples of a stored branch."""
    br.samples = strip.resample_branch(br)


def merge(args) -> int:
    """Combine the --out folders of several tagged runs (rows recomputed from the
    stored branches, so resumed branches count whole)."""
    from sulcus_lab.io.branches import read_branches

    res_dir = ROOT / "benchmarks" / "results"
    branches, nat, hmf = [], None, None
    for folder in args.merge:
        if args.resume:
            resume(folder, args.max_wall)
        branches += read_branches(folder / "branches.h5")
        rec_path = res_dir / f"continuation_{folder.name}.json"
        if rec_path.exists():
            rec = json.loads(rec_path.read_text())
            nat = nat or rec.get("natural_vs_arclength")
            hmf = rec["h_min_factor"]
    branches.sort(key=lambda b: -b.B)
    if hmf is None and branches[0].restart is not None:
        hmf = branches[0].restart.params.h_min_factor
    old = res_dir / "continuation.json"
    if nat is None and old.exists():  # keep the comparison of an earlier record
        nat = json.loads(old.read_text()).get("natural_vs_arclength")
    if args.resample:
        for b in branches:
            print(f"resampling B={b.B:g}", file=sys.stderr, flush=True)
            resample(b)
    rows = [row_of(b) for b in branches]
    family = strip.StripResult(
        branches, {"B": [b.B for b in branches], "h_min_factor": hmf}
    )
    family.wall_time_s = sum(r["wall_time_s"] for r in rows)
    summ = family.summary()
    out = {
        "benchmark": "continuation",
        "quick": False,
        "h_min_factor": hmf,
        "rows": rows,
        "family_wall_time_s": family.wall_time_s,
        "family_wall_time_note": "sum of the per-B runs (two parallel processes)",
        "biot_limit": summ["biot_limit"],
        "t_point_limit": summ["t_point_limit"],
        "unloading_strain_X0_smooth_limit": strip.extrapolate_B(
            summ["B"], summ["unloading_strain_X0_smooth"], B_max=strip.FIT_B_MAX
        ),
        "natural_vs_arclength": nat,
        "machine": machine(),
        "versions": versions(),
    }
    with atomic_file(res_dir / "continuation.json") as fh:
        json.dump(out, fh, indent=1, default=float)
    chart(rows, hmf, res_dir / "continuation.png")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        prov = provenance(
            parameters={
                "scene": "strip",
                "B": [b.B for b in branches],
                "h_min_factor": hmf,
            }
        )
        write_branches(args.out / "branches.h5", branches, provenance=prov)
        with atomic_file(args.out / "summary.json") as fh:
            json.dump(
                {"summary": summ, "provenance": prov}, fh, indent=1, default=float
            )
    print(
        json.dumps(
            {
                k: out[k]
                for k in (
                    "biot_limit",
                    "t_point_limit",
                    "unloading_strain_X0_smooth_limit",
                    "family_wall_time_s",
                )
            },
            default=float,
        )
    )
    return 0


def chart(rows, h_min_factor, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for key, mk, lab in (
        ("loading_fold_error", "o", "|loading-fold strain − 0.456|"),
        ("unloading_error", "s", "|unloading max free strain − 0.354|"),
    ):
        t = [r["wall_time_s"] for r in rows if r[key] is not None]
        e = [abs(r[key]) for r in rows if r[key] is not None]
        ax.loglog(t, e, mk + "-", label=lab)
        for r in rows:
            if r[key] is not None:
                ax.annotate(
                    f"{r['B']:.0e}", (r["wall_time_s"], abs(r[key])), fontsize=6
                )
    ax.set_xlabel("wall time of one S-curve (s)")
    ax.set_ylabel("strain error")
    ax.set_title(f"strip continuation, h_min = l_r/{h_min_factor:g}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
