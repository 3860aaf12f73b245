"""Property (issue 22): whatever output path is asked for, relative to an
experiment folder, ``process`` leaves every raw file's bytes as they were.

The paths are drawn from the names around a small experiment folder (its inputs, a
PNG record folder, a raw sub-folder, a sibling folder, a symbolic link to it, a
previous output of ``process``, a synthetic experiment folder of ``synth`` (marked,
but not by ``process``), ``.`` and ``..``), up to five components deep, so that
they land on, above, inside and beside the inputs. Each example starts from the same
state (everything the previous one wrote is removed, the previous output put back)
and either succeeds (exit 0, a marked output that is not an input and holds none)
or is refused (exit 2, one line naming the path); the raw files are compared byte
for byte after each. The folder has no force log, so an accepted run is cheap (its
analyses are skipped; it still writes results.h5, summary.json and log.txt).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import struct
import zlib
from pathlib import Path

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from sulcus_lab.cli.app import main
from sulcus_lab.io.output_path import MARKER, is_project_output, write_marker

TOML = """\
name = "property"
clock = "s"

[sample]
length_mm = 36.0
width_mm = 26.0
thickness_mm = 4.0
refractive_index = 1.41

[protocol]
step_mm = 0.2
dwell_s = 50.0

[laser]
profile_file = "laser_profile.csv"

[camera]
file = "caustic"
frames_file = "caustic_frames.csv"
mm_per_px = 0.15
raster_line_px = [[0, 1], [3, 1]]
axis_px = [2, 1]
screen_distance_mm = 150.0
"""

#: names the drawn paths are made of
PARTS = (
    ".",
    "..",
    "exp",
    "lab",
    "processed",
    "new",
    "caustic",
    "frame_0.png",
    "experiment.toml",
    "laser_profile.csv",
    "caustic_frames.csv",
    "notes",
    "lab-book.txt",
    "link",
    "sibling",
    "twin",
)


def _png(path: Path) -> None:
    """A 4x3 grey 8-bit PNG."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    rows = b"".join(b"\x00" + bytes([10, 20, 30, 40]) for _ in range(3))
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", 4, 3, 8, 0, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(rows))
        + chunk(b"IEND", b"")
    )


def make_lab(lab: Path) -> Path:
    """``lab/exp`` (the experiment), ``lab/sibling`` (another raw folder) and
    ``lab/link`` (a symbolic link to ``exp``)."""
    exp = lab / "exp"
    (exp / "caustic").mkdir(parents=True)
    (exp / "experiment.toml").write_text(TOML)
    (exp / "laser_profile.csv").write_text("x_mm,intensity\n-1,0.5\n0,1\n1,0.5\n")
    (exp / "caustic_frames.csv").write_text("frame,time_s\n0,1.0\n1,2.0\n")
    for k in range(2):
        _png(exp / "caustic" / f"frame_{k}.png")
    (exp / "notes").mkdir()
    (exp / "notes" / "lab-book.txt").write_text("raw notes\n")
    (lab / "sibling").mkdir()
    (lab / "sibling" / "data.bin").write_bytes(os.urandom(64))
    (lab / "link").symlink_to(exp)
    # a synthetic experiment folder of `synth`: marked, but not process's to replace
    (lab / "twin").mkdir()
    (lab / "twin" / "force.csv").write_text("time_s,force_N,gap_mm\n0,0,15\n")
    write_marker(lab / "twin", "sulcus-lab synth --out twin")
    return exp


def raw_state(lab: Path) -> dict[str, str | None]:
    """Every raw path below ``lab`` (previous outputs excluded): a file's SHA-256,
    None for a folder, the target for a link."""
    state: dict[str, str | None] = {}
    for p in sorted(lab.rglob("*")):
        rel = p.relative_to(lab)
        if rel.parts[:2] == ("exp", "processed"):
            continue
        if p.is_symlink():
            state[str(rel)] = "-> " + os.readlink(p)
        elif p.is_file():
            state[str(rel)] = hashlib.sha256(p.read_bytes()).hexdigest()
        else:
            state[str(rel)] = None
    return state


def restore(lab: Path, raw: dict[str, str | None]) -> None:
    """Remove everything below ``lab`` that is not raw; put back the previous
    output ``exp/processed`` (a marked folder)."""
    for p in sorted(lab.rglob("*"), key=lambda q: -len(q.parts)):
        if str(p.relative_to(lab)) in raw:
            continue
        if p.is_symlink() or p.is_file():
            p.unlink()
        elif p.is_dir():
            shutil.rmtree(p)
    previous = lab / "exp" / "processed"
    previous.mkdir()
    (previous / "summary.json").write_text("{}\n")
    write_marker(previous, "sulcus-lab process exp", kind="process")


def test_no_output_path_changes_a_raw_file(tmp_path, capsys):
    lab = tmp_path / "lab"
    exp = make_lab(lab)
    raw = raw_state(lab)
    inputs = [exp, *(p for p in exp.rglob("*") if "notes" not in p.parts)]
    real_inputs = {Path(os.path.realpath(p)) for p in inputs}
    outcomes = {0: 0, 2: 0}

    @settings(
        max_examples=200,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture],
    )
    @given(st.lists(st.sampled_from(PARTS), min_size=0, max_size=5))
    def check(parts: list[str]) -> None:
        restore(lab, raw)
        out = os.path.join(str(exp), *parts) if parts else str(exp)
        code = main(["-q", "process", str(exp), "--out", out, "--no-progress"])
        err = capsys.readouterr().err
        now = raw_state(lab)
        changed = {k: now.get(k, "missing") for k in raw if now.get(k, "?") != raw[k]}
        assert not changed, f"--out {out} changed the raw data: {changed}"
        assert code in outcomes, (out, code, err)
        outcomes[code] += 1
        event("accepted" if code == 0 else "refused")  # --hypothesis-show-statistics
        if code == 2:
            lines = [ln for ln in err.splitlines() if " error: " in ln]
            assert len(lines) == 1 and f"--out {Path(out)}" in lines[0], err
            return
        written = Path(os.path.realpath(out))
        assert is_project_output(written) and (written / "summary.json").is_file()
        assert written not in real_inputs
        assert not any(written in p.parents for p in real_inputs), out
        assert (written / MARKER).is_file()

    check()
    # the drawn paths exercise both answers
    assert outcomes[0] >= 20 and outcomes[2] >= 20, outcomes
