"""First bifurcation of Rivlin's pure bending of a neo-Hookean block (issue 24,
part 4): the 1D incremental solution against the FE constrained-Hessian inertia.

    python benchmarks/bending_bifurcation.py [--etas 1.2 1.5 2.2 2.5 3.5 6 10]
        [--levels 8 16 32] [--extra-level 64 --extra-eta 2.5] [--steps 400]
        [--max-wall-s 3600] [--out benchmarks/results]

For every eta = thickness / length of the block (sliding ends, free faces):

* (b) the ODE (:func:`solver.scenes.bending.incremental.block_critical_stretch`):
  the inner-face stretch lam_cr of the first root over the sliding-end modes k of
  D(lam_i, n_k(lam_i)) = 0 on ``--steps`` Magnus steps; its cost-vs-accuracy on
  25 .. 800 steps against 1600 (the root of the critical k by Brent);
* (a) the FE (:func:`solver.scenes.bending.fe.critical`): the first zero of the
  lowest constrained eigenvalue on the meshes ny = ``--levels`` rows (nx =
  (ny / 8) max(1, round(8 / eta)) columns, ny a multiple of 8), its difference from (b),
  the observed order from the last three levels (against (b), and from the FE
  alone: log2 of the ratio of successive differences) and the mode k it finds.

Then the exact limits of the ODE: the neutral curve lam_cr(n) of the sector for
n = 25 .. 800 against Biot's lam_B = 0.5436890 (the fitted rate of lam - lam_B in
1/n), and the neutral curve's maximum over n (the stretch below which some
sliding-end block bifurcates; Destrade, Ni Annaidh & Coman 2009 report 0.56 for
rubber models), and one cross-check of the Magnus integrator against the
adaptive compound-matrix integration (DOP853, rtol 1e-11).

Writes ``benchmarks/results/bending_bifurcation.json`` (provenance by
``benchmarks/_record.py``) and ``bending_bifurcation.png`` (speed against accuracy
of each method, the neutral curve with the blocks and Biot's line). Work done so
far is kept in ``bending_bifurcation.partial.json`` beside it: a run stopped by
``--max-wall-s`` resumes from there (delete it to start over).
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

from solver.scenes.bending import fe
from solver.scenes.bending import incremental as inc
from solver.scenes.biot import LAMBDA_BIOT

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
LITERATURE_STRETCH = 0.56  # Destrade, Ni Annaidh & Coman (2009), rubber models
ODE_STEPS = (25, 50, 100, 200, 400, 800)
ODE_REF_STEPS = 1600
BIOT_N = (25, 50, 100, 200, 400, 800)


def fe_columns(eta: float, ny: int) -> int:
    """nx = (ny / 8) max(1, round(8 / eta)): columns about as wide as the rows are
    thick on average, in proportion to ny (ny a multiple of 8: one h-family)."""
    if ny % 8:
        raise ValueError(f"--levels: expected multiples of 8, got {ny}")
    return (ny // 8) * max(1, round(8.0 / eta))


def k_root(eta: float, k: int, guess: float, steps: int) -> tuple[float, float]:
    """(root, wall s) of D(lam, n_k(lam)) = 0 for one k near ``guess`` (Brent)."""

    def f(lam):
        return inc.dispersion(lam, inc.mode_number(lam, eta, k), steps=steps).value

    t0 = time.perf_counter()
    lo, hi = guess - 2e-3, guess + 2e-3
    root = so.brentq(f, lo, hi, xtol=1e-13)
    return float(root), time.perf_counter() - t0


def ode_record(eta: float, steps: int) -> dict:
    t0 = time.perf_counter()
    b = inc.block_critical_stretch(eta, steps=steps)
    wall = time.perf_counter() - t0
    ref, _ = k_root(eta, b.k, b.critical_stretch, ODE_REF_STEPS)
    ladder = []
    for s in ODE_STEPS:
        lam, w = k_root(eta, b.k, b.critical_stretch, s)
        ladder.append({"steps": s, "stretch": lam, "error": lam - ref, "wall_s": w})
    return {
        "stretch": b.critical_stretch,
        "strain": b.critical_strain,
        "k": b.k,
        "n": b.n,
        "sector_angle_rad": b.sector_angle,
        "per_k": {
            str(k): (None if not np.isfinite(v) else v) for k, v in b.per_k.items()
        },
        "evaluations": b.evaluations,
        "wall_s": wall,
        "steps": steps,
        "reference_steps": ODE_REF_STEPS,
        "reference_stretch": ref,
        "ladder": ladder,
    }


def fe_record(eta: float, ny: int) -> dict:
    nx = fe_columns(eta, ny)
    r = fe.critical(eta, nx, ny, beta=3.0)
    return {
        "ny": ny,
        "nx": nx,
        "h": 1.0 / ny,
        "unknowns": r.n_unknowns,
        "stretch": r.critical_stretch,
        "k": r.k,
        "status": r.status,
        "message": r.message,
        "newton_iterations": r.newton_iterations,
        "wall_s": r.wall_time_s,
        "position_l2_error": r.errors.get("position_l2"),
        "pressure_l2_error": r.errors.get("pressure_l2"),
        "scan_stretch": r.scan_stretch,
        "scan_index": r.scan_index,
    }


def rates(levels: list[dict], exact: float) -> dict:
    ok = [lv for lv in levels if lv["status"] == "converged"]
    out: dict = {"against_ode": None, "self": None}
    if len(ok) >= 2:
        h = np.log([lv["h"] for lv in ok[-3:]])
        e = np.log([max(abs(lv["stretch"] - exact), 1e-300) for lv in ok[-3:]])
        out["against_ode"] = float(np.polyfit(h, e, 1)[0])
    if len(ok) >= 3:
        d1 = ok[-3]["stretch"] - ok[-2]["stretch"]
        d2 = ok[-2]["stretch"] - ok[-1]["stretch"]
        ratio = ok[-3]["h"] / ok[-2]["h"]
        out["self"] = float(math.log(abs(d1 / d2)) / math.log(ratio))
    return out


def biot_limit() -> dict:
    rows = []
    for n in BIOT_N:
        steps = max(400, 8 * n)
        t0 = time.perf_counter()
        lam = inc.neutral_stretch(float(n), lam_lo=0.5, dlam=0.01, steps=steps)
        wall = time.perf_counter() - t0
        rows.append(
            {"n": n, "steps": steps, "stretch": lam, "minus_biot": lam - LAMBDA_BIOT,
             "wall_s": wall}
        )  # fmt: skip
    n = np.array([r["n"] for r in rows], float)
    d = np.array([r["minus_biot"] for r in rows])
    slope = float(np.polyfit(np.log(n[-3:]), np.log(d[-3:]), 1)[0])
    return {"rows": rows, "rate_in_n": slope, "biot_stretch": LAMBDA_BIOT}


def neutral_maximum() -> dict:
    res = so.minimize_scalar(
        lambda n: -inc.neutral_stretch(n, lam_lo=0.5),
        bounds=(4.0, 25.0),
        method="bounded",
        options={"xatol": 1e-4},
    )
    return {"n": float(res.x), "stretch": float(-res.fun), "evaluations": res.nfev}


def strain_equivalent_n(strain: float) -> dict:
    """The mode number n at which the sector's neutral curve (past its maximum,
    toward Biot) reaches the inner-face strain ``strain``: the size of a bent-block
    mode, pi r_i / n its half-wavelength, whose curvature offset from Biot equals
    that of a strain below Biot's."""
    lam = 1.0 - strain

    def g(n):
        return inc.neutral_stretch(n, lam_lo=0.5437, steps=max(400, int(8 * n))) - lam

    n = so.brentq(g, 11.0, 1000.0, xtol=1e-3)
    return {"strain": strain, "n": float(n), "half_wavelength_over_r_i": math.pi / n}


def compound_check(eta: float, ode: dict) -> dict:
    """The critical root by the adaptive compound-matrix integration (DOP853)."""

    def f(lam):
        n = inc.mode_number(lam, eta, ode["k"])
        return inc.dispersion(lam, n, method="compound").value

    t0 = time.perf_counter()
    g = ode["stretch"]
    root = so.brentq(f, g - 1e-4, g + 1e-4, xtol=1e-13)
    return {
        "eta": eta,
        "stretch": float(root),
        "magnus_minus_compound": ode["stretch"] - float(root),
        "wall_s": time.perf_counter() - t0,
    }


def neutral_curve() -> dict:
    n = np.geomspace(1.5, 200.0, 40)
    lam = [inc.neutral_stretch(float(x), lam_lo=0.45) for x in n]
    return {"n": n.tolist(), "stretch": lam}


def plot(path: Path, rec: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.4))
    for row in rec["table"]:
        lv = [x for x in row["fe_levels"] if x["status"] == "converged"]
        ax[0].loglog(
            [x["wall_s"] for x in lv],
            [max(abs(x["stretch"] - row["ode_stretch"]), 1e-12) for x in lv],
            "o-", label=f"eta = {row['eta']:g} (k = {row['k']})",
        )  # fmt: skip
        lad = row["ode"]["ladder"]
        ax[1].loglog(
            [x["wall_s"] for x in lad],
            [max(abs(x["error"]), 1e-16) for x in lad],
            "o-", label=f"eta = {row['eta']:g}",
        )  # fmt: skip
    ax[0].axhline(1e-4, color="k", ls=":", lw=1)
    ax[0].set(
        xlabel="wall time (s)", ylabel="|lam_cr(FE) - lam_cr(ODE)|",
        title="(a) FE inertia, ny = " + ", ".join(str(v) for v in rec["levels"]),
    )  # fmt: skip
    ax[1].set(
        xlabel="wall time (s)",
        ylabel=f"|lam_cr(steps) - lam_cr({ODE_REF_STEPS})|",
        title="(b) ODE, Magnus steps " + ", ".join(str(s) for s in ODE_STEPS),
    )
    for a in ax[:2]:
        a.legend(fontsize=7)
    nc = rec["neutral_curve"]
    ax[2].semilogx(nc["n"], nc["stretch"], "-", label="neutral curve lam_cr(n)")
    ax[2].axhline(LAMBDA_BIOT, color="k", ls="--", lw=1, label="Biot 0.54369")
    ax[2].axhline(LITERATURE_STRETCH, color="r", ls=":", lw=1, label="published 0.56")
    ax[2].plot(
        [r["n"] for r in rec["table"]], [r["ode_stretch"] for r in rec["table"]],
        "ks", label="blocks (ODE)",
    )  # fmt: skip
    ax[2].plot(
        [r["n"] for r in rec["table"]], [r["fe_stretch"] for r in rec["table"]],
        "r+", ms=10, label="blocks (FE, finest)",
    )  # fmt: skip
    ax[2].set(xlabel="angular mode number n", ylabel="inner-face stretch lam_i")
    ax[2].set_ylim(0.48, 0.57)
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--etas", type=float, nargs="+", default=[1.2, 1.5, 2.2, 2.5, 3.5, 6, 10]
    )
    ap.add_argument("--levels", type=int, nargs="+", default=[8, 16, 32])
    ap.add_argument("--extra-level", type=int, default=64)
    ap.add_argument("--extra-eta", type=float, nargs="*", default=[2.5])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument(
        "--strip-fold-strain",
        type=float,
        default=0.45098,
        help="the skinless strip's fold strain to translate into a block mode "
        "number (default: the review's limit quoted in issue 24; another helper "
        "computes the strip's own)",
    )
    ap.add_argument("--max-wall-s", type=float, default=math.inf)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    for name in ("etas", "levels"):
        bad = [v for v in getattr(args, name) if not v > 0]
        if name == "levels":
            bad += [v for v in args.levels + [args.extra_level] if v % 8]
        if bad:
            print(f"--{name.replace('_', '-')}: expected positive values, got {bad}",
                  file=sys.stderr)  # fmt: skip
            return 2
    run = Run.start(__file__, argv)
    t_start = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    partial_path = args.out / "bending_bifurcation.partial.json"
    cache = json.loads(partial_path.read_text()) if partial_path.exists() else {}

    def cached(key, fun):
        if key not in cache:
            if time.perf_counter() - t_start > args.max_wall_s:
                raise TimeoutError(key)
            cache[key] = fun()
            partial_path.write_text(json.dumps(cache))
            print(f"done {key}", flush=True)
        return cache[key]

    try:
        table = []
        for eta in args.etas:
            ode = cached(f"ode/{eta}", lambda eta=eta: ode_record(eta, args.steps))
            lv = list(args.levels)
            if eta in args.extra_eta and args.extra_level not in lv:
                lv.append(args.extra_level)
            levels = [
                cached(f"fe/{eta}/{ny}", lambda eta=eta, ny=ny: fe_record(eta, ny))
                for ny in sorted(lv)
            ]
            ok = [x for x in levels if x["status"] == "converged"]
            fin = ok[-1] if ok else None
            diff = None if fin is None else fin["stretch"] - ode["stretch"]
            table.append({
                "eta": eta,
                "length_over_thickness": 1.0 / eta,
                "k": ode["k"],
                "n": ode["n"],
                "sector_angle_rad": ode["sector_angle_rad"],
                "ode_stretch": ode["stretch"],
                "ode_strain": ode["strain"],
                "fe_stretch": None if fin is None else fin["stretch"],
                "fe_k": None if fin is None else fin["k"],
                "fe_ny": None if fin is None else fin["ny"],
                "fe_minus_ode": diff,
                "abs_fe_minus_ode": None if diff is None else abs(diff),
                "agree_1e-4": diff is not None and abs(diff) < 1e-4,
                "fe_rates": rates(levels, ode["stretch"]),
                "minus_literature": ode["stretch"] - LITERATURE_STRETCH,
                "minus_biot": ode["stretch"] - LAMBDA_BIOT,
                "ode": ode,
                "fe_levels": levels,
            })  # fmt: skip
        biot = cached("biot_limit", biot_limit)
        nmax = cached("neutral_max", neutral_maximum)
        curve = cached("neutral_curve", neutral_curve)
        strip = cached(
            f"strip_equivalent/{args.strip_fold_strain}",
            lambda: strain_equivalent_n(args.strip_fold_strain),
        )
        check = cached(
            "compound_check", lambda: compound_check(args.etas[0], table[0]["ode"])
        )
    except TimeoutError as exc:
        print(f"stopped by --max-wall-s before {exc}; re-run the same command to "
              "resume", file=sys.stderr)  # fmt: skip
        return 3
    diffs = [r["abs_fe_minus_ode"] for r in table if r["abs_fe_minus_ode"] is not None]
    record = {
        "benchmark": "bending_bifurcation",
        "etas": args.etas,
        "levels": sorted(args.levels),
        "extra_level": args.extra_level,
        "ode_steps": args.steps,
        "table": table,
        "summary": {
            "max_abs_fe_minus_ode": max(diffs) if diffs else None,
            "all_agree_1e-4": bool(diffs) and all(r["agree_1e-4"] for r in table),
            "neutral_max_stretch": nmax["stretch"],
            "neutral_max_strain": 1.0 - nmax["stretch"],
            "neutral_max_n": nmax["n"],
            "neutral_max_minus_literature": nmax["stretch"] - LITERATURE_STRETCH,
            "literature_stretch": LITERATURE_STRETCH,
            "biot_stretch": LAMBDA_BIOT,
            "biot_strain": 1.0 - LAMBDA_BIOT,
            "biot_limit_rate_in_n": biot["rate_in_n"],
            "biot_limit_last_minus_biot": biot["rows"][-1]["minus_biot"],
            "biot_limit_last_n": biot["rows"][-1]["n"],
            "strip_fold_strain_input": args.strip_fold_strain,
            "strip_equivalent_n": strip["n"],
        },
        "biot_limit": biot,
        "neutral_max": nmax,
        "neutral_curve": curve,
        "compound_check": check,
        "strip_equivalent": strip,
    }
    run.write_json(args.out / "bending_bifurcation.json", record)
    plot(args.out / "bending_bifurcation.png", record)
    partial_path.unlink(missing_ok=True)
    for r in table:
        print(
            f"eta {r['eta']:g}: k {r['k']} n {r['n']:.3f} ODE {r['ode_stretch']:.7f} "
            f"FE {r['fe_stretch']} diff {r['fe_minus_ode']} rates {r['fe_rates']}"
        )
    print(json.dumps(record["summary"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
