"""experiment.toml parsing: values, defaults and the message of each bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from analysis.config import (
    Camera,
    check_raster_line,
    load_experiment,
    parse_experiment,
)
from analysis.errors import ExperimentError

SAMPLE = Path(__file__).resolve().parents[2] / "sulcus_lab" / "data" / "sample-a"

MINIMAL = """\
name = "t"
clock = "s"

[sample]
length_mm = 36.0
width_mm = 26.0
thickness_mm = 4.0
refractive_index = 1.41

[protocol]
step_mm = 0.2
dwell_s = 50.0
"""

CAMERA = """
[camera]
file = "caustic.avi"
mm_per_px = 0.15
raster_line_px = [[20, 120], [300, 120]]
axis_px = [160, 120]
screen_distance_mm = 150.0
"""


def write(tmp_path: Path, text: str) -> Path:
    (tmp_path / "experiment.toml").write_text(text)
    return tmp_path


def message(tmp_path: Path, text: str) -> str:
    with pytest.raises(ExperimentError) as exc:
        load_experiment(write(tmp_path, text))
    return str(exc.value)


def test_sample_a_values_and_types():
    exp = load_experiment(SAMPLE)
    assert exp.name == "sample-a (synthetic)"
    assert exp.protocol.step_mm == 0.2 and exp.protocol.dwell_s == 50.0
    assert exp.force.file == "force.csv.gz" and exp.force.window_s == 1.0
    assert exp.camera.raster_line_px == ((20.0, 120.0), (300.0, 120.0))
    assert exp.camera.axis_px == (160.0, 120.0)
    assert exp.camera.frames_file == "caustic_frames.csv"
    assert exp.highspeed.start_time_s == 761.6988
    assert exp.highspeed.channel == "luminance"  # defaults to camera.channel
    assert exp.beads.scar_direction == "vertical"
    assert exp.sample.refractive_index == 1.41
    assert exp.root == SAMPLE.resolve()


def test_defaults_of_optional_keys(tmp_path):
    text = MINIMAL + '\n[force]\nfile = "force.csv"\n' + CAMERA + "fps = 0.5\n"
    text += "start_time_s = 3.0\n"
    exp = load_experiment(write(tmp_path, text))
    assert exp.force.window_s == 1.0
    cam = exp.camera
    assert (cam.channel, cam.gamma, cam.saturation_level) == ("luminance", 1.0, None)
    assert cam.fps == 0.5 and cam.start_time_s == 3.0 and cam.frames_file is None
    assert exp.laser is None and exp.highspeed is None and exp.beads is None
    assert exp.sample.material is None and exp.sample.shear_modulus_kPa is None


def test_highspeed_channel_defaults_to_camera_channel(tmp_path):
    text = MINIMAL + CAMERA + 'frames_file = "f.csv"\nchannel = "green"\n'
    text += '\n[highspeed]\nfile = "h.avi"\nfps = 50.0\nstart_time_s = 1.0\n'
    text += "mm_per_px = 0.2\n"
    assert load_experiment(write(tmp_path, text)).highspeed.channel == "green"


def test_unknown_key_names_it_and_suggests(tmp_path):
    msg = message(tmp_path, MINIMAL.replace("step_mm", "step_um"))
    assert "unknown key [protocol] step_um = 0.2" in msg
    assert "did you mean 'step_mm'?" in msg
    assert "experiment.toml" in msg


def test_unknown_section_suggests(tmp_path):
    msg = message(tmp_path, MINIMAL + '\n[camrea]\nfile = "x"\n')
    assert "unknown section [camrea]" in msg and "did you mean 'camera'?" in msg


def test_missing_required_key(tmp_path):
    msg = message(tmp_path, MINIMAL.replace("dwell_s = 50.0\n", ""))
    assert "missing required key [protocol] dwell_s (expected a positive number)" in msg


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            "step_mm = 0.2",
            "step_mm = -0.2",
            "[protocol] step_mm = -0.2: expected a positive number",
        ),
        ("step_mm = 0.2", "step_mm = 0", "[protocol] step_mm = 0: expected a positive"),
        (
            "step_mm = 0.2",
            'step_mm = "0.2"',
            '[protocol] step_mm = "0.2": expected a positive number',
        ),
        (
            "step_mm = 0.2",
            "step_mm = true",
            "[protocol] step_mm = True: expected a positive number",
        ),
        ('clock = "s"', 'clock = "ms"', 'clock = "ms": expected the string "s"'),
        ('name = "t"', "name = 3", "name = 3: expected a string"),
        (
            "refractive_index = 1.41",
            "refractive_index = 0.9",
            "[sample] refractive_index = 0.9: expected a number >= 1",
        ),
    ],
    ids=["negative", "zero", "string", "bool", "clock", "name-type", "index"],
)
def test_bad_value_message(tmp_path, old, new, expected):
    assert expected in message(tmp_path, MINIMAL.replace(old, new))


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        (
            'channel = "purple"',
            'channel = "purple": expected one of "luminance", "red", "green", "blue"',
        ),
        ("raster_line_px = [[1, 2]]", "raster_line_px = [[1, 2]]: expected two [u, v]"),
        ("raster_line_px = [[1, 2], [1, 2]]", "that differ"),
        ("axis_px = [1]", "axis_px = [1]: expected a [u, v] pair of numbers"),
    ],
    ids=["channel", "line-one-point", "line-zero-length", "axis"],
)
def test_bad_camera_value(tmp_path, line, expected):
    key = line.split(" = ")[0]
    cam = "\n".join(ln for ln in CAMERA.splitlines() if not ln.startswith(key))
    text = MINIMAL + cam + "\n" + line + '\nframes_file = "f.csv"\n'
    assert expected in message(tmp_path, text)


def test_camera_needs_frame_times(tmp_path):
    assert "[camera] needs frame times" in message(tmp_path, MINIMAL + CAMERA)
    msg = message(tmp_path, MINIMAL + CAMERA + "fps = 2.0\n")
    assert "[camera] fps = 2.0 needs start_time_s" in msg


def test_section_required_when_its_file_is_present(tmp_path):
    (tmp_path / "beads.png").write_bytes(b"")
    msg = message(tmp_path, MINIMAL)
    assert "missing section [beads]: required because beads.png is in the folder" in msg


def test_missing_required_section(tmp_path):
    msg = message(tmp_path, MINIMAL.split("[protocol]")[0])
    assert "missing required section [protocol]" in msg


def test_every_problem_is_collected(tmp_path):
    text = MINIMAL.replace("step_mm = 0.2", "step_um = 0.2").replace(
        "width_mm = 26.0", "width_mm = -1"
    )
    exp, problems = parse_experiment(write(tmp_path, text))
    assert exp is None
    texts = [str(p) for p in problems]
    assert len(texts) == 3, texts  # unknown key, missing step_mm, negative width
    with pytest.raises(ExperimentError, match="3 problems"):
        load_experiment(tmp_path)


def test_invalid_toml_and_missing_file(tmp_path):
    assert "not valid TOML" in message(tmp_path, "name = \n")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ExperimentError, match="missing: every experiment folder"):
        load_experiment(empty)
    with pytest.raises(ExperimentError, match="no such experiment folder"):
        load_experiment(tmp_path / "nowhere")


def test_sample_folder_copy_parses(tmp_path):
    dst = tmp_path / "a"
    shutil.copytree(SAMPLE, dst)
    assert load_experiment(dst).root == dst.resolve()


def _camera(line):
    return Camera(
        file="caustic.avi",
        mm_per_px=0.15,
        raster_line_px=line,
        axis_px=(160.0, 120.0),
        screen_distance_mm=150.0,
    )


@pytest.mark.parametrize(
    "line",
    [((0.0, 0.0), (319.0, 239.0)), ((319.0, 0.0), (0.0, 239.0))],
    ids=["corners-tl-br", "corners-tr-bl"],
)
def test_raster_line_on_the_frame_corners_passes(line):
    """The outermost pixel centres are inside: no problem, and one pixel further
    out is reported (the boundary is exactly ``width - 1``)."""
    assert check_raster_line(_camera(line), 320, 240) is None
    with pytest.raises(ExperimentError, match="raster_line_px"):
        check_raster_line(_camera(line), 319, 239)


@pytest.mark.parametrize(
    ("line", "bad"),
    [
        (((20.0, 120.0), (320.0, 120.0)), "raster_line_px[1] = [320, 120]"),
        (((-1.0, 120.0), (300.0, 120.0)), "raster_line_px[0] = [-1, 120]"),
        (((20.0, 240.0), (300.0, 120.0)), "raster_line_px[0] = [20, 240]"),
    ],
    ids=["u-too-large", "u-negative", "v-too-large"],
)
def test_raster_line_outside_the_frame(line, bad):
    with pytest.raises(ExperimentError) as exc:
        check_raster_line(_camera(line), 320, 240)
    msg = str(exc.value)
    assert bad in msg and "outside the 320x240 frame of caustic.avi" in msg
    assert "expected 0 <= u <= 319 and 0 <= v <= 239" in msg


def test_validate_checks_the_raster_line_while_other_keys_are_bad(tmp_path):
    from analysis.folder import validate_folder

    dst = tmp_path / "a"
    shutil.copytree(SAMPLE, dst)
    toml = (dst / "experiment.toml").read_text()
    toml = toml.replace("step_mm", "step_um").replace("[300, 120]", "[330, 120]")
    (dst / "experiment.toml").write_text(toml)
    report = validate_folder(dst)
    msgs = [p.message for p in report.errors]
    assert len(msgs) == 3, msgs
    assert any(
        "raster_line_px[1] = [330, 120] lies outside the 320x240" in m for m in msgs
    )
