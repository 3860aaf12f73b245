"""TIFF stacks and folders (tifffile) and Phantom .cine (pims) through
``analysis.video.iter_raw_frames``, on files with known pixels and times written by the
twin's writers (``sulcus_lab.synth.formats``)."""

from __future__ import annotations

import struct

import numpy as np
import pytest
import tifffile

from analysis.cine import STAMP_TOLERANCE_S, cine_time_stamps
from analysis.errors import ExperimentError
from analysis.folder import first_frame_size
from analysis.video import frame_times, iter_raw_frames, read_frames
from sulcus_lab.synth.formats import write_cine, write_video

TIMES = [100.0, 100.25, 101.5, 130.125]


def _frames(rng, depth: int, colour: bool, n: int = 4) -> list[np.ndarray]:
    """Twin-style (h, w, 3) B, G, R frames; grey ones have equal planes. Rows differ
    (a ramp), so a reader that flips the image fails."""
    top = 2**depth - 1
    dtype = np.uint8 if depth == 8 else np.uint16
    out = []
    for _ in range(n):
        img = rng.integers(0, top + 1, (9, 7, 3))
        img[0] = top  # a saturated top row: orientation and saturation
        if not colour:
            img = np.repeat(img[..., :1], 3, axis=2)
        out.append(img.astype(dtype))
    return out


CASES = [
    pytest.param(8, False, id="8bit-grey"),
    pytest.param(8, True, id="8bit-colour"),
    pytest.param(12, False, id="12bit-grey"),
    pytest.param(16, False, id="16bit-grey"),
    pytest.param(16, True, id="16bit-colour"),
]


@pytest.mark.parametrize("fmt", ["tiff", "tiff-folder", "cine"])
@pytest.mark.parametrize(("depth", "colour"), CASES)
def test_round_trip_exact(tmp_path, fmt, depth, colour):
    frames = _frames(np.random.default_rng(depth + colour), depth, colour)
    name = write_video(frames, tmp_path / "rec", fmt, TIMES)
    got = list(iter_raw_frames(tmp_path / name))
    assert len(got) == len(frames)
    for k, (g, f) in enumerate(zip(got, frames, strict=True)):
        want = f if colour else f[..., 0]
        assert g.dtype == want.dtype, f"frame {k}"
        np.testing.assert_array_equal(g, want, err_msg=f"{fmt} frame {k}")
    assert first_frame_size(tmp_path / name) == (7, 9)


@pytest.mark.parametrize("fmt", ["tiff", "cine"])
def test_twelve_bit_saturation_needs_its_level(tmp_path, fmt):
    """A 12-bit record in 16-bit words saturates at 4095: flagged with
    saturation_level = 4095, not with the type's maximum."""
    frames = _frames(np.random.default_rng(5), 12, False, n=1)
    name = write_video(frames, tmp_path / "rec", fmt, TIMES[:1])
    at_level = next(read_frames(tmp_path / name, saturation_level=4095))
    assert at_level.saturated[0].all()
    np.testing.assert_array_equal(at_level.saturated, frames[0][..., 0] >= 4095)
    default = next(read_frames(tmp_path / name))
    assert not default.saturated.any()


def test_cine_time_stamps_exact(tmp_path):
    frames = _frames(np.random.default_rng(1), 8, False)
    write_cine(frames, tmp_path / "a.cine", TIMES)
    np.testing.assert_allclose(
        cine_time_stamps(tmp_path / "a.cine"), np.subtract(TIMES, TIMES[0]), atol=1e-9
    )


def test_cine_annotation_is_skipped(tmp_path):
    """A camera's per-frame annotation lies between the frame's size words and its
    pixels; a reader must skip it by its size."""
    frames = _frames(np.random.default_rng(2), 16, False)
    write_cine(frames, tmp_path / "a.cine", TIMES, annotation=b"PHANTOM v2640 #17")
    got = list(iter_raw_frames(tmp_path / "a.cine"))
    np.testing.assert_array_equal(got[2], frames[2][..., 0])


def _frames_csv(path, times):
    path.write_text(
        "frame,time_s\n" + "".join(f"{k},{t:.3f}\n" for k, t in enumerate(times))
    )
    return path


def test_cine_stamps_checked_against_frames_file(tmp_path):
    frames = _frames(np.random.default_rng(3), 8, False)
    cine = tmp_path / "caustic.cine"
    write_cine(frames, cine, TIMES)
    # the experiment clock may start anywhere: only the intervals are compared
    shifted = [t - 90.0 for t in TIMES]
    ok = frame_times(
        4, frames_csv=_frames_csv(tmp_path / "f.csv", shifted), source=cine
    )
    np.testing.assert_allclose(ok, shifted)
    wrong = list(shifted)
    wrong[2] += 10 * STAMP_TOLERANCE_S
    with pytest.raises(ExperimentError, match=r"frame 2's own time stamp .* f\.csv"):
        frame_times(4, frames_csv=_frames_csv(tmp_path / "f.csv", wrong), source=cine)


def test_cine_stamps_win_over_nominal_fps(tmp_path):
    """Uneven frame times (a caustic camera triggered per step) come from the file,
    not from start_time_s + k / fps."""
    frames = _frames(np.random.default_rng(4), 8, False)
    write_cine(frames, tmp_path / "h.cine", TIMES)
    t = frame_times(4, fps=4.0, start_time_s=7.0, source=tmp_path / "h.cine")
    np.testing.assert_allclose(t, 7.0 + np.subtract(TIMES, TIMES[0]), atol=1e-9)


def test_not_a_cine_is_an_error_naming_the_file(tmp_path):
    bad = tmp_path / "x.cine"
    bad.write_bytes(b"CI" + bytes(30))
    with pytest.raises(ExperimentError, match=r"x\.cine: not a readable Phantom cine"):
        list(iter_raw_frames(bad))


def test_packed_bits_refused(tmp_path):
    """A file whose frames are not byte-aligned (here: 6 bits per pixel claimed by
    the image size) is refused with a message, not decoded into noise."""
    frames = _frames(np.random.default_rng(6), 8, False, n=1)
    path = tmp_path / "p.cine"
    write_cine(frames, path, TIMES[:1])
    raw = bytearray(path.read_bytes())
    (offsets,) = struct.unpack_from("<I", raw, 32)  # OffImageOffsets
    (first,) = struct.unpack_from("<q", raw, offsets)
    struct.pack_into("<I", raw, first + 4, 9 * 7 * 6 // 8)
    path.write_bytes(bytes(raw))
    with pytest.raises(ExperimentError, match=r"cannot decode frame 0"):
        list(iter_raw_frames(path))


def test_tiff_of_floats_is_refused(tmp_path):
    tifffile.imwrite(
        tmp_path / "f.tif", np.zeros((2, 4, 4), np.float32), photometric="minisblack"
    )
    with pytest.raises(ExperimentError, match=r"f\.tif: TIFF pixel type float32"):
        list(iter_raw_frames(tmp_path / "f.tif"))


def test_not_a_tiff_is_an_error(tmp_path):
    (tmp_path / "n.tif").write_text("not a tiff")
    with pytest.raises(ExperimentError, match=r"n\.tif: not a readable TIFF file"):
        list(iter_raw_frames(tmp_path / "n.tif"))


def test_tiff_folder_order_and_gaps(tmp_path):
    """Frames of a folder are ordered by the number in their names (not padded
    here), and a missing number is an error, as for PNG folders."""
    folder = tmp_path / "rec"
    folder.mkdir()
    for k in (0, 1, 2, 10, 3, 4, 5, 6, 7, 8, 9):
        tifffile.imwrite(folder / f"img{k}.tiff", np.full((3, 3), k, np.uint16))
    got = [int(f[0, 0]) for f in iter_raw_frames(folder)]
    assert got == list(range(11))
    (folder / "img5.tiff").unlink()
    with pytest.raises(ExperimentError, match=r"frame number 5 is missing"):
        list(iter_raw_frames(folder))


def test_tiff_folder_with_a_stack_inside_is_refused(tmp_path):
    folder = tmp_path / "rec"
    folder.mkdir()
    tifffile.imwrite(
        folder / "f0.tif", np.zeros((2, 5, 5), np.uint8), photometric="minisblack"
    )
    with pytest.raises(ExperimentError, match=r"f0\.tif: .* several pages"):
        list(iter_raw_frames(folder))
