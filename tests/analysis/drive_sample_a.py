"""End-to-end driver of the video analysis on an experiment folder (default sample-a).

Not a test module (pytest does not collect it). The steps table is derived here from the
force log's gap column with the minimal helper in ``synthetic_video.py``; the pipeline
will get it from the force-log code instead. The truth file, when given, is only read to
print the errors.

    python tests/analysis/drive_sample_a.py [DIR] [--truth FILE] [--out OUTDIR]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parents[1]))

from synthetic_video import steps_from_gap_log  # noqa: E402

from analysis.beads import analyse_beads, read_image  # noqa: E402
from analysis.caustic import assign_frames, caustic_events, raster_history  # noqa: E402
from analysis.highspeed import analyse_highspeed  # noqa: E402
from analysis.raster import extract_raster  # noqa: E402
from analysis.shadow import shadow_table  # noqa: E402
from analysis.video import frame_times  # noqa: E402
from sulcus_lab.figures.video import (  # noqa: E402
    beads_figure,
    raster_history_figure,
    shadow_outlines_figure,
)

SAMPLE = HERE.parents[1] / "sulcus_lab" / "data" / "sample-a"
TRUTH = HERE.parent / "data" / "sample-a.truth.json"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", nargs="?", type=Path, default=SAMPLE)
    ap.add_argument("--truth", type=Path, default=TRUTH)
    ap.add_argument("--out", type=Path, default=Path("/tmp/sulcus-video-driver"))
    args = ap.parse_args(argv)
    d = args.folder
    # The camera settings of sample-a's experiment.toml, passed explicitly (the config
    # parser is another module's job).
    cam = dict(line_px=[[20, 120], [300, 120]], axis_px=[160, 120], mm_per_px=0.15)
    t0 = time.perf_counter()
    force = pd.read_csv(d / "force.csv.gz")
    steps = steps_from_gap_log(force["time_s"].to_numpy(), force["gap_mm"].to_numpy())
    t1 = time.perf_counter()
    raster = extract_raster(d / "caustic.avi", **cam)
    times = frame_times(
        raster.n_frames, frames_csv=d / "caustic_frames.csv", source=d / "caustic.avi"
    )
    features = shadow_table(raster.profiles, raster.x_mm)
    frames = assign_frames(times, steps)
    events = caustic_events(features["shows_shadow"].to_numpy(), frames)
    history = raster_history(raster.profiles, raster.x_mm, frames, steps)
    t2 = time.perf_counter()
    growth = analyse_highspeed(
        d / "highspeed.avi", mm_per_px=0.2, fps=50.0, start_time_s=761.6988
    )
    t3 = time.perf_counter()
    scar = analyse_beads(d / "beads.png", 0.025)
    t4 = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    raster_history_figure(history, events, args.out / "raster_history")
    shadow_outlines_figure(growth, args.out / "shadow_outlines")
    beads_figure(read_image(d / "beads.png"), scar, 0.025, args.out / "beads")
    print(
        f"timing: steps {t1 - t0:.2f} s, caustic {t2 - t1:.2f} s, high-speed"
        f" {t3 - t2:.2f} s, beads {t4 - t3:.2f} s"
    )
    print(events[["cycle", "formation_gap_mm", "vanishing_gap_mm"]].to_string())
    print(growth.message)
    centre = scar.table.set_index("z_mm").loc[0.0, "width_mm"]
    print(f"scar width at z = 0: {centre:.3f} mm; tilt {scar.tilt_deg:.2f} deg")
    if args.truth and args.truth.exists():
        truth = json.loads(args.truth.read_text())
        for ev, tc in zip(
            events.itertuples(), truth["summary"]["cycles"], strict=False
        ):
            c = tc["caustic"]
            print(
                f"cycle {ev.cycle}: formation {ev.formation_gap_mm} (truth"
                f" {c['formation_gap_mm']}), vanishing {ev.vanishing_gap_mm} (truth"
                f" {c['vanishing_gap_mm']})"
            )
        hs = truth["highspeed"]
        print(
            f"nucleation frame {growth.nucleation_frame} (truth"
            f" {hs['nucleation_frame']})"
        )
        z = np.asarray(truth["beads"]["z_mm"])
        w = np.asarray(truth["beads"]["width_mm"])
        want = float(w[np.argmin(np.abs(z))])
        print(
            f"scar width at centre {centre:.4f} mm (truth {want:.4f}):"
            f" {100 * (centre / want - 1):+.1f} %"
        )
        tab = scar.table.set_index("z_mm")
        near = [zz for zz in (-1.0, -0.5, 0.0, 0.5, 1.0) if zz in tab.index]
        print(
            "widths at z = -1..1 mm:",
            ", ".join(f"{tab.loc[zz, 'width_mm']:.3f}" for zz in near),
        )
    print(f"figures in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
