"""Record: the pipeline's answers on the bundled sample-b, for docs/results.md.

    python benchmarks/sample_b_record.py [--out DIR]

sample-b (issue 23) is a synthetic folder whose caustic and high-speed records follow
the model's optics (the B = 1e-11 shapes traced through the 36 x 4 mm slab onto a
screen 150 mm away), seen by a camera of field +-40.3 mm, over three cycles; its truth
is ``tests/data/sample-b.truth.json``. The same runs as
``benchmarks/sample_a_record.py`` (``process``, ``fit-force`` with the truth's model
curve, ``compare`` with the bundled B = 1e-11 diagram; its functions, on a copy of
``sulcus_lab/data/sample-b``), plus ``sulcus-lab plan`` (the predicted band and
shadow flanks against the camera's field, the screen distance keeping them in view).
Writes ``sample_b.json`` with the command line, machine and versions.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import sample_a_record as base
from _record import RESULTS, ROOT, Run

SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-b"
TRUTH = ROOT / "tests" / "data" / "sample-b.truth.json"


def run(work: Path) -> dict:
    """``sample_a_record.run`` on sample-b, and ``plan``; the record's body."""
    base.SAMPLE, base.TRUTH = SAMPLE, TRUTH
    body = base.run(work)
    exp = work / "sample-a"  # the folder name base.run copies the sample to
    plan_json = work / "plan.json"
    plan_s = base.sulcus_lab(
        "plan", str(exp), "--sim", str(base.DIAGRAM), "--out", str(plan_json)
    )
    body["plan"] = {**json.loads(plan_json.read_text()), "wall_s": plan_s}
    body["plan"].pop("simulation", None)
    return body


def main(argv: list[str] | None = None) -> int:
    """Run the sample and write ``sample_b.json`` atomically."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS, help="records folder")
    args = ap.parse_args(argv)
    recording = Run.start(__file__, argv)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        body = run(Path(tmp))
    record = {
        "benchmark": "sample_b",
        **body,
        "total_wall_s": time.perf_counter() - t0,
        "note": "one run of each command on a shared 2-core machine",
    }
    path = recording.write_json(args.out / "sample_b.json", record)
    print(f"wrote {path} in {record['total_wall_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
