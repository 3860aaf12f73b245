"""Raster extraction speed against the bare decode rate, and width error against time.

1. Rate: frames/s of :func:`analysis.raster.extract_raster` (decode + sample the raster
   line + linearize) against a bare decode loop over the same record in the same run
   (medians of repeats; ``cv2.VideoCapture.read`` for a video file, ``cv2.imread`` per
   frame for a PNG folder). Goal: ratio >= 0.8. Records: sample-a's caustic.avi (8-bit
   MJPG, 320x240, bundled in ``sulcus_lab/data``) and a synthetic 16-bit PNG sequence
   (320x240, the digital twin's 16-bit format).
2. Speed against accuracy: on a synthetic noisy 8-bit FFV1 record of one sulcus state,
   the RMS shadow-width error against the wall time of extraction + features, one
   point per number of averaged parallel lines (the method's resolution knob). The
   true width is that of the noise-free, unblurred irradiance sampled every 1 um.

The synthetic records come from the digital twin's generator: the analytic caustic
(:class:`sulcus_lab.synth_caustic.CausticModel`) seen through its camera model
(:class:`sulcus_lab.synth_video.Camera`: exposure, dark level, blur, read and shot
noise, bit depth) and written by :func:`sulcus_lab.synth_video.write_record`.

    python benchmarks/video.py [--quick] [--out DIR]

Writes benchmarks/results/video.json and video.png.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from _record import RESULTS, ROOT, Run, save_figure

from analysis.raster import extract_raster
from analysis.shadow import shadow_table
from sulcus_lab.synth.caustic import CausticModel
from sulcus_lab.synth.video import CameraModel as Camera
from sulcus_lab.synth.video import write_record

SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a" / "caustic.avi"
MODEL = CausticModel()
SHADOW_HALF_WIDTH_MM = 1.2  # w of the accuracy study's state (the model's formation w)


def bare_decode(path: Path) -> int:
    """Frames decoded by the plain OpenCV loop: ``VideoCapture.read`` (default
    conversion) for a file, ``imread(IMREAD_UNCHANGED)`` of every PNG of a folder."""
    if path.is_dir():
        n = 0
        for f in sorted(path.glob("*.png")):
            if cv2.imread(str(f), cv2.IMREAD_UNCHANGED) is not None:
                n += 1
        return n
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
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


def rates(path: Path, line, axis, mm_per_px, repeats: int, **camera) -> dict:
    """Decode and raster rates, interleaved so that load drifts hit both alike; the
    ratio is the median of the per-pair ratios (``camera``: extract_raster's
    linearization keywords)."""
    dec, ras = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        n = bare_decode(path)
        dec.append(n / (time.perf_counter() - t))
        t = time.perf_counter()
        m = extract_raster(path, line, axis, mm_per_px, **camera).n_frames
        ras.append(m / (time.perf_counter() - t))
    dec, ras = np.array(dec), np.array(ras)
    return {
        "file": str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else path.name,
        "frames": int(n),
        "decode_fps": float(np.median(dec)),
        "raster_fps": float(np.median(ras)),
        "ratio": float(np.median(ras / dec)),
        "ratio_quartiles": [float(q) for q in np.percentile(ras / dec, [25, 75])],
        "repeats": repeats,
    }


def record_frames(camera: Camera, w_mm: float, n: int, rng) -> list[np.ndarray]:
    """``n`` recorded frames of the analytic caustic with shadow half-width ``w_mm``
    (the same state, fresh noise in each), scaled so the smooth state's peak is 1."""
    x, _ = camera.screen_coordinates()
    irradiance = MODEL.irradiance(x, w_mm) / MODEL.peak_smooth()
    return [camera.record(irradiance, rng) for _ in range(n)]


def synthetic_16bit(folder: Path, n: int) -> tuple[Path, Camera]:
    """A 16-bit PNG sequence of ``n`` frames (320x240) with a shadow."""
    cam = Camera(mm_per_px=0.02, bit_depth=16, saturation_level=65535)
    frames = record_frames(cam, 1.0, n, np.random.default_rng(5))
    return folder / write_record(frames, folder / "caustic16", cam, 10.0), cam


def true_width_mm(w_mm: float) -> float:
    """Width the feature extractor gives on the noise-free, unblurred irradiance of
    shadow half-width ``w_mm``, sampled every 1 um over +-8 mm."""
    x = np.arange(-8.0, 8.0 + 5e-4, 1e-3)
    profile = MODEL.irradiance(x, w_mm) / MODEL.peak_smooth()
    return float(shadow_table(profile, x)["width_mm"].iloc[0])


def accuracy(folder: Path, n_frames: int, repeats: int) -> tuple[list[dict], float]:
    """(rows, true width): RMS width error and wall time per number of lines."""
    cam = Camera(width_px=320, height_px=120, mm_per_px=0.05, axis_px=(160.0, 60.0),
                 line_half_length_px=155.0, codec="FFV1")  # fmt: skip
    want = true_width_mm(SHADOW_HALF_WIDTH_MM)
    frames = record_frames(cam, SHADOW_HALF_WIDTH_MM, n_frames,
                           np.random.default_rng(6))  # fmt: skip
    path = folder / write_record(frames, folder / "noisy.avi", cam, 10.0)
    rows = []
    for n_lines in (1, 2, 4, 8, 16, 32):
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            r = extract_raster(path, cam.raster_line_px(), cam.axis_px, cam.mm_per_px,
                               n_lines=n_lines)  # fmt: skip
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
    return rows, want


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
    save_figure(fig, path, dpi=150, bbox_inches="tight")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and frames")
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    args = ap.parse_args(argv)
    run = Run.start(__file__, argv)
    repeats = 3 if args.quick else 15
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sample = rates(SAMPLE, [[20, 120], [300, 120]], [160, 120], 0.15, 3 * repeats)
        big, cam = synthetic_16bit(tmp, 20 if args.quick else 40)
        sixteen = rates(big, cam.raster_line_px(), cam.axis_px, cam.mm_per_px,
                        repeats, saturation_level=cam.saturation_level)  # fmt: skip
        acc, want = accuracy(tmp, 20 if args.quick else 60, 3 if args.quick else 5)
    result = {
        "benchmark": "video",
        "quick": args.quick,
        "goal": "raster_fps / decode_fps >= 0.8",
        "rate": {"sample_a_mjpg_8bit": sample, "synthetic_png_16bit": sixteen},
        "true_width_mm": want,
        "accuracy_vs_time": acc,
    }
    run.write_json(args.out / "video.json", result)
    chart(acc, args.out / "video.png")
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
