"""``sulcus-lab process DIR``: analyse an experiment folder into ``DIR/processed/``."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", type=Path, help="experiment folder (experiment.toml)")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: DIR/processed); replaced whole",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from sulcus_lab.process import process_folder

    res = process_folder(args.dir, progress=not args.no_progress, out=args.out)
    for c in res.summary["cycles"]:
        ev = c.get("sulcus_event")
        gap = c.get("min_gap_mm")
        head = (
            f"cycle {c['index']}: min gap {gap:g} mm; "
            if gap is not None
            else (f"cycle {c['index']}: ")
        )
        if ev is None:
            print(head + "no sulcification event")
        else:
            print(
                head + f"sulcus at t = {ev['time_s']:.3f} ± {ev['time_err_s']:.3f} s, "
                f"gap {ev['gap_mm']:g} mm, force jump {ev['force_jump_N']:+.4f} ± "
                f"{ev['force_jump_err_N']:.4f} N"
            )
    print(f"wrote {res.out_dir} in {res.elapsed_s:.1f} s")
    return 0
