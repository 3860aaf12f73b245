"""Which Phantom .cine reader: every candidate on files with known pixels and times.

The twin's writer (:func:`sulcus_lab.synth.formats.write_cine`, the documented cine
layout) makes small files whose every pixel and time stamp is known: 8-bit grey,
16-bit grey holding 12-bit data, 16-bit grey with a 16-byte per-frame annotation,
8-bit and 16-bit colour (B, G, R), and uneven frame times (a caustic camera
triggered per plate step) 1e5 s after the trigger. Each candidate reader runs in
its own Python process with only its package added to the path (two candidates
install as the same module ``pycine``), and is scored on

- ``pixels``: every frame equal to the written one (top row first; colour in the
  reader's documented order);
- ``stamps``: each frame's time stamp, relative to frame 0, within 1 µs of the
  written one (``none`` when the reader does not give stamps).

Candidates (PyPI): ``pims`` (its ``Cine`` class), ``pycine``, ``pycine-lite``,
``cine-handler``, ``cinereader``. The readers other than the project's dependency are
installed with ``pip install --no-deps --target DIR NAME`` and given as
``--path NAME=DIR`` (``cinereader`` also needs ``numba`` in its DIR)::

    python benchmarks/cine_readers.py --path pycine=/tmp/r1 --path pycine-lite=/tmp/r2 \
        --path cine-handler=/tmp/r2 --path cinereader=/tmp/r2:/tmp/r3

Writes ``benchmarks/results/cine_readers.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _record import RESULTS, Run

from sulcus_lab.synth.formats import write_cine

TIMES = [100000.0, 100000.02, 100001.5, 100090.125, 100090.145]

#: One adapter per candidate: reads PATH, prints JSON {"frames": [...], "stamps":
#: [...] or null, "order": "rgb"|"bgr"}.
ADAPTERS = {
    "pims": """
import pims
c = pims.Cine(PATH)
frames = [np.asarray(c.get_frame(k)).tolist() for k in range(len(c))]
stamps = [s[0].timestamp() + s[1] for s in c.frame_time_stamps]
out = {"frames": frames, "stamps": stamps, "order": "rgb"}
""",
    "pycine": """
from pycine.raw import read_frames
from pycine.file import read_header
gen, setup, bpp = read_frames(PATH)
frames = [np.asarray(f).tolist() for f in gen]
h = read_header(PATH)
ts = h.get("timestamp")
stamps = None if ts is None or len(ts) == 0 else [float(t) for t in ts]
out = {"frames": frames, "stamps": stamps, "order": "bgr"}
""",
    "cine-handler": """
from cine_reader import Cine
c = Cine(PATH)
frames = []
for k in range(c.first_frame_number, c.last_frame_number + 1):
    c.load_frame(k)
    frames.append(np.asarray(c.pixel_array).tolist())
out = {"frames": frames, "stamps": None, "order": "bgr"}
""",
    "cinereader": """
from cinereader.cinereader import read
md, imgs, ts = read(PATH)
out = {"frames": [np.asarray(i).tolist() for i in imgs],
       "stamps": [float(t) * 1e-6 for t in ts], "order": "bgr"}
""",
}
ADAPTERS["pycine-lite"] = ADAPTERS["pycine"]


def _cases(rng: np.random.Generator) -> dict[str, dict]:
    def grey(top, dtype):
        g = rng.integers(0, top + 1, (5, 6, 8))
        g[:, 0] = top  # a bright top row: a flipped reader fails
        return [np.repeat(f[..., None], 3, 2).astype(dtype) for f in g]

    def colour(top, dtype):
        c = rng.integers(0, top + 1, (5, 6, 8, 3))
        c[:, 0, :, 0] = top
        return [f.astype(dtype) for f in c]

    return {
        "8bit_grey": {"frames": grey(255, np.uint8), "real_bpp": 8},
        "12bit_in_16_grey": {"frames": grey(4095, np.uint16), "real_bpp": 12},
        "16bit_grey_annotated": {
            "frames": grey(65535, np.uint16),
            "real_bpp": 16,
            "annotation": b"PHANTOM v2640 #1",
        },
        "8bit_colour": {"frames": colour(255, np.uint8), "real_bpp": 8},
        "16bit_colour": {"frames": colour(65535, np.uint16), "real_bpp": 16},
    }


def _run_reader(name: str, paths: list[str], cine: Path) -> dict:
    code = (
        "import json\nimport numpy as np\n"
        f"PATH = {str(cine)!r}\n" + ADAPTERS[name] + "\nprint(json.dumps(out))\n"
    )
    # the candidate's folders first on the child's module path (PYTHONPATH comes
    # before site-packages)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["?"])[-1]
        return {"error": last[:300]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _score(result: dict, case: dict) -> dict:
    if "error" in result:
        return {"pixels": "error", "stamps": "error", "error": result["error"]}
    written = case["frames"]
    colour = not np.array_equal(written[0][..., 0], written[0][..., 1])
    want = [f[..., ::-1] if result["order"] == "rgb" else f for f in written]
    want = want if colour else [f[..., 0] for f in written]
    got = [np.asarray(f) for f in result["frames"]]
    pixels = len(got) == len(want) and all(
        g.shape == w.shape and np.array_equal(g, w)
        for g, w in zip(got, want, strict=True)
    )
    why = None
    if not pixels:
        if len(got) != len(want):
            why = f"{len(got)} frames for {len(want)}"
        elif got[0].shape != want[0].shape:
            why = f"frame shape {got[0].shape}, expected {want[0].shape}"
        elif np.array_equal(got[0][::-1], want[0]):
            why = "rows upside down"
        else:
            why = "pixel values differ"
    stamps = result["stamps"]
    if stamps is None:
        st = "none"
    else:
        rel = np.asarray(stamps, float) - stamps[0]
        err = np.max(np.abs(rel - (np.asarray(TIMES) - TIMES[0])))
        st = "exact" if err < 1e-6 else f"off by up to {err:.6g} s"
    return {"pixels": "exact" if pixels else "wrong", "why": why, "stamps": st}


def main(argv: list[str] | None = None) -> int:
    run = Run.start(__file__, argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--path", action="append", default=[], metavar="NAME=DIR[:DIR]")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    paths = {"pims": []}
    for spec in args.path:
        name, _, dirs = spec.partition("=")
        paths[name] = dirs.split(":")
    cases = _cases(np.random.default_rng(0))
    table: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for cname, case in cases.items():
            files[cname] = Path(tmp) / f"{cname}.cine"
            write_cine(
                case["frames"],
                files[cname],
                TIMES,
                real_bpp=case["real_bpp"],
                annotation=case.get("annotation", b""),
            )
        for reader in ("pims", "pycine", "pycine-lite", "cine-handler", "cinereader"):
            if reader not in paths:
                table[reader] = {"not_tested": "no --path given"}
                continue
            table[reader] = {
                cname: _score(_run_reader(reader, paths[reader], f), cases[cname])
                for cname, f in files.items()
            }
    passing = [
        r
        for r, res in table.items()
        if "not_tested" not in res
        and all(v["pixels"] == "exact" and v["stamps"] == "exact" for v in res.values())
    ]
    record = {
        "benchmark": "cine_readers",
        "cases": list(cases),
        "frame_times_s": TIMES,
        "results": table,
        "readers_exact_on_every_case": passing,
    }
    run.write_json(args.out / "cine_readers.json", record)
    print(json.dumps(record["results"], indent=1))
    print("exact on every case:", passing)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
