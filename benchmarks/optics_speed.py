"""Speed against accuracy of the 2D ray tracer.

For a refracting cylinder and a horseshoe with a sulcus (V notch), the relative L1
raster error ``Σ|I - I_ref| / Σ|I_ref|`` against a converged reference (pair
deposition with many more rays) versus the number of rays and the wall time of one
raster (setup + trace + deposition), for pair deposition and for the hit histogram;
plus rays per second, ray-boundary interactions per second, the smallest fan that
reaches 1e-4 and the time of a 60-state raster history at that fan. Every timing is
taken for both nearest-hit searches of the tracer in one run: ``chunks`` (bounding
boxes of chunks of segments, the search before issue 29) and ``lines`` (the
line-space table, the default since), with their rasters and leaves compared (they
are the same to the last bit) and the machine's speed (``machine_speed_ms``) before
and after.

    python benchmarks/optics_speed.py [--quick] [--out DIR]

writes benchmarks/results/optics_speed.json and optics_speed.png (error against wall
time and rays), optics_speed_rays.png and optics_speed_history.png (the ray figure of
one state and the raster history). (Named ``optics_speed`` so that, run as a script,
it does not shadow the ``optics`` package it measures.)
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np
from _record import RESULTS, ROOT, Run, load_average, machine_speed_ms, save_figure

from optics.geometry import circle_polygon
from optics.render import render_history, render_raster
from optics.shapes import horseshoe_half
from optics.source import read_profile

PROFILE = ROOT / "sulcus_lab" / "data" / "sample-a" / "laser_profile.csv"
NAME = "optics_speed"
SEARCHES = ("chunks", "lines")  # before, after
LEAF_FIELDS = ("launch", "key", "weight", "outcome", "x_screen", "end_point",
               "end_dir", "n_interactions")  # fmt: skip


def scenes():
    prof = read_profile(PROFILE)
    xg = np.linspace(-2.5, 2.5, 201)
    return {
        "cylinder": dict(
            geometry=circle_polygon(5.0, 720),
            profile=(xg, np.exp(-0.5 * (xg / 1.0) ** 2)),
            kw=dict(n=1.41, screen_distance_mm=50.0, x_range=(-12.0, 12.0, 400)),
        ),
        "horseshoe_sulcus": dict(
            geometry=horseshoe_half(notch_halfwidth=0.8, notch_depth=0.5),
            profile=(prof.x_mm, prof.intensity),
            kw=dict(
                n=1.41,
                screen_distance_mm=150.0,
                x_range=(-30.0, 30.0, 400),
                half_section=True,
            ),
        ),
    }


def same(a, b) -> bool:
    """Equal to the last bit (nan equal to nan)."""
    a, b = np.asarray(a), np.asarray(b)
    return bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))


def throughput(n_rays=2**16, repeats=5):
    """Raw tracing speed on one large fan of vertical rays (no refinement) for each
    search, the searches alternating within each repeat so that a drift of the
    shared machine's load affects both: medians of wall and CPU time, rays and
    ray-boundary interactions per second, and whether the leaves are identical."""
    from optics.render import build_section, make_scene
    from optics.scene import compile_scene
    from optics.trace import trace

    out = {}
    for name, sc in scenes().items():
        sec = build_section(
            sc["geometry"], half_section=sc["kw"].get("half_section", False)
        )
        cs = compile_scene(make_scene(sec, 1.41, screen_distance_mm=100.0))
        x = np.linspace(-2.4, 2.4, n_rays)
        o = np.column_stack([x, np.full(n_rays, cs.bounds[3] + 1.0)])
        d = np.tile([0.0, -1.0], (n_rays, 1))
        walls = {s: [] for s in SEARCHES}
        cpus = {s: [] for s in SEARCHES}
        res = {}
        t_build = time.perf_counter()
        table = cs.line_table_for(n_rays)  # built once per compiled scene: timed apart
        t_build = time.perf_counter() - t_build
        for _ in range(repeats):
            for search in SEARCHES:
                w0, c0 = time.perf_counter(), time.process_time()
                res[search] = trace(cs, o, d, check_media=False, search=search)
                walls[search].append(time.perf_counter() - w0)
                cpus[search].append(time.process_time() - c0)
        row = {"n_rays": n_rays, "segments": cs.n_segments,
               "line_table_build_s": t_build,
               "line_table_entries": len(table.segments),
               "line_table_cells": [table.n_phi, table.n_rho]}  # fmt: skip
        for search in SEARCHES:
            r = res[search]
            w, c = statistics.median(walls[search]), statistics.median(cpus[search])
            row[search] = {
                "interactions": r.n_events,
                "wall_s": w,
                "cpu_s": c,
                "walls_s": walls[search],
                "rays_per_s_wall": n_rays / w,
                "interactions_per_s_wall": r.n_events / w,
                "interactions_per_s_cpu": r.n_events / c,
                "segment_tests_per_ray": r.n_tests / n_rays,
            }
            print(
                f"throughput {name} {search}: {n_rays / w:.3g} rays/s, "
                f"{r.n_events / w:.3g} interactions/s wall ({r.n_events / c:.3g} cpu)"
            )
        # the table is built once per compiled scene; with its build in the time:
        row["lines"]["interactions_per_s_wall_with_build"] = res["lines"].n_events / (
            row["lines"]["wall_s"] + t_build
        )
        row["speedup_wall"] = row["chunks"]["wall_s"] / row["lines"]["wall_s"]
        row["speedup_cpu"] = row["chunks"]["cpu_s"] / row["lines"]["cpu_s"]
        row["identical_leaves"] = all(
            same(getattr(res["lines"], f), getattr(res["chunks"], f))
            for f in LEAF_FIELDS
        )
        out[name] = row
    return out


def loading_cycle(n_states):
    """Half sections of a synthetic loading cycle: the inner radius shrinks, a
    closed fold appears at mid-cycle and deepens, then everything reverses."""
    half = n_states // 2
    up = np.linspace(0.0, 1.0, half)
    load = np.r_[up, up[::-1]][:n_states]
    out = []
    for s in load:
        r_in = 4.0 - 1.5 * s
        fold = max(0.0, (s - 0.45) / 0.55) * 1.2
        if fold > 0:
            out.append(horseshoe_half(r_inner=r_in, fold_depth=fold))
        else:
            out.append(horseshoe_half(r_inner=r_in))
    return out


def figures(states, sc, hist, out):
    """The SI-style ray figure of the deepest state and the raster history."""
    from optics.render import ray_paths
    from sulcus_lab.figures.optics import plot_history, plot_rays

    x, i = sc["profile"]
    k = len(states) // 2 - 1
    kw = {k2: v for k2, v in sc["kw"].items() if k2 != "x_range"}
    sec, scene, res = ray_paths(states[k], x, i, n_rays=90, **kw)
    plot_rays(
        sec,
        scene,
        res,
        out / f"{NAME}_rays.png",
        raster=hist.results[k],
        title=f"loading-cycle state {k}: rays by path family",
    )
    plot_history(
        hist.x_edges_mm,
        np.asarray(hist),
        out / f"{NAME}_history.png",
        title="ray-traced caustic history of a synthetic loading cycle",
    )


def timed(fn, repeats):
    walls, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t)
    return statistics.median(walls), out


def sweep(sc, ns, n_ref, repeats):
    """Raster error against cost for one scene: every fan size, deposition method
    and search (median wall time of ``repeats``), the error against a converged
    reference, and the largest difference between the two searches' rasters."""
    x, i = sc["profile"]
    ref = {
        s: render_raster(sc["geometry"], x, i, n_rays=n_ref, search=s, **sc["kw"])
        for s in SEARCHES
    }
    ref_i = ref["lines"].irradiance
    rows = []
    for method in ("pairs", "histogram"):
        for n in ns:
            out = {}
            for search in SEARCHES:
                wall, r = timed(
                    lambda n=n, method=method, search=search: render_raster(
                        sc["geometry"], x, i, n_rays=n, method=method,
                        search=search, **sc["kw"],
                    ),
                    repeats,
                )  # fmt: skip
                out[search] = r
                err = float(
                    np.sum(np.abs(r.irradiance - ref_i)) / np.sum(np.abs(ref_i))
                )
                rows.append(
                    {
                        "search": search,
                        "method": method,
                        "n_rays": n,
                        "rel_l1_error": err,
                        "wall_s": wall,
                        "trace_s": r.timings["trace"],
                        "rays_per_s": n / wall,
                        "interactions_per_s_trace": r.n_events / r.timings["trace"],
                        "segment_tests_per_s_trace": r.n_tests / r.timings["trace"],
                        "events": r.n_events,
                    }
                )
                print(
                    f"{method:9s} {search:6s} N={n:6d} err={err:.3e} "
                    f"wall={wall * 1e3:7.1f} ms  "
                    f"{rows[-1]['interactions_per_s_trace']:.3g} interactions/s"
                )
            diff = float(
                np.max(np.abs(out["lines"].irradiance - out["chunks"].irradiance))
            )
            for row in rows[-2:]:
                row["max_abs_diff_between_searches"] = diff
    fit = {}
    for method in ("pairs", "histogram"):
        sel = [r for r in rows if r["method"] == method and r["search"] == "lines"]
        e = np.array([r["rel_l1_error"] for r in sel])
        nn = np.array([r["n_rays"] for r in sel])
        fit[method] = float(-np.polyfit(np.log(nn), np.log(e), 1)[0])
    lines_pairs = [r for r in rows if r["method"] == "pairs" and r["search"] == "lines"]
    ok = [r for r in lines_pairs if r["rel_l1_error"] < 1e-4]
    before = {r["n_rays"]: r for r in rows
              if r["method"] == "pairs" and r["search"] == "chunks"}  # fmt: skip
    return {
        "rows": rows,
        "pair_rate": fit["pairs"],
        "histogram_rate": fit["histogram"],
        "first_below_1e-4": ok[0] if ok else None,
        "first_below_1e-4_chunks": before[ok[0]["n_rays"]] if ok else None,
        "reference_timings": {s: ref[s].timings for s in SEARCHES},
        "references_identical": same(ref["lines"].irradiance, ref["chunks"].irradiance),
        "max_abs_diff_between_searches": max(
            r["max_abs_diff_between_searches"] for r in rows
        ),
    }


def history(n_ref, out):
    """The 60-state history of a synthetic loading cycle (bending tightens, a fold
    opens and deepens, then the cycle runs back): the smallest fan whose rows reach
    1e-4 on every 10th state against an ``n_ref``-ray reference, then all 60 states
    timed with each search (and their rasters compared)."""
    states = loading_cycle(60)
    sc = scenes()["horseshoe_sulcus"]
    x, i = sc["profile"]
    pick = list(range(0, len(states), 10))
    first = render_raster(states[0], x, i, n_rays=1024, **sc["kw"])
    kw_fix = {**sc["kw"], "screen_y_mm": first.screen_y_mm}
    refs = [
        render_raster(states[k], x, i, n_rays=n_ref, **kw_fix).irradiance for k in pick
    ]
    trials = []
    n_hist = None
    for n in (1024, 2048, 4096, 8192, 16384, 32768):
        rows = [
            render_raster(states[k], x, i, n_rays=n, **kw_fix).irradiance for k in pick
        ]
        errs = [
            float(np.sum(np.abs(r - f)) / np.sum(np.abs(f)))
            for r, f in zip(rows, refs, strict=True)
        ]
        trials.append({"n_rays": n, "row_errors": errs})
        print(f"history fan N={n}: max row error {max(errs):.2e}")
        if max(errs) < 1e-4:
            n_hist = n
            break
    n_hist = n_hist or trials[-1]["n_rays"]
    rec = {"n_states": len(states), "n_rays": n_hist, "checked_states": pick,
           "fan_trials": trials}  # fmt: skip
    hists = {}
    for search in SEARCHES:
        wall, hists[search] = timed(
            lambda search=search: render_history(
                states, x, i, n_rays=n_hist, search=search, **sc["kw"]
            ),
            1,
        )
        rec[search] = {"wall_s": wall, "load_average_after": load_average()}
        print(f"history {search}: {len(states)} states x {n_hist} rays in {wall:.2f} s")
    hist = hists["lines"]
    rec["wall_s"] = rec["lines"]["wall_s"]
    rec["speedup"] = rec["chunks"]["wall_s"] / rec["lines"]["wall_s"]
    rec["shape"] = list(np.asarray(hist).shape)
    rec["identical_rasters"] = same(np.asarray(hist), np.asarray(hists["chunks"]))
    figures(states, sc, hist, out)
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer resolutions")
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    speed_before = machine_speed_ms()
    ns = [2**k for k in range(8, 14 if args.quick else 16)]
    n_ref = 2**16 if args.quick else 2**18
    record = {
        "benchmark": NAME,
        "quick": args.quick,
        "n_ref": n_ref,
        "searches": {"before": "chunks", "after": "lines"},
    }
    record["throughput"] = throughput()
    record["scenes"] = {}
    for name, sc in scenes().items():
        print(name)
        record["scenes"][name] = sweep(sc, ns, n_ref, repeats=3)
    record["history"] = history(n_ref, args.out)
    record["machine_speed_ms"] = [speed_before, machine_speed_ms()]
    run.write_json(args.out / f"{NAME}.json", record, indent=2)
    plot(record, run.load_start[0], args.out / f"{NAME}.png")
    return 0


def plot(record, load, path):
    """Raster error against wall time and rays for both searches (``load``: the
    1-minute load average at the start, for the title)."""

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    style = {"pairs": "o", "histogram": "s"}
    line = {"lines": "-", "chunks": ":"}
    colour = {"cylinder": "tab:blue", "horseshoe_sulcus": "tab:green"}
    for name, sc in record["scenes"].items():
        for method in ("pairs", "histogram"):
            for search in SEARCHES:
                rows = [r for r in sc["rows"]
                        if r["method"] == method and r["search"] == search]  # fmt: skip
                w = [r["wall_s"] for r in rows]
                e = [r["rel_l1_error"] for r in rows]
                nn = [r["n_rays"] for r in rows]
                rate = sc["pair_rate"] if method == "pairs" else sc["histogram_rate"]
                lab = f"{name}, {method} (N^-{rate:.2f}), {search}"
                fmt = style[method] + line[search]
                alpha = 1.0 if search == "lines" else 0.5
                axes[0].loglog(w, e, fmt, color=colour[name], label=lab, alpha=alpha,
                               mfc="none" if search == "chunks" else None)  # fmt: skip
                if search == "lines":
                    axes[1].loglog(nn, e, fmt, color=colour[name],
                                   label=f"{name}, {method}")  # fmt: skip
    for ax in axes:
        ax.axhline(1e-4, color="0.5", lw=0.8, ls=":")
        ax.set_ylabel("relative L1 raster error")
        ax.grid(True, which="both", lw=0.3)
    axes[0].axvline(0.2, color="0.5", lw=0.8, ls=":")
    axes[0].set_xlabel("wall time per raster (s, median of 3)")
    axes[1].set_xlabel("rays launched (both searches: the same rasters)")
    axes[0].legend(fontsize=6)
    axes[1].legend(fontsize=7)
    tp = record["throughput"]["horseshoe_sulcus"]
    fig.suptitle(
        f"optics: raster error vs cost, search 'lines' (solid) against 'chunks' "
        f"(dotted); horseshoe {tp['lines']['interactions_per_s_wall']:.2g} vs "
        f"{tp['chunks']['interactions_per_s_wall']:.2g} interactions/s wall "
        f"({os.cpu_count()} cores, load {load:.1f})",
        fontsize=9,
    )
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


if __name__ == "__main__":
    raise SystemExit(main())
