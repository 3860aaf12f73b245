"""The compressed free beam (issue 16): straight-beam spectrum against aspect ratio
and the crossover aspect ratio where quasiconvexity loss and buckling swap order.

    python benchmarks/beam.py [--aspects 2 4 8 12 20] [--modes 8] [--levels 3]
        [--part spectrum crossover branches] [--out benchmarks/results]

Spectrum: for each aspect L/H, the first ``--modes`` linear instabilities of the
straight beam (critical end strains, mode number n, family) from the inertia of the
constrained Hessian (:mod:`solver.scenes.beam.spectrum`) on ``--levels`` meshes of
one uniformly refined family (level l: nx0 2^l columns, ny0 2^l rows, row growth
g0^(1/2^l) toward each face, so every element splits in four), against the exact
roots of the layer's dispersion relation (:mod:`solver.scenes.beam.dispersion`),
with the observed order per threshold. Accumulation: the exact thresholds
eps_n -> Biot 0.456311 with the fitted rate of eps_B - eps_n ~ C exp(-r n)
(against r = pi H / L), and the FE ones on the finest mesh.

Crossover: the aspect ratio a* where the first buckling strain equals the strain at
which quasiconvexity is lost, the T-point 0.354 (SI; ``solver.scenes.strip.
T_POINT_STRAIN``): exact (Brent on the dispersion root) and FE (bisection on the
aspect with the FE first threshold on the two finest levels; error = bracket +
the change between the levels).

Branches (``--part branches``, its own record): for a ladder of aspect ratios
(``--ladder``) and one skin B (``--B``), the buckled branch from the first
bifurcation (:func:`solver.scenes.beam.branches.follow_beam`, default mesh and
steps) and the sulcus nucleating on it (first fold or contact corner): its end
strain and inner-face strain at the plate, against the buckling strain.

Order (``--part order``, its own record): bisection on the aspect ratio in [2, 3]
(to 1/128) for the swap of the computed order, the sulcus at an end strain below
the buckling strain (thick beams, on a subcritical buckled branch) or above it.

Accumulation (``--part accumulation``, its own record): the FE thresholds of
each ``--aspects`` on the finest level up to strain 0.458 (past Biot), each
identified (n, family) against the exact root of its n and family.

Writes ``benchmarks/results/beam.json`` (spectrum, crossover),
``beam_branches.json`` (branches), ``beam_order.json`` (order) or
``beam_accumulation.json`` (accumulation), each with the provenance of
``benchmarks/_record.py`` (command line, commit, machine, versions, load average), and
``beam_spectrum.png`` / ``beam_branches.png``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import scipy.optimize as so
from _record import Run, save_figure

from solver.scenes.beam import dispersion as dsp
from solver.scenes.beam.spectrum import straight_spectrum
from solver.scenes.strip import T_POINT_STRAIN
from solver.stability import is_stable

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def mesh_level(aspect: float, n_modes: int, level: int) -> dict:
    """Level ``level`` of the refinement family (module docstring): nx0 =
    max(12, aspect n_modes / 4) columns, ny0 = 6 rows, growth g0 = 1.6."""
    nx0 = max(12, int(math.ceil(aspect * n_modes / 4.0)))
    f = 2**level
    return {"nx": nx0 * f, "ny": 6 * f, "growth": 1.6 ** (1.0 / f)}


def exact_flexural(aspect: float, n: int) -> float:
    return dsp.critical_strain(n * math.pi / aspect, "flexural")


def spectrum_record(aspect: float, n_modes: int, levels: int) -> dict:
    exact = dsp.beam_thresholds(aspect, 4 * n_modes, strain_max=dsp.BIOT_STRAIN)
    exact = exact[:n_modes]
    smax = min(
        exact[-1]["strain"] + 0.5 * (dsp.BIOT_STRAIN - exact[-1]["strain"]),
        dsp.BIOT_STRAIN - 1e-5,
    )
    runs = []
    for lev in range(levels):
        m = mesh_level(aspect, n_modes, lev)
        s = straight_spectrum(
            aspect,
            strain_max=smax,
            tol=1e-9,
            n_scan=40,
            identify=(lev == levels - 1),
            **m,
        )
        runs.append({
            "level": lev, **m, "unknowns": s.n_unknowns,
            "strains": s.strains()[:n_modes],
            "modes": [[t.n, t.family] for t in s.thresholds][:n_modes],
            "multiplicities": [t.multiplicity for t in s.thresholds][:n_modes],
            "factorizations": s.n_factorizations, "wall_time_s": s.wall_time_s,
        })  # fmt: skip
        print(
            f"aspect {aspect:g} level {lev}: {len(s.strains())} thresholds, "
            f"{s.wall_time_s:.1f} s",
            file=sys.stderr,
        )
    ex = np.array([e["strain"] for e in exact])
    errors = []
    for r in runs:
        fe = np.full(n_modes, np.nan)
        fe[: len(r["strains"])] = r["strains"]
        errors.append(fe - ex)
    errors = np.array(errors)
    orders = None
    if levels >= 2:
        with np.errstate(invalid="ignore", divide="ignore"):
            orders = np.log2(np.abs(errors[:-1] / errors[1:])).tolist()
    return {
        "aspect": aspect,
        "strain_max": smax,
        "exact": exact,
        "exact_euler": [dsp.euler_strain(e["n"] * math.pi / aspect)
                        for e in exact],
        "exact_euler_corrected": [
            dsp.euler_strain(e["n"] * math.pi / aspect, corrected=True)
            for e in exact],
        "fe": runs,
        "errors": errors.tolist(),
        "observed_orders": orders,
    }  # fmt: skip


def accumulation(aspect: float, n_max: int = 16) -> dict:
    """Exact flexural thresholds n = 1 .. n_max and the fitted rate."""
    eps = np.array([exact_flexural(aspect, n) for n in range(1, n_max + 1)])
    gap = dsp.BIOT_STRAIN - eps
    n = np.arange(1, n_max + 1)
    use = n >= 3
    slope, icpt = np.polyfit(n[use], np.log(gap[use]), 1)
    return {
        "aspect": aspect,
        "n": n.tolist(),
        "strain": eps.tolist(),
        "gap_to_biot": gap.tolist(),
        "fit": "log(eps_B - eps_n) = log C - r n over n >= 3",
        "rate_fitted": float(-slope),
        "rate_expected": math.pi / aspect,
        "C": float(math.exp(icpt)),
    }


def crossover(levels: list[int], n_modes: int) -> dict:
    target = T_POINT_STRAIN

    def f_exact(a: float) -> float:
        return exact_flexural(a, 1) - target

    a_exact = so.brentq(f_exact, 1.0, 3.0, xtol=1e-12)
    out = {"criterion": "first buckling strain = T-point strain 0.354 "
           "(quasiconvexity loss)", "target_strain": target,
           "aspect_exact": a_exact, "fe": []}  # fmt: skip
    for lev in levels:
        lo, hi = 1.0, 3.0
        n_eval = 0

        def eps1(a: float, lev=lev) -> float:
            m = mesh_level(a, n_modes, lev)
            s = straight_spectrum(
                a, strain_max=0.45, tol=1e-9, n_scan=10, max_thresholds=1, **m
            )
            return s.thresholds[0].strain

        e_lo, e_hi = eps1(lo), eps1(hi)
        n_eval += 2
        if not e_lo > target > e_hi:
            out["fe"].append({"level": lev, "status": "not bracketed",
                              "eps_lo": e_lo, "eps_hi": e_hi})  # fmt: skip
            continue
        while hi - lo > 1e-4:
            mid = 0.5 * (lo + hi)
            if eps1(mid) > target:
                lo = mid
            else:
                hi = mid
            n_eval += 1
        out["fe"].append({"level": lev, **mesh_level(lo, n_modes, lev),
                          "bracket": [lo, hi], "aspect": 0.5 * (lo + hi),
                          "evaluations": n_eval})  # fmt: skip
        print(f"crossover level {lev}: [{lo:.5f}, {hi:.5f}]", file=sys.stderr)
    fe = [r for r in out["fe"] if "aspect" in r]
    if fe:
        best = fe[-1]
        change = abs(fe[-1]["aspect"] - fe[-2]["aspect"]) if len(fe) > 1 else None
        half = 0.5 * (best["bracket"][1] - best["bracket"][0])
        out["aspect_fe"] = best["aspect"]
        out["aspect_fe_error"] = half + (change or 0.0)
        out["aspect_fe_error_parts"] = {
            "bracket_half_width": half,
            "change_between_levels": change,
        }
        out["fe_minus_exact"] = best["aspect"] - a_exact
    return out


def branches_record(ladder: list[float], B: float) -> list[dict]:
    from solver.scenes.beam.branches import follow_beam

    out = []
    for a in ladder:
        t0 = time.perf_counter()
        d = follow_beam(a, B)
        s = d.summary()
        pts = d.buckled.points  # solver.scenes.beam.record.BeamPoint
        out.append({
            "aspect": a, "B": B,
            "buckling_strain_fe": s["buckling_strain"],
            "buckling_strain_exact": exact_flexural(a, 1),
            "nucleation": s["nucleation"],
            "first_fold": s["first_fold"],
            "events": s["events"],
            "pitchfork": s["pitchfork"], "order": s["sulcus_order"],
            "status": s["buckled_status"], "message": s["buckled_message"],
            "switch": s["switch"], "unknowns": s["parameters"]["unknowns"],
            "mesh": {k: s["parameters"][k] for k in ("nx", "ny", "growth",
                                                     "end_h")},
            "curve": {k: [getattr(p, k) for p in pts] for k in
                      ("strain", "inner_strain", "end_force", "index", "sway")},
            "wall_time_s": time.perf_counter() - t0,
        })  # fmt: skip
        print(f"branches L/H={a:g}: {s['nucleation']}", file=sys.stderr)
    return out


def accumulation_fe(aspect: float, n_modes: int, level: int, strain_max: float) -> dict:
    """FE thresholds up to ``strain_max`` (above Biot, so that the FE's stiffer
    near-Biot flexural thresholds and the first necking ones are counted), each
    identified (n, family) and compared with the exact root of that n and family."""
    m = mesh_level(aspect, n_modes, level)
    s = straight_spectrum(aspect, strain_max=strain_max, tol=1e-9, n_scan=60,
                          identify=True, **m)  # fmt: skip
    rows = []
    for t in s.thresholds:
        ex = None
        if t.n > 0:
            r = dsp.critical_stretches(t.n * math.pi / aspect, t.family)
            ex = 1.0 - r[0] if r else None
        rows.append({"strain": t.strain, "multiplicity": t.multiplicity, "n": t.n,
                     "family": t.family, "exact": ex,
                     "error": None if ex is None else t.strain - ex})  # fmt: skip
    return {"aspect": aspect, "level": level, **m, "strain_max": strain_max,
            "unknowns": s.n_unknowns, "thresholds": rows,
            "wall_time_s": s.wall_time_s}  # fmt: skip


def order_crossover(lo: float, hi: float, B: float, tol: float) -> dict:
    """Bisection on the aspect ratio for the swap of the computed order: the
    sulcus (first contact corner on the buckled branch) at an end strain below
    the buckling strain ("before buckling", thick beams) or above it ("after").
    Each evaluation is a full branch continuation stopped at the contact."""
    from solver.scenes.beam.branches import follow_beam

    evals = []

    def before(a: float) -> bool:
        t0 = time.perf_counter()
        s = follow_beam(a, B, after_nucleation=1).summary()
        nuc = s["nucleation"]
        if nuc is None or nuc["kind"] != "corner":
            raise RuntimeError(f"L/H = {a}: no contact corner ({s['buckled_message']})")
        evals.append({
            "aspect": a, "buckling_strain": s["buckling_strain"],
            "sulcus_strain": nuc["strain"], "order": s["sulcus_order"],
            "pitchfork": s["pitchfork"],
            "wall_time_s": time.perf_counter() - t0,
        })  # fmt: skip
        print(f"order L/H={a:.5f}: {s['sulcus_order']}", file=sys.stderr)
        return s["sulcus_order"] == "before buckling"

    out: dict = {"criterion": "sulcus (first contact corner on the buckled "
                 "branch) at an end strain below the buckling strain", "B": B,
                 "evaluations": evals}  # fmt: skip
    b_lo, b_hi = before(lo), before(hi)
    if not (b_lo and not b_hi):
        out["status"] = "not bracketed"
        return out
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if before(mid):
            lo = mid
        else:
            hi = mid
    out.update(status="bracketed", bracket=[lo, hi], aspect=0.5 * (lo + hi),
               bracket_half_width=0.5 * (hi - lo))  # fmt: skip
    return out


def plot_branches(path: Path, runs: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for i, r in enumerate(runs):
        c = plt.cm.plasma(i / max(len(runs), 1))
        x, y = np.array(r["curve"]["strain"]), np.array(r["curve"]["inner_strain"])
        stable = is_stable(np.array(r["curve"]["index"]))
        ax.plot(x[stable], y[stable], ".", ms=2, color=c)
        ax.plot(x[~stable], y[~stable], "x", ms=2, color=c)
        ax.plot(x, y, "-", lw=0.6, color=c, label=f"L/H = {r['aspect']:g}")
        n = r["nucleation"]
        if n:
            ax.plot(n["strain"], n["inner_strain"], "o", mfc="none", color=c, ms=8)
    ax.axhline(dsp.BIOT_STRAIN, color="k", ls="--", lw=0.8, label="Biot")
    ax.axhline(T_POINT_STRAIN, color="0.5", ls=":", label="T-point")
    ax.set_xlabel("end strain Δ/L")
    ax.set_ylabel("inner-face strain at the plate")
    ax.set_title("buckled branches (· stable, x unstable, o sulcus)", fontsize=9)
    ax.legend(fontsize=7)
    a = np.geomspace(1.0, 20.0, 100)
    ax2.plot(a, [exact_flexural(x, 1) for x in a], "k-", label="buckling (exact)")
    ax2.axhline(T_POINT_STRAIN, color="0.5", ls=":", label="T-point 0.354")
    for r in runs:
        if r["nucleation"]:
            ax2.plot(r["aspect"], r["nucleation"]["strain"], "o", color="m")
    ax2.plot([], [], "o", color="m", label="sulcus nucleation (FE, end strain)")
    ax2.set_xscale("log")
    ax2.set_xlabel("aspect ratio L/H")
    ax2.set_ylabel("end strain Δ/L")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def plot(path: Path, record: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    a = np.geomspace(1.0, 20.0, 200)
    n_curves = max(len(r["exact"]) for r in record["spectrum"])
    for n in range(1, n_curves + 1):
        ax.plot(
            a,
            [exact_flexural(x, n) for x in a],
            "-",
            lw=0.8,
            color=plt.cm.viridis(n / (n_curves + 1)),
            label=f"exact, n = 1 .. {n_curves}" if n == 1 else None,
        )
    for r in record["spectrum"]:
        fe = r["fe"][-1]
        ax.plot(
            [r["aspect"]] * len(fe["strains"]),
            fe["strains"],
            "x",
            color="r",
            ms=6,
            label="FE (inertia), finest" if r is record["spectrum"][0] else None,
        )
    ax.axhline(dsp.BIOT_STRAIN, color="k", ls="--", lw=0.8, label="Biot 0.4563")
    ax.axhline(T_POINT_STRAIN, color="0.5", ls=":", lw=1, label="T-point 0.354")
    c = record.get("crossover")
    if c:
        ax.axvline(
            c["aspect_exact"],
            color="0.5",
            ls="-.",
            lw=0.8,
            label=f"crossover L/H = {c['aspect_exact']:.3f}",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("aspect ratio L/H")
    ax.set_ylabel("critical end strain Δ/L")
    ax.set_title("straight beam: flexural linear instabilities")
    ax.legend(fontsize=7, loc="lower left")
    for acc in record["accumulation"]:
        ax2.semilogy(
            acc["n"],
            acc["gap_to_biot"],
            "o-",
            ms=3,
            label=f"L/H = {acc['aspect']:g}: rate {acc['rate_fitted']:.4f}"
            f" (π H/L = {acc['rate_expected']:.4f})",
        )
    for r in record["spectrum"]:
        if r["aspect"] in [acc["aspect"] for acc in record["accumulation"]]:
            fe = r["fe"][-1]
            gap = dsp.BIOT_STRAIN - np.array(fe["strains"])
            ok = gap > 0
            ax2.semilogy(np.arange(1, len(gap) + 1)[ok], gap[ok], "x", color="r")
    ax2.set_xlabel("mode number n")
    ax2.set_ylabel("ε_Biot − ε_n")
    ax2.set_title("accumulation at the Biot strain (x: FE)")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aspects", type=float, nargs="+", default=[2, 4, 8, 12, 20])
    ap.add_argument("--modes", type=int, default=8)
    ap.add_argument("--levels", type=int, default=3)
    ap.add_argument(
        "--part",
        nargs="+",
        default=["spectrum", "crossover"],
        choices=["spectrum", "crossover", "branches", "order", "accumulation"],
    )
    ap.add_argument(
        "--ladder", type=float, nargs="+", default=[1.2, 1.5, 2.0, 3.0, 4.0, 6.0]
    )
    ap.add_argument("--B", type=float, default=1e-4)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    if args.modes < 1 or args.levels < 1:
        print(
            f"--modes/--levels: expected >= 1, got {args.modes}/{args.levels}",
            file=sys.stderr,
        )
        return 2
    run = Run.start(__file__, argv)
    args.out.mkdir(parents=True, exist_ok=True)
    # parts with a record of their own: (record key, file, compute, chart)
    alone = {
        "accumulation": ("accumulation_fe", "beam_accumulation", lambda: [
            accumulation_fe(a, args.modes, args.levels - 1, 0.458)
            for a in args.aspects], None),
        "order": ("order", "beam_order",
                  lambda: order_crossover(2.0, 3.0, args.B, 1.0 / 128), None),
        "branches": ("branches", "beam_branches",
                     lambda: branches_record(args.ladder, args.B), plot_branches),
    }  # fmt: skip
    for part, (field, name, compute, chart) in alone.items():
        if part not in args.part:
            continue
        if len(args.part) > 1:
            print(f"--part {part}: run it on its own (its own record)",
                  file=sys.stderr)  # fmt: skip
            return 2
        record = {field: compute()}
        run.write_json(args.out / f"{name}.json", record)
        if chart is not None:
            chart(args.out / f"{name}.png", record[field])
        print(json.dumps(record[field], indent=1, default=float)[:2000])
        return 0
    record: dict = {}
    if "spectrum" in args.part:
        record["spectrum"] = [
            spectrum_record(a, args.modes, args.levels) for a in args.aspects
        ]
        record["accumulation"] = [accumulation(a) for a in (2.0, 4.0, 8.0)]
    if "crossover" in args.part:
        lv = list(range(max(0, args.levels - 2), args.levels))
        record["crossover"] = crossover(lv, 1)
    run.write_json(args.out / "beam.json", record)
    if "spectrum" in args.part:
        plot(args.out / "beam_spectrum.png", record)
    print(json.dumps(record.get("crossover"), indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
