"""A twin folder in each of a lab's own formats (TIFF stack, TIFF folder, Phantom
.cine; Instron and ZwickRoell force exports) processes to the same events as its
AVI/CSV twin: same seed, same rendered frames and samples, another container.

Both cameras write FFV1 (lossless) in the AVI twin, so its frames equal the TIFF and
cine ones bit for bit and every number of the video stages must agree exactly; the
force exports carry the CSV's values through unit conversions (kN, lbf, in, ms), so
the force numbers agree to rounding (1e-9 relative).
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.synth.twin import SynthParams, make_twin

pytestmark = pytest.mark.slow


def _params(**changes) -> SynthParams:
    p = SynthParams.quick(n_cycles=1, write_beads=False)
    return dataclasses.replace(
        p,
        camera=dataclasses.replace(p.camera, codec="FFV1"),
        highspeed=dataclasses.replace(p.highspeed, codec="FFV1"),
        **changes,
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("avi") / "exp"
    truth = make_twin(folder, params=_params(), seed=5)
    return truth, process_folder(folder, progress=False, say=lambda m: None).summary


def _close(a, b, path=""):
    """Equal structures; floats within 1e-9 relative."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{k}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.mark.parametrize(
    ("video", "force"),
    [
        ("tiff", "csv"),
        ("tiff-folder", "csv"),
        ("cine", "csv"),
        ("avi", "instron"),
        ("avi", "zwick"),
    ],
)
def test_same_events_as_the_avi_csv_twin(tmp_path, reference, video, force):
    truth_ref, ref = reference
    folder = tmp_path / "exp"
    truth = make_twin(
        folder, params=_params(video_format=video, force_format=force), seed=5
    )
    assert truth["summary"] == truth_ref["summary"]  # the same lab and answers
    got = process_folder(folder, progress=False, say=lambda m: None).summary
    assert [c["sulcus_event"] is not None for c in got["cycles"]] == [True]
    if force == "csv":  # the same bits: the same numbers
        assert got["cycles"] == ref["cycles"]
        assert got["force"] == ref["force"]
    else:
        _close(got["cycles"], ref["cycles"])
    strip = ("file",)
    for stage in ("caustic", "highspeed"):
        a = {k: v for k, v in got[stage].items() if k not in strip}
        b = {k: v for k, v in ref[stage].items() if k not in strip}
        assert a == b, stage
    name = {"tiff": "caustic.tif", "tiff-folder": "caustic", "cine": "caustic.cine"}
    assert got["caustic"]["file"] == name.get(video, "caustic.avi")
