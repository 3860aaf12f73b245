"""The HTML report in a real browser: sample-a's ``report.html`` and a batch's
``index.html``, rendered by headless Chromium and saved as screenshots next to the
records.

Steps (into a work folder, default ``/tmp/sulcus-report-shots``; the bundled sample is
never written):

1. ``sulcus-lab demo --quick --out WORK/demo``: sample-a processed and compared with
   the bundled B = 1e-11 diagram; the demo writes ``sample-a/processed/report.html``.
2. A batch of two twins in a lab's own formats (a TIFF stack with an Instron export,
   a Phantom cine with a ZwickRoell export), ``sulcus-lab process`` on both: each
   gets its ``report.html`` and the batch an ``index.html``.
3. Every page is checked (:func:`sulcus_lab.report.check.check_html`, local links
   exist) and opened in Chromium with every host name unresolvable (the pages need
   no network): a full-page shot (1366 px wide, cut below the last non-white row)
   and a laptop-screen shot (1366 x 768) of the report's top.

Chromium comes from the system's packages (``apt-get install chromium``); the script
stops with a message without it. Writes ``benchmarks/results/report_*.png`` and
``report_screenshots.json``.

    python benchmarks/report_screenshots.py [--work DIR] [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
from _record import RESULTS, Run

from sulcus_lab.report.check import check_html

SECTIONS = ("events", "fits", "fig4", "figures", "warnings", "provenance", "files")
WIDTH = 1366
TALL = 12000


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    raise SystemExit(
        "report_screenshots: no chromium on PATH; install it from the system's"
        " packages (apt-get install chromium)"
    )


def _sulcus(*args: str) -> None:
    cmd = [sys.executable, "-m", "sulcus_lab", *args]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def _shot(browser: str, page: Path, out: Path, height: int, crop: bool) -> dict:
    """Screenshot ``page`` at WIDTH x height; with ``crop`` cut the white below the
    content. Returns the shot's size."""
    cmd = [
        browser,
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        "--host-resolver-rules=MAP * ~NOTFOUND",  # no network
        f"--window-size={WIDTH},{height}",
        f"--screenshot={out}",
        page.resolve().as_uri(),
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    img = cv2.imread(str(out), cv2.IMREAD_COLOR)
    if crop:
        rows = np.flatnonzero((img < 250).any(axis=(1, 2)))
        img = img[: int(rows[-1]) + 25] if rows.size else img
        cv2.imwrite(str(out), img)
    return {
        "file": out.name,
        "width_px": int(img.shape[1]),
        "height_px": int(img.shape[0]),
    }


def _check(page: Path) -> dict:
    text = page.read_text(encoding="utf-8")
    res = check_html(text)
    missing = [link for link in res.local_links if not (page.parent / link).exists()]
    return {
        "page": str(page),
        "bytes": len(text.encode()),
        "html_problems": res.problems,
        "missing_links": missing,
        "sections_found": [s for s in SECTIONS if f'id="{s}"' in text],
        "embedded_figures": text.count('src="data:image/png;base64,'),
    }


def main(argv: list[str] | None = None) -> int:
    run = Run.start(__file__, argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=Path("/tmp/sulcus-report-shots"))
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    browser = _chromium()
    version = subprocess.run(
        [browser, "--version"], capture_output=True, text=True
    ).stdout.strip()
    work = args.work
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    _sulcus("demo", "--quick", "--no-progress", "--out", str(work / "demo"))
    batch = work / "batch"
    for name, video, force, seed in (
        ("tiff-instron", "tiff", "instron", 11),
        ("cine-zwick", "cine", "zwick", 12),
    ):
        _sulcus(
            "synth",
            "--quick",
            "--seed",
            str(seed),
            "--video-format",
            video,
            "--force-format",
            force,
            "--out",
            str(batch / name),
        )
    _sulcus(
        "process",
        "--no-progress",
        str(batch / "tiff-instron"),
        str(batch / "cine-zwick"),
    )
    sample = work / "demo" / "sample-a" / "processed" / "report.html"
    pages = {
        "report_sample_a": sample,
        "report_batch_index": batch / "index.html",
        "report_batch_cine_zwick": batch / "cine-zwick" / "processed" / "report.html",
    }
    args.out.mkdir(parents=True, exist_ok=True)
    record = {"benchmark": "report_screenshots", "browser": version, "pages": {}}
    for key, page in pages.items():
        entry = _check(page)
        entry["full_page"] = _shot(browser, page, args.out / f"{key}.png", TALL, True)
        record["pages"][key] = entry
    record["pages"]["report_sample_a"]["laptop_screen"] = _shot(
        browser, sample, args.out / "report_sample_a_laptop.png", 768, False
    )
    ok = all(
        not e["html_problems"] and not e["missing_links"]
        for e in record["pages"].values()
    )
    record["all_pages_valid"] = ok
    run.write_json(args.out / "report_screenshots.json", record)
    print(
        json.dumps(
            {
                k: {
                    kk: v[kk]
                    for kk in ("html_problems", "sections_found", "embedded_figures")
                }
                for k, v in record["pages"].items()
            },
            indent=1,
        )
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
