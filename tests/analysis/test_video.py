"""Reading camera records: codecs, bit depth, channels, gamma, saturation, bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from synthetic_video import write_pngs, write_video

from analysis.errors import ExperimentError
from analysis.video import (
    count_frames,
    frame_times,
    iter_raw_frames,
    numbered_pngs,
    read_frames,
)

RNG_SEED = 20100304


def _ramp_frames(n: int, shape=(40, 56), dtype=np.uint8, colour=False) -> list:
    """Frames with a distinct smooth pattern each (codec-friendly), known values."""
    h, w = shape
    v, u = np.mgrid[0:h, 0:w]
    top = np.iinfo(dtype).max
    frames = []
    for k in range(n):
        base = 0.15 + 0.6 * (u / (w - 1)) * (0.5 + 0.5 * v / (h - 1)) + 0.02 * k
        if colour:
            planes = [base * 0.5, base, np.clip(1.1 - base, 0, 1)]  # B, G, R
            img = np.stack(planes, axis=-1)
        else:
            img = base
        frames.append(np.round(np.clip(img, 0, 1) * top).astype(dtype))
    return frames


@pytest.mark.parametrize(
    ("fourcc", "suffix", "tol"),
    [
        ("FFV1", ".avi", 0),
        ("MJPG", ".avi", 6),
        ("XVID", ".avi", 8),
        ("mp4v", ".mp4", 8),
    ],
    ids=["ffv1-avi", "mjpg-avi", "xvid-avi", "mp4v-mp4"],
)
def test_codecs_decode_every_frame(tmp_path, fourcc, suffix, tol):
    frames = _ramp_frames(7)
    path = write_video(tmp_path / f"rec{suffix}", frames, fourcc)
    decoded = [f.intensity for f in read_frames(path)]
    assert len(decoded) == 7
    assert count_frames(path) == 7
    for want, got in zip(frames, decoded, strict=True):
        np.testing.assert_allclose(got * 255, want, atol=tol + 1e-4)


def test_16bit_png_sequence_keeps_depth(tmp_path):
    frames = _ramp_frames(4, dtype=np.uint16)
    assert max(int(f.max()) for f in frames) > 255
    folder = write_pngs(tmp_path / "caustic", frames)
    raw = list(iter_raw_frames(folder))
    assert all(r.dtype == np.uint16 for r in raw)
    got = [f.intensity for f in read_frames(folder)]
    for want, g in zip(frames, got, strict=True):
        np.testing.assert_allclose(g, want / 65535.0, rtol=1e-6)


def test_16bit_ffv1_keeps_depth(tmp_path):
    frames = _ramp_frames(3, dtype=np.uint16)
    path = write_video(tmp_path / "rec16.avi", frames, "FFV1")
    raw = list(iter_raw_frames(path))
    assert [r.dtype for r in raw] == [np.uint16] * 3
    for want, got in zip(frames, raw, strict=True):
        np.testing.assert_array_equal(got, want)


def test_png_order_is_lexicographic(tmp_path):
    frames = _ramp_frames(12)
    folder = write_pngs(tmp_path / "seq", frames)
    got = list(iter_raw_frames(folder))
    for want, g in zip(frames, got, strict=True):
        np.testing.assert_array_equal(g, want)


def _write_named(folder, names, frames):
    folder.mkdir()
    for name, f in zip(names, frames, strict=True):
        assert cv2.imwrite(str(folder / name), f)
    return folder


def test_unpadded_png_names_are_ordered_by_their_number(tmp_path):
    # frame_0 ... frame_72: as text, frame_10 would come after frame_1
    frames = [np.full((8, 10), 3 * k, np.uint8) for k in range(73)]  # distinct
    names = [f"frame_{k}.png" for k in range(73)]
    folder = _write_named(tmp_path / "seq", names, frames)
    assert [p.name for p in numbered_pngs(folder)] == names
    got = list(iter_raw_frames(folder))
    assert len(got) == 73
    for k, (want, g) in enumerate(zip(frames, got, strict=True)):
        np.testing.assert_array_equal(g, want, err_msg=f"frame {k}")


@pytest.mark.parametrize(
    ("names", "match"),
    [
        (["frame_0.png", "frame_1.png", "frame_01.png"], "same number 1"),
        (["frame_0.png", "frame_1.png", "cover.png"], "cover.png has no number"),
        (["frame_0.png", "frame_1.png", "frame_3.png"], "frame number 2 is missing"),
        (["a_0.png", "a_1.png", "b_2.png"], "2 patterns"),
    ],
    ids=["duplicate", "no-number", "gap", "two-patterns"],
)
def test_ambiguous_png_numbering_is_refused(tmp_path, names, match):
    folder = _write_named(tmp_path / "seq", names, _ramp_frames(len(names)))
    with pytest.raises(ExperimentError, match=match):
        list(iter_raw_frames(folder))
    with pytest.raises(ExperimentError, match=str(folder)):
        numbered_pngs(folder)


@pytest.mark.parametrize(
    "container", ["png", "png16", "ffv1"], ids=["png", "png-16bit", "ffv1-avi"]
)
@pytest.mark.parametrize("channel", ["red", "green", "blue", "luminance"])
def test_colour_channels(tmp_path, container, channel):
    dtype = np.uint16 if container == "png16" else np.uint8
    frames = _ramp_frames(2, colour=True, dtype=dtype)
    if container.startswith("png"):
        path = write_pngs(tmp_path / "seq", frames)
    else:
        path = write_video(tmp_path / "rec.avi", frames, "FFV1")
    got = next(read_frames(path, channel=channel)).intensity
    bgr = frames[0] / float(np.iinfo(dtype).max)
    want = {
        "blue": bgr[..., 0],
        "green": bgr[..., 1],
        "red": bgr[..., 2],
        "luminance": bgr @ np.array([0.0722, 0.7152, 0.2126]),
    }[channel]
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("container", ["png", "mjpg"], ids=["grey-png", "grey-mjpg"])
def test_colour_channel_of_grey_record_is_an_error(tmp_path, container):
    frames = _ramp_frames(2)
    if container == "png":
        path = write_pngs(tmp_path / "seq", frames)
    else:
        path = write_video(tmp_path / "grey.avi", frames, "MJPG")
    with pytest.raises(ExperimentError, match=r"channel 'red' does not exist.*grey"):
        next(read_frames(path, channel="red"))


def test_unknown_channel(tmp_path):
    path = write_pngs(tmp_path / "seq", _ramp_frames(1))
    with pytest.raises(ExperimentError, match="'infrared' is not one of"):
        next(read_frames(path, channel="infrared"))


@pytest.mark.parametrize("gamma", [1.0, 2.2, 0.45], ids=["g1", "g2.2", "g0.45"])
def test_gamma_linearization(tmp_path, gamma):
    frames = _ramp_frames(1)
    path = write_pngs(tmp_path / "seq", frames)
    got = next(read_frames(path, gamma=gamma)).intensity
    np.testing.assert_allclose(got, (frames[0] / 255.0) ** gamma, rtol=1e-5)


@pytest.mark.parametrize(
    ("dtype", "level"),
    [(np.uint8, None), (np.uint8, 200), (np.uint16, None), (np.uint16, 40000)],
    ids=["8bit-default", "8bit-200", "16bit-default", "16bit-40000"],
)
def test_saturated_frame(tmp_path, dtype, level):
    frame = _ramp_frames(1, dtype=dtype)[0]
    top = np.iinfo(dtype).max
    frame[10:14, 20:30] = top
    path = write_pngs(tmp_path / "seq", [frame])
    f = next(read_frames(path, saturation_level=level))
    want = frame >= (top if level is None else level)
    np.testing.assert_array_equal(f.saturated, want)
    assert f.saturated[10:14, 20:30].all()


def test_missing_file(tmp_path):
    with pytest.raises(ExperimentError, match="caustic.avi: file not found"):
        next(read_frames(tmp_path / "caustic.avi"))


def test_corrupt_video(tmp_path):
    path = tmp_path / "caustic.avi"
    path.write_bytes(np.random.default_rng(RNG_SEED).bytes(5000))
    with pytest.raises(ExperimentError, match=r"caustic.avi.*read 0 frames"):
        next(read_frames(path))


def test_undecodable_png(tmp_path):
    folder = write_pngs(tmp_path / "seq", _ramp_frames(2))
    (folder / "frame_00001.png").write_bytes(b"not a png")
    with pytest.raises(ExperimentError, match="frame_00001.png: cannot decode"):
        list(read_frames(folder))


def test_frames_of_different_sizes(tmp_path):
    frames = _ramp_frames(3)
    frames[2] = frames[2][:-4]
    folder = write_pngs(tmp_path / "seq", frames)
    with pytest.raises(ExperimentError, match=r"frame 2 is 56x36 px.*frame 0 is 56x40"):
        list(read_frames(folder))


def test_truncated_video_against_frames_csv(tmp_path):
    frames = _ramp_frames(30)
    path = write_video(tmp_path / "caustic.avi", frames, "MJPG")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    n = count_frames(path)
    assert 0 < n < 30
    csv = tmp_path / "caustic_frames.csv"
    csv.write_text("frame,time_s\n" + "".join(f"{k},{10.0 * k}\n" for k in range(30)))
    with pytest.raises(ExperimentError, match=rf"decoded only {n} frames.* lists 30"):
        frame_times(n, frames_csv=csv, source=path)


def test_frame_times_from_csv_and_fps(tmp_path):
    csv = tmp_path / "frames.csv"
    csv.write_text("frame,time_s\n0,1.5\n1,2.75\n2,4.0\n")
    np.testing.assert_allclose(frame_times(3, frames_csv=csv), [1.5, 2.75, 4.0])
    np.testing.assert_allclose(
        frame_times(4, fps=0.02, start_time_s=10.0), [10.0, 60.0, 110.0, 160.0]
    )
    with pytest.raises(ExperimentError, match="no frame times"):
        frame_times(3)
    with pytest.raises(ExperimentError, match="fps must be positive"):
        frame_times(3, fps=0.0, start_time_s=0.0)
