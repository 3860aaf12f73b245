"""Raster extraction speed against the bare decode rate, and width error against time.

1. Rate: frames/s of :func:`analysis.raster.extract_raster` (decode + sample the raster
   line + linearize) against a bare ``cv2.VideoCapture.read`` loop over the same file in
   the same run (medians of repeats). Goal: ratio >= 0.8. Files: sample-a's caustic.avi
   (8-bit MJPG, 320x240) and a synthetic 16-bit FFV1 record (320x240).
2. Speed against accuracy: on a synthetic noisy record with a known shadow width, the
   RMS width error against the wall time of extraction + features, one point per
   number of averaged parallel lines (the method's resolution knob).

    python benchmarks/video.py [--quick]

Writes benchmarks/results/video.json and video.png.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "analysis"))

from synthetic_video import (  # noqa: E402
    caustic_profile,
    frame_from_profile,
    shadow_width_mm,
    write_video,
)

from analysis.caustic import shadow_table  # noqa: E402
from analysis.raster import extract_raster  # noqa: E402
from sulcus_lab.io.provenance import machine, versions  # noqa: E402

SAMPLE = Path("/work/shared/experiments/sample-a/caustic.avi")
if not SAMPLE.exists():
    SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a" / "caustic.avi"


def bare_decode(path: Path) -> int:
    """Frames read by the plain OpenCV loop (default conversion)."""
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    n = 0
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    cap.release()
    return n


def bare_decode_16(path: Path) -> int:
    """Plain loop with conversion off, as a 16-bit record must be read."""
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
    n = 0
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    cap.release()
    return n


def median_rate(fn, repeats: int) -> tuple[float, int]:
    times, n = [], 0
    for _ in range(repeats):
        t = time.perf_counter()
        n = fn()
        times.append(time.perf_counter() - t)
    return n / float(np.median(times)), n


def rates(path: Path, line, axis, mm_per_px, repeats: int, sixteen: bool) -> dict:
    """Decode and raster rates, interleaved so that load drifts hit both alike; the
    ratio is the median of the per-pair ratios."""
    decode = bare_decode_16 if sixteen else bare_decode
    dec, ras = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        n = decode(path)
        dec.append(n / (time.perf_counter() - t))
        t = time.perf_counter()
        m = extract_raster(path, line, axis, mm_per_px).n_frames
        ras.append(m / (time.perf_counter() - t))
    dec, ras = np.array(dec), np.array(ras)
    return {
        "file": str(path),
        "frames": int(n),
        "decode_fps": float(np.median(dec)),
        "raster_fps": float(np.median(ras)),
        "ratio": float(np.median(ras / dec)),
        "ratio_quartiles": [float(q) for q in np.percentile(ras / dec, [25, 75])],
        "repeats": repeats,
    }


def synthetic_16bit(folder: Path, n: int) -> Path:
    rng = np.random.default_rng(5)
    shape, axis = (240, 320), (160.0, 120.0)

    def prof(x):
        return caustic_profile(x, shadow=True, peak_mm=1.0, peak_sigma_mm=0.15)

    base = frame_from_profile(prof, shape, axis, 0.02, dtype=np.uint16)
    frames = [
        np.clip(base + rng.normal(0, 300, shape), 0, 65535).astype(np.uint16)
        for _ in range(n)
    ]
    return write_video(folder / "caustic16.avi", frames, "FFV1")


def accuracy(folder: Path, n_frames: int, repeats: int) -> list[dict]:
    rng = np.random.default_rng(6)
    shape, axis, mm_per_px = (120, 320), (160.0, 60.0), 0.05
    peak, sigma = 1.2, 0.15
    want = shadow_width_mm(peak, sigma)

    def prof(x):
        return caustic_profile(x, shadow=True, peak_mm=peak, peak_sigma_mm=sigma)

    frames = [
        frame_from_profile(prof, shape, axis, mm_per_px, rng=rng, noise=0.06)
        for _ in range(n_frames)
    ]
    path = write_video(folder / "noisy.avi", frames, "FFV1")
    rows = []
    for n_lines in (1, 2, 4, 8, 16, 32):
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            r = extract_raster(
                path, [[2, 60], [317, 60]], axis, mm_per_px, n_lines=n_lines
            )
            tab = shadow_table(r.profiles, r.x_mm)
            times.append(time.perf_counter() - t)
        err = tab["width_mm"].to_numpy() - want
        err = np.where(np.isfinite(err), err, 2 * want)  # a missed shadow: error ~ 2w
        rows.append(
            {
                "n_lines": n_lines,
                "wall_s": float(np.median(times)),
                "rms_width_error_mm": float(np.sqrt(np.mean(err**2))),
                "detected_fraction": float(tab["shows_shadow"].mean()),
            }
        )
    return rows


def chart(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    t = [r["wall_s"] for r in rows]
    e = [r["rms_width_error_mm"] for r in rows]
    ax.loglog(t, e, "o-")
    for r in rows:
        ax.annotate(
            f"{r['n_lines']} lines",
            (r["wall_s"], r["rms_width_error_mm"]),
            fontsize=7,
            textcoords="offset points",
            xytext=(4, 4),
        )
    ax.set_xlabel("wall time of extraction + features (s)")
    ax.set_ylabel("RMS shadow-width error (mm)")
    ax.set_title("raster line averaging: accuracy vs time")
    ax.grid(alpha=0.3, which="both")
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and frames")
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else 15
    out = ROOT / "benchmarks" / "results"
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sample = rates(
            SAMPLE,
            [[20, 120], [300, 120]],
            [160, 120],
            0.15,
            3 * repeats,
            sixteen=False,
        )
        big = synthetic_16bit(tmp, 20 if args.quick else 40)
        sixteen = rates(
            big, [[10, 120], [310, 120]], [160, 120], 0.02, repeats, sixteen=True
        )
        acc = accuracy(tmp, 20 if args.quick else 60, 3 if args.quick else 5)
    result = {
        "benchmark": "video",
        "quick": args.quick,
        "goal": "raster_fps / decode_fps >= 0.8",
        "rate": {"sample_a_mjpg_8bit": sample, "synthetic_ffv1_16bit": sixteen},
        "accuracy_vs_time": acc,
        "machine": machine(),
        "versions": versions(),
    }
    (out / "video.json").write_text(json.dumps(result, indent=1))
    chart(acc, out / "video.png")
    for name, r in result["rate"].items():
        print(
            f"{name}: decode {r['decode_fps']:.0f} fps, raster {r['raster_fps']:.0f}"
            f" fps, ratio {r['ratio']:.2f} (quartiles {r['ratio_quartiles'][0]:.2f}-"
            f"{r['ratio_quartiles'][1]:.2f}; {r['frames']} frames)"
        )
    for r in acc:
        print(
            f"n_lines {r['n_lines']:2d}: {r['wall_s']:.3f} s, RMS width error"
            f" {r['rms_width_error_mm']:.4f} mm, detected {r['detected_fraction']:.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
