"""Which force model between computed points: linear or cubic Hermite (chart).

On a strip diagram's stable smooth (compression) and sulcus (unloading) branches,
every other regular point is held out; the force model is built from the rest (corners
and folds are always kept: the slope jumps there) and compared with the computed force
at the held-out points, which are exact fixed-Delta equilibria of the same continuation
(no extra solve). Errors ``F_model(gap_k) - F_k`` in mu0 L_s, their maximum and RMS per
method, and relative to the branch's largest force.

    python benchmarks/force_model.py [--branches PATH ...] [--length-mm 36]
        [--experiment DIR]

``--branches`` defaults to the bundled full-mesh B = 1e-11 diagram
(``sulcus_lab/data/strip-1e-11/branches.h5``) when present. Writes
``benchmarks/results/force_model.json`` and ``benchmarks/results/force_model.png``.
With ``--experiment DIR`` (e.g. ``sulcus_lab/data/sample-a``) the folder's measured
compression branch is also fitted with each model of each diagram (scale, its
standard error, chi2_red): what the choice does to a lab's modulus.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from _record import RESULTS, ROOT, Run, save_figure

from sulcus_lab.compare.diagram import branch_data, pick_branch
from sulcus_lab.compare.force_model import branch_force_model
from sulcus_lab.compare.mapping import SMOOTH, SULCUS, BranchData
from sulcus_lab.io.branches import read_branches

BUNDLED = ROOT / "sulcus_lab" / "data" / "strip-1e-11" / "branches.h5"


def held_out(labels: np.ndarray) -> np.ndarray:
    """Mask of the points to hold out: every other point (odd positions in gap
    order) that is regular and not an end of the curve."""
    out = np.zeros(labels.size, dtype=bool)
    out[1:-1:2] = True
    return out & (labels == "regular")


def ranks(ids: np.ndarray) -> np.ndarray:
    """Continuation order of the kept points as consecutive numbers: the held-out
    points are regular points of the same smooth piece, so a corner's outgoing slope
    still serves the next kept interval."""
    return np.argsort(np.argsort(ids, kind="stable"), kind="stable")


def _fold(bd: BranchData, label: str) -> float | None:
    return bd.loading_fold_delta if label == SMOOTH else None


def holdout_errors(bd: BranchData, label: str, length_mm: float) -> dict:
    """Linear and Hermite models of branch ``label`` built without the held-out
    points, evaluated there; errors in mu0 L_s."""
    d, _, f, ids = bd.curve(label)
    lab = bd.point_label[ids]
    slope = bd.plate_force_slope[ids]
    out_mask = held_out(lab)
    keep = ~out_mask
    g = d * length_mm
    models = {
        "hermite": branch_force_model(
            d[keep],
            f[keep],
            slope[keep],
            lab[keep],
            ranks(ids[keep]),
            length_mm,
            fold_delta=_fold(bd, label),
        ),
        "linear": branch_force_model(
            d[keep],
            f[keep],
            np.full(int(keep.sum()), np.nan),
            lab[keep],
            ranks(ids[keep]),
            length_mm,
        ),
    }
    fmax = float(np.max(np.abs(f)))
    rec: dict = {
        "n_points": int(d.size),
        "n_held_out": int(out_mask.sum()),
        "gap_range_mm": [float(g.min()), float(g.max())],
        "median_spacing_mm": float(np.median(np.diff(g))),
        "hermite_model": models["hermite"].note,
        "held_out_gap_mm": g[out_mask].tolist(),
        "held_out_f": f[out_mask].tolist(),
        "methods": {},
    }
    for name, m in models.items():
        err = m(g[out_mask]) - f[out_mask]
        rec["methods"][name] = {
            "max_abs_error": float(np.max(np.abs(err))) if err.size else None,
            "rms_error": float(np.sqrt(np.mean(err**2))) if err.size else None,
            "max_rel_error": float(np.max(np.abs(err)) / fmax) if err.size else None,
            "errors": err.tolist(),
            "interval_methods": {
                k: int(np.sum(m.interval_method == k))
                for k in ("hermite", "quadratic", "linear")
            },
        }
    return rec


def plot(path: Path, bd: BranchData, record: dict, length_mm: float) -> None:
    """Top: the smooth branch's force, kept and held-out points, both models;
    bottom: |error| at the held-out points per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    colours = {"hermite": "tab:red", "linear": "tab:blue"}
    for label, marker in ((SMOOTH, "o"), (SULCUS, "s")):
        rec = record["branches"].get(label)
        if rec is None:
            continue
        d, _, f, ids = bd.curve(label)
        lab = bd.point_label[ids]
        keep = ~held_out(lab)
        g = d * length_mm
        for name, colour in colours.items():
            slope = bd.plate_force_slope[ids][keep]
            if name == "linear":
                slope = np.full(slope.size, np.nan)
            m = branch_force_model(
                d[keep],
                f[keep],
                slope,
                lab[keep],
                ranks(ids[keep]),
                length_mm,
                fold_delta=_fold(bd, label),
            )
            gg, ff = m.dense(16)
            ax.plot(gg, ff, color=colour, lw=0.9, label=f"{name} ({label})")
            err = np.abs(np.asarray(rec["methods"][name]["errors"]))
            ax2.semilogy(
                rec["held_out_gap_mm"],
                np.maximum(err, 1e-16),
                marker,
                color=colour,
                ms=4,
                mfc="none" if label == SULCUS else colour,
                label=f"{name} ({label})",
            )
        ax.plot(g[keep], f[keep], "k" + marker, ms=3, label=f"kept ({label})")
        ax.plot(
            g[~keep],
            f[~keep],
            marker,
            color="orange",
            ms=4,
            mfc="none",
            label=f"held out ({label})",
        )
    ax.set_ylabel("plate force F (mu0 L_s)")
    ax.legend(fontsize=6, ncol=2)
    ax.set_title(
        f"force model between computed points (B = {record['B']:g}, "
        f"L_s = {length_mm:g} mm)",
        fontsize=9,
    )
    ax2.set_xlabel("plate gap (mm)")
    ax2.set_ylabel("|F_model - F| at held-out points")
    ax2.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    save_figure(fig, path, dpi=150)


def fits(path: Path, exp_dir: Path, length_mm: float) -> dict:
    """``fit_force`` of the folder's compression branch with the linear and the
    Hermite model of the diagram's stable smooth branch."""
    from sulcus_lab.compare.diagram import model_from_h5, slopes_from_h5
    from sulcus_lab.compare.forcefit import fit_force
    from sulcus_lab.measured.force import measured_force

    g, f, _, _ = model_from_h5(path, length_mm)
    slopes = slopes_from_h5(path, length_mm)
    mg, mf, ms = measured_force(exp_dir).compression_branch()
    out = {"experiment": str(exp_dir)}
    for name, s in (("hermite", slopes), ("linear", None)):
        r = fit_force(mg, mf, ms, g, f, model_slope_per_mm=s)
        out[name] = {
            "scale": r.scale,
            "scale_err": r.scale_err,
            "offset_N": r.offset_N,
            "chi2_red": r.chi2_red,
            "n_points": r.n_points,
            "model_note": r.model_note,
        }
    return out


def _made_by(path: Path) -> dict:
    """Command line, commit and time of the diagram (from its provenance)."""
    from sulcus_lab.io.hdf5 import read_h5

    prov = read_h5(path)["attrs"].get("provenance")
    prov = json.loads(prov) if isinstance(prov, str) else (prov or {})
    return {k: prov.get(k) for k in ("command_line", "git_commit", "created_utc")}


def diagram_record(path: Path, B: float | None, length_mm: float) -> dict:
    """Held-out errors of both branches of one diagram and the choice they make."""
    branch = pick_branch(read_branches(path), B, str(path))
    bd = branch_data(branch)
    rec: dict = {
        "diagram": str(path),
        "diagram_made_by": _made_by(path),
        "B": branch.B,
        "aspect_ratio": branch.aspect_ratio,
        "n_points_diagram": len(branch.points),
        "length_mm": length_mm,
        "branches": {
            label: holdout_errors(bd, label, length_mm) for label in (SMOOTH, SULCUS)
        },
    }
    sm = rec["branches"][SMOOTH]["methods"]
    mx = {k: v["max_abs_error"] for k, v in sm.items()}
    rms = {k: v["rms_error"] for k, v in sm.items()}
    better = None not in mx.values() and all(
        d["hermite"] <= d["linear"] for d in (mx, rms)
    )
    rec["summary"] = {
        "smooth_max_abs_error": mx,
        "smooth_rms_error": rms,
        "smooth_max_rel_error": {k: v["max_rel_error"] for k, v in sm.items()},
        "linear_over_hermite_max": None
        if None in mx.values()
        else mx["linear"] / max(mx["hermite"], 1e-300),
        "hermite_not_worse": better,
    }
    return rec, bd


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--branches",
        type=Path,
        action="append",
        default=None,
        help="branches.h5 (repeat for several diagrams; the first is charted)",
    )
    ap.add_argument("--B", type=float, default=None)
    ap.add_argument("--length-mm", type=float, default=36.0)
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--experiment", type=Path, default=None)
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    paths = args.branches or [BUNDLED]
    for path in paths:
        if not path.is_file():
            print(
                f"--branches {str(path)!r}: no such file (make one with `sulcus-lab "
                "solve strip --out DIR`)",
                file=sys.stderr,
            )
            return 2
    t0 = time.perf_counter()
    diagrams, first_bd = [], None
    for path in paths:
        rec, bd = diagram_record(path, args.B, args.length_mm)
        if args.experiment is not None:
            rec["fit"] = fits(path, args.experiment, args.length_mm)
        diagrams.append(rec)
        first_bd = first_bd or bd
    choice = (
        "hermite"
        if all(d["summary"]["hermite_not_worse"] for d in diagrams)
        else ("undecided")
    )
    record = {
        "benchmark": "force_model",
        "diagrams": diagrams,
        "choice": choice,
        "why": "hermite when its held-out max and RMS errors on the smooth branch "
        "(the fitted compression model) are at most the linear ones on every "
        "diagram; it needs no extra solves",
        "wall_time_s": time.perf_counter() - t0,
    }
    run.write_json(args.out / "force_model.json", record)
    plot(args.out / "force_model.png", first_bd, diagrams[0], args.length_mm)
    print(
        json.dumps(
            {"choice": choice, **{d["diagram"]: d["summary"] for d in diagrams}},
            indent=1,
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
