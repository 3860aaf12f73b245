"""Benchmark: where the half-space crease with skin ends, and its l_r → 0 limit.

Traces the skinned crease of ``solver.scenes.halfspace_skin`` (block N = 1, skin
B = l_r³, crease length free) from a crease of 4 l_r toward smaller strain to the
end of its branch (the largest wall position Δ of the path, located one contact
node at a time), for a ladder of l_r/N, and a mesh ladder (h_min = l_r/f, far-field
grading α) at one l_r. Extrapolates the end strain to l_r/N → 0
(``solver.scenes.halfspace.extrapolate_block``: ε(l_r) = ε0 + a (l_r/N)^q with the
observed q; its error bar from shifting the triple), adds the far-field mesh
correction measured at the mesh-study l_r (observed-order limit in α) and the mesh
error (that limit's error plus the largest change over the h_min levels),
then sets the limit beside the strip's ε_s(Δ_T) limit
(``benchmarks/results/critical_strains.json``) and the scale-free half-space
crease's zero-energy strain (``benchmarks/results/halfspace.json``).

Writes ``benchmarks/results/halfspace_skin.json`` and ``halfspace_skin.png``
(the end strain against l_r/N with the limit and the two references; the branches
near their ends). Cells are cached in ``--cache`` as they finish, so an interrupted
run resumes (``--redo`` ignores the cache).

Usage: ``nice -n 10 python benchmarks/halfspace_skin.py [--quick] [--max-wall-s S]``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from _record import RESULTS, ROOT, Run, save_figure

from solver.extrapolation import three_point_limit
from solver.scenes.halfspace import extrapolate_block
from solver.scenes.halfspace_skin import follow_crease_end
from sulcus_lab.io.atomic import atomic_file

FULL = {
    "l_r": (0.04, 0.02, 0.01, 0.005, 0.0025, 0.00125, 0.000625),
    "mesh": (10.0, 0.3),
    "mesh_l_r": 0.005,
    "mesh_ladder": ((5.0, 0.3), (20.0, 0.3), (10.0, 0.15), (10.0, 0.075)),
    "crosscheck": (0.00125, 10.0, 0.15),
    "first_start_strain": 0.3676,
    "start_margin": 0.002,
}
QUICK = {
    "l_r": (0.04, 0.02, 0.01),
    "mesh": (5.0, 0.45),
    "mesh_l_r": 0.02,
    "mesh_ladder": ((10.0, 0.3),),
    "first_start_strain": 0.3676,
    "start_margin": 0.002,
}


def _key(l_r: float, f: float, a: float) -> str:
    return f"{l_r:.6g}|{f:g}|{a:g}"


#: starting points tried per cell, (strain above the reference, L0 / l_r), in order:
#: the crease is closed at L0 and freed at the reference strain (the coarser rung's
#: end, which lies above this rung's) plus the offset; an imposed crease has no
#: solution past its own turning point (too small an L0 for the strain) and a start
#: below the branch's end opens (too low a strain), so the next one is tried
STARTS = ((0.0, 4.0), (0.002, 8.0), (0.0, 8.0), (0.002, 4.0), (0.004, 12.0))


def _valid(s: dict) -> bool:
    """A traced end: the run went past it (it is neither the first nor the last
    point) and stopped for that reason."""
    return bool(
        np.isfinite(s["end_strain"])
        and 0 < s["end_index_in_path"] < s["n_points"] - 1
        and s["message"] in ("past the end", "contact open")
    )


def _cell(
    l_r: float, f: float, a: float, ref: float, cap: float, prev: dict | None
) -> dict:
    """One traced end; ``prev`` (a valid cell of a coarser rung or mesh) adds a
    first start: its own starting strain and PHYSICAL crease length (the skin's
    branch is block-limited there, so the same crease holds at the same strain)."""
    attempts = []
    s: dict = {}
    starts = [(ref + off, L0) for off, L0 in STARTS]
    if prev is not None:
        L0p = prev["L0_over_l_r"] * prev["l_r"] / l_r
        starts.insert(0, (prev["start_strain"], L0p))
    for start, L0 in starts:
        print(
            f"[cell] l_r = {l_r:g}, h_min = l_r/{f:g}, alpha = {a:g}, start "
            f"{start:.5f}, L0 = {L0:g} l_r",
            flush=True,
        )
        r = follow_crease_end(
            l_r, start, h_min_factor=f, alpha=a, L0_over_l_r=L0, max_wall_s=cap
        )
        s = r.summary()
        i = r.end_index
        s["end_index_in_path"] = i
        s["n_points"] = len(r.points)
        s["start_strain"] = start
        s["L0_over_l_r"] = L0
        near = r.points[max(0, i - 1) : i + 2] if i >= 0 else []
        keys = ("strain", "n_active_self", "contact_last_X1", "label", "index")
        s["around_end"] = [{k: p[k] for k in keys} for p in near]
        ok = _valid(s)
        attempts.append(
            {
                "start_strain": start,
                "L0_over_l_r": L0,
                "status": s["status"],
                "message": s["message"] or s["start"],
                "valid": ok,
            }
        )
        print(
            f"  end strain {s['end_strain']:.6f}, contact "
            f"{s['end_contact_last_over_l_r']:.3f} l_r ({s['end_contact_nodes']} "
            f"nodes), {s['end_label']}, {s['n_points']} points, {s['wall_s']:.0f} s, "
            f"{s['status']}: {s['message']}",
            flush=True,
        )
        if ok:
            break
    s["valid"] = attempts[-1]["valid"]
    s["attempts"] = attempts
    return s


def _references() -> dict:
    """The strip's ε_s(Δ_T) limit and the scale-free half-space crease strain, read
    from their records."""
    out: dict = {}
    try:
        cs = json.loads((RESULTS / "critical_strains.json").read_text())
        t = cs["tpoint"]["strain_smooth_at_T_limit"]
        out["strip_tpoint"] = {
            "limit": t["limit"],
            "total_error": t.get("total_error"),
            "geometric_limit": t.get("geometric_last3"),
            "source": "benchmarks/results/critical_strains.json",
        }
    except (OSError, KeyError, TypeError, ValueError) as exc:
        out["strip_tpoint"] = {"error": f"not read: {exc}"}
    try:
        hs = json.loads((RESULTS / "halfspace.json").read_text())["summary"]
        out["halfspace_maxwell"] = {
            "limit": hs["crease_strain"],
            "total_error": hs.get("crosscheck", {}).get(
                "crease_strain_error_with_crosscheck", hs["crease_strain_error"]
            ),
            "literature": hs.get("literature_crease_strain"),
            "source": "benchmarks/results/halfspace.json",
        }
    except (OSError, KeyError, TypeError, ValueError) as exc:
        out["halfspace_maxwell"] = {"error": f"not read: {exc}"}
    out["paper"] = {"limit": 0.354, "source": "the paper's T-point strain, 35.4 %"}
    return out


def _mesh_terms(base: dict, mesh_cells: list[dict]) -> dict:
    """The mesh's correction and error at the mesh-study l_r.

    Far-field grading α (h_min fixed): with three levels the observed-order limit
    in 1/α (``three_point_limit``) is the mesh limit, its error |finest − limit|;
    with two, the finer one is the limit and the error the whole change. The
    correction is the limit minus the ladder mesh's value. Contact-node density
    h_min (α fixed): its largest change from the ladder mesh adds to the error.
    """
    ok = [c for c in mesh_cells if c.get("valid", True)]
    a_lv = sorted(
        [base] + [c for c in ok if c["h_min_factor"] == base["h_min_factor"]],
        key=lambda c: -c["alpha"],
    )
    h_lv = [c for c in ok if c["alpha"] == base["alpha"]]
    out: dict = {"alpha_levels": [c["alpha"] for c in a_lv]}
    lim, order = a_lv[-1]["end_strain"], math.nan
    err_a = abs(a_lv[-1]["end_strain"] - base["end_strain"])
    if len(a_lv) >= 3:
        try:
            lim, order = three_point_limit(
                np.array([1.0 / c["alpha"] for c in a_lv[-3:]]),
                np.array([c["end_strain"] for c in a_lv[-3:]]),
            )
            err_a = abs(a_lv[-1]["end_strain"] - lim)
        except ValueError:
            err_a = float(np.ptp([c["end_strain"] for c in a_lv]))
    err_h = max(
        (abs(c["end_strain"] - base["end_strain"]) for c in h_lv), default=math.nan
    )
    out.update(
        alpha_limit=float(lim),
        alpha_order=float(order),
        correction=float(lim - base["end_strain"]),
        alpha_error=float(err_a),
        h_min_error=float(err_h),
        error=float(err_a + (err_h if np.isfinite(err_h) else 0.0)),
    )
    return out


def _crosscheck(cfg: dict, ladder: list[dict], mesh_cells: list[dict], cell):
    """The far-field grading's effect at a second l_r: the change of
    ε_end(α) − ε_end(ladder α) between the mesh-study l_r and ``cfg["crosscheck"]``
    (the mesh correction is measured at one l_r and applied to the limit; this
    says how much it depends on l_r). None when a cell is missing."""
    if "crosscheck" not in cfg:
        return None
    l_r, f, a = cfg["crosscheck"]
    f0, _ = cfg["mesh"]
    b2 = next((c for c in ladder if c["l_r"] == l_r and c.get("valid", True)), None)
    b1 = next((c for c in ladder if c["l_r"] == cfg["mesh_l_r"]), None)
    m1 = next(
        (c for c in mesh_cells if c["alpha"] == a and c["h_min_factor"] == f), None
    )
    if b2 is None or b1 is None or m1 is None:
        return None
    c2 = cell(l_r, f, a, b2["end_strain"] + cfg["start_margin"], b2)
    if c2 is None or not c2.get("valid", True):
        return None
    d1 = m1["end_strain"] - b1["end_strain"]
    d2 = c2["end_strain"] - b2["end_strain"]
    return {
        "cell": c2,
        "l_r": l_r,
        "alpha": a,
        "effect_at_mesh_l_r": float(d1),
        "effect_at_crosscheck_l_r": float(d2),
        "change": float(abs(d2 - d1)),
    }


def _limit(
    ladder: list[dict], mesh_cells: list[dict], base: dict | None, cross: dict | None
) -> dict:
    """ε_end(l_r/N → 0) on the ladder mesh (``extrapolate_block`` over N/l_r) plus
    the mesh correction at the mesh-study l_r (:func:`_mesh_terms`); error = the
    extrapolation's + the mesh's + the change of the grading's effect between the
    mesh-study l_r and the crosscheck's (:func:`_crosscheck`)."""
    good = [c for c in ladder if c.get("valid", True)]
    out: dict = {"n_used": len(good)}
    if len(good) < 3 or base is None or not base.get("valid", True):
        out.update(limit=math.nan, error=math.nan, note="fewer than three rungs")
        return out
    N = np.array([1.0 / c["l_r_over_block"] for c in good])
    v = np.array([c["end_strain"] for c in good])
    v_inf, err_ext, q = extrapolate_block(N, v)
    mesh = _mesh_terms(base, mesh_cells)
    if cross is not None:
        mesh["crosscheck_change"] = cross["change"]
        mesh["error"] = mesh["error"] + cross["change"]
    out.update(
        ladder_limit=float(v_inf),
        limit=float(v_inf + mesh["correction"]),
        extrapolation_error=float(err_ext),
        order_in_l_r=float(q),
        mesh=mesh,
        mesh_error=mesh["error"],
        error=float(err_ext + mesh["error"]),
        last_rung=float(v[np.argmax(N)]),
    )
    return out


def _chart(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = record["summary"]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    lad = [c for c in s["ladder"] if np.isfinite(c["end_strain"])]
    x = [c["l_r_over_block"] for c in lad]
    ax.semilogx(
        x, [c["end_strain"] for c in lad], "o-", label="end strain (ladder mesh)"
    )
    for c in s["mesh_ladder"]:
        if np.isfinite(c["end_strain"]):
            ax.semilogx(
                c["l_r_over_block"],
                c["end_strain"],
                "s",
                mfc="none",
                label=f"h_min = l_r/{c['h_min_factor']:g}, α = {c['alpha']:g}",
            )
    lim = s["limit"]
    if np.isfinite(lim.get("limit", math.nan)):
        ax.axhspan(
            lim["limit"] - lim["error"],
            lim["limit"] + lim["error"],
            color="C0",
            alpha=0.2,
            label=f"l_r → 0, mesh-corrected: {lim['limit']:.6f} ± {lim['error']:.1e}",
        )
    ref = s["references"]
    for k, c, lab in (
        ("strip_tpoint", "C3", "strip ε_s(Δ_T) limit"),
        ("halfspace_maxwell", "C2", "scale-free crease (Maxwell)"),
        ("paper", "k", "paper 35.4 %"),
    ):
        if "limit" in ref.get(k, {}):
            ax.axhline(ref[k]["limit"], color=c, ls="--", lw=1, label=lab)
    ax.set_xlabel("l_r / block")
    ax.set_ylabel("strain at the end of the crease branch")
    ax.legend(fontsize=7)
    for c in lad:
        br = c["branch"]
        bx.plot(
            [p["contact_last_X1"] / c["l_r"] for p in br],
            [p["strain"] for p in br],
            "-",
            lw=1,
            label=f"l_r = {c['l_r']:g}",
        )
    bx.set_xlabel("reach of the contact (last contact node X1) / l_r")
    bx.set_ylabel("far-field strain")
    bx.set_xlim(0, 4.5)
    bx.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="three rungs, coarse mesh")
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    ap.add_argument(
        "--cache", type=Path, default=ROOT / "out" / "halfspace_skin_cells.json"
    )
    ap.add_argument("--redo", action="store_true", help="ignore cached cells")
    ap.add_argument(
        "--max-wall-s",
        type=float,
        default=3600.0,
        help="stop starting cells after this (the record is written with "
        "what finished; re-run to resume from the cache)",
    )
    ap.add_argument("--cell-wall-s", type=float, default=900.0, help="cap per cell")
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    cfg = QUICK if args.quick else FULL
    t0 = time.perf_counter()
    cache: dict = {}
    if args.cache.exists() and not args.redo:
        cache = json.loads(args.cache.read_text())
    done_all = True

    def cell(l_r, f, a, start, prev=None):
        nonlocal done_all
        k = _key(l_r, f, a)
        if k in cache:
            return cache[k]
        if time.perf_counter() - t0 > args.max_wall_s:
            done_all = False
            return None
        c = _cell(l_r, f, a, start, args.cell_wall_s, prev)
        if not c["valid"]:
            return c  # not cached: a re-run tries again
        cache[k] = c
        args.cache.parent.mkdir(parents=True, exist_ok=True)
        with atomic_file(args.cache) as fh:
            fh.write(json.dumps(cache))
        return c

    f0, a0 = cfg["mesh"]
    ladder: list[dict] = []
    start = cfg["first_start_strain"]
    prev = None
    for l_r in cfg["l_r"]:
        c = cell(l_r, f0, a0, start, prev)
        if c is None:
            break
        ladder.append(c)
        if c["valid"]:
            start, prev = c["end_strain"], c
    base = next((c for c in ladder if c["l_r"] == cfg["mesh_l_r"]), None)
    mesh_cells: list[dict] = []
    if base is not None:
        s0 = base["end_strain"] + cfg["start_margin"]
        for f, a in cfg["mesh_ladder"]:
            c = cell(cfg["mesh_l_r"], f, a, s0, base if base["valid"] else None)
            if c is None:
                break
            mesh_cells.append(c)
    cross = _crosscheck(cfg, ladder, mesh_cells, cell)
    for c in ladder + mesh_cells + ([cross["cell"]] if cross else []):
        c["end_delta_energy_over_l_r2"] = c["end_delta_energy_half"] / c["l_r"] ** 2
    summary = {
        "ladder": ladder,
        "mesh_ladder": mesh_cells,
        "mesh_study_l_r": cfg["mesh_l_r"],
        "limit": _limit(ladder, mesh_cells, base, cross),
        "crosscheck": cross,
        "references": _references(),
        "complete": done_all,
    }
    lim, ref = summary["limit"], summary["references"]
    for k in ("strip_tpoint", "halfspace_maxwell", "paper"):
        if "limit" in ref.get(k, {}) and np.isfinite(lim.get("limit", math.nan)):
            ref[k]["skin_crease_minus_this"] = lim["limit"] - ref[k]["limit"]
    geo = ref.get("strip_tpoint", {}).get("geometric_limit")
    if geo is not None and np.isfinite(lim.get("limit", math.nan)):
        ref["strip_tpoint"]["skin_crease_minus_geometric"] = lim["limit"] - geo
    record = {
        "benchmark": "halfspace_skin",
        "mode": "quick" if args.quick else "full",
        "config": cfg,
        "summary": summary,
        "total_wall_s": time.perf_counter() - t0,
    }
    name = "halfspace_skin_quick" if args.quick else "halfspace_skin"
    run.write_json(args.out / f"{name}.json", record, indent=2)
    _chart(record, args.out / f"{name}.png")
    for c in ladder + mesh_cells:
        print(
            f"  l_r={c['l_r']:<9g} f={c['h_min_factor']:<4g} a={c['alpha']:<5g} "
            f"n={c['unknowns']:>6d} end={c['end_strain']:.6f} "
            f"contact={c['end_contact_last_over_l_r']:.3f} l_r {c['status']}"
        )
    print(
        f"limit {lim.get('limit', math.nan):.5f} ± {lim.get('error', math.nan):.5f} "
        f"(order {lim.get('order_in_l_r', math.nan):.2f})"
    )
    return 0 if np.isfinite(lim.get("limit", math.nan)) else 1


if __name__ == "__main__":
    raise SystemExit(main())
