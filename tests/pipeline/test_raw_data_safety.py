"""Issue 22: a lab's raw data is never lost and no answer is silently wrong.

Each numbered case of the issue, on copies of the bundled sample-a (or a tiny
folder where a whole run is needed): exit status 2 naming the cause, or the right
answer with a warning, and the raw folder byte-identical afterwards.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import stat
from pathlib import Path

import h5py
import pytest

from sulcus_lab.cli.app import main
from sulcus_lab.io.output_path import MARKER

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a"
STRIP = ROOT / "sulcus_lab" / "data" / "strip-1e-11" / "branches.h5"

TINY_TOML = """\
name = "tiny"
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


def digest(folder: Path) -> dict[str, str]:
    """SHA-256 of every file below ``folder`` (the raw data)."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def copy_sample(tmp_path: Path, name: str = "exp") -> Path:
    dst = tmp_path / name
    shutil.copytree(SAMPLE, dst)
    for p in [dst, *dst.rglob("*")]:  # the bundled copy may be read-only
        p.chmod(p.stat().st_mode | stat.S_IWUSR)
    return dst


def run(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------- case 1: --out
@pytest.mark.parametrize(
    "out, why",
    [
        (".", "is an input of this run"),
        ("..", "contains the input"),
        ("../exp/../exp", "is an input of this run"),
        ("force.csv.gz", "is an input of this run"),
        ("experiment.toml", "is an input of this run"),
        ("caustic_frames.csv", "is an input of this run"),
        ("highspeed.avi/x", "lies inside the input"),
        ("../link", "is an input of this run"),  # a symbolic link to DIR
        ("../notes", "did not write (no .sulcus-lab-output marker"),
        ("../a-file", "is a file"),
    ],
)
def test_an_output_on_or_around_the_inputs_is_refused(tmp_path, capsys, out, why):
    exp = copy_sample(tmp_path / "x")
    (tmp_path / "x" / "link").symlink_to(exp)
    (tmp_path / "x" / "notes").mkdir()
    (tmp_path / "x" / "notes" / "lab-book.txt").write_text("raw notes\n")
    (tmp_path / "x" / "a-file").write_text("raw\n")
    before = digest(tmp_path / "x")
    target = str(exp / out)
    code, _, err = run(capsys, ["process", str(exp), "--out", target])
    assert code == 2, err
    assert f"--out {target}" in err and why in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert digest(tmp_path / "x") == before
    assert sorted(p.name for p in (tmp_path / "x").iterdir()) == [
        "a-file",
        "exp",
        "link",
        "notes",
    ]  # no temporary folder or probe left behind


def tiny_folder(tmp_path: Path) -> Path:
    exp = tmp_path / "tiny"
    exp.mkdir(parents=True)
    (exp / "experiment.toml").write_text(TINY_TOML)
    return exp


def test_a_marked_output_is_replaced_and_an_unmarked_one_is_not(tmp_path, capsys):
    exp = tiny_folder(tmp_path)
    out = tmp_path / "out"
    assert run(capsys, ["process", str(exp), "--out", str(out)])[0] == 0
    marker = json.loads((out / MARKER).read_text())
    assert marker["tool"] == "sulcus-lab" and marker["kind"] == "process"
    assert "process" in marker["command"]
    (out / "stale.txt").write_text("from an older run")
    assert run(capsys, ["process", str(exp), "--out", str(out)])[0] == 0
    assert not (out / "stale.txt").exists()  # a previous output: replaced whole
    (out / MARKER).unlink()
    code, _, err = run(capsys, ["process", str(exp), "--out", str(out)])
    assert code == 2 and f"--out {out}: is a folder that sulcus-lab did not" in err
    assert (out / "summary.json").exists()  # left alone


def test_process_does_not_replace_another_command_s_output(tmp_path, capsys):
    # a synthetic experiment folder written by `synth` is raw data to `process`
    from sulcus_lab.io.atomic import atomic_dir

    exp = tiny_folder(tmp_path)
    twin = tmp_path / "twin"
    with atomic_dir(twin, command="sulcus-lab synth --out twin") as tmp:
        (tmp / "force.csv").write_text("time_s,force_N,gap_mm\n")
    before = digest(twin)
    code, _, err = run(capsys, ["process", str(exp), "--out", str(twin)])
    assert code == 2 and f"--out {twin}: is an output of sulcus-lab but not of " in err
    assert digest(twin) == before


def test_the_default_processed_folder_is_marked_and_replaced(tmp_path, capsys):
    exp = tiny_folder(tmp_path)
    before = digest(exp)
    assert run(capsys, ["process", str(exp)])[0] == 0
    assert (exp / "processed" / MARKER).is_file()
    assert run(capsys, ["process", str(exp)])[0] == 0  # a re-run replaces it
    raw = {k: v for k, v in digest(exp).items() if not k.startswith("processed")}
    assert raw == before


def test_an_unmarked_processed_folder_is_not_replaced(tmp_path, capsys):
    exp = tiny_folder(tmp_path)
    (exp / "processed").mkdir()
    (exp / "processed" / "hand-made.csv").write_text("1,2\n")
    before = digest(exp)
    code, _, err = run(capsys, ["process", str(exp)])
    assert code == 2 and f"{exp / 'processed'}: is a folder that" in err
    assert digest(exp) == before


# -------------------------------------------------- case 2: a truncated record
def truncated_highspeed_folder(tmp_path: Path) -> Path:
    """A folder with only the high-speed record of sample-a, cut after 100 kB."""
    exp = tiny_folder(tmp_path)
    data = (SAMPLE / "highspeed.avi").read_bytes()[:100_000]
    (exp / "highspeed.avi").write_bytes(data)
    toml = (SAMPLE / "experiment.toml").read_text()
    section = toml[toml.index("[highspeed]") : toml.index("[beads]")]
    (exp / "experiment.toml").write_text(TINY_TOML + "\n" + section)
    return exp


def test_a_truncated_video_is_a_problem_in_validate(tmp_path, capsys):
    exp = truncated_highspeed_folder(tmp_path)
    before = digest(exp)
    code, _, err = run(capsys, ["validate", str(exp)])
    assert code == 2
    line = f"error: {exp / 'highspeed.avi'}: decoded 11 frames but the container "
    assert line + "announces 50" in err
    assert digest(exp) == before


def test_a_truncated_video_is_a_warning_in_process_shown_with_q(tmp_path, capsys):
    exp = truncated_highspeed_folder(tmp_path)
    before = digest(exp)
    code, _, err = run(capsys, ["-q", "process", str(exp), "--no-progress"])
    assert code == 0
    warning = (
        f"{exp / 'highspeed.avi'}: decoded 11 frames but the container announces 50"
    )
    assert warning in err
    summary = json.loads((exp / "processed" / "summary.json").read_text())
    assert summary["highspeed"]["n_frames"] == 11
    about = [w for w in summary["warnings"] if "highspeed.avi" in w]
    assert len(about) == 1 and about[0].startswith(warning), summary["warnings"]
    log = (exp / "processed" / "log.txt").read_text()
    assert f" WARNING {warning}" in log
    raw = {k: v for k, v in digest(exp).items() if not k.startswith("processed")}
    assert raw == before


# --------------------------------------------- case 3: validate lists everything
def test_validate_reports_toml_values_and_named_files_together(tmp_path, capsys):
    exp = copy_sample(tmp_path)
    toml = (exp / "experiment.toml").read_text()
    toml = toml.replace('file = "beads.png"', 'file = "bead.png"')
    toml = toml.replace("length_mm = 36.0", "length_mm = -36")
    (exp / "experiment.toml").write_text(toml)
    before = digest(exp)
    code, _, err = run(capsys, ["validate", "--quick", str(exp)])
    assert code == 2
    errors = [ln for ln in err.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 2, err
    assert "[sample] length_mm = -36: expected a positive number" in errors[0]
    assert '[beads] file = "bead.png": no such file' in errors[1]
    assert "the folder has beads.png" in errors[1]
    assert "2 problem(s) found" in err
    assert digest(exp) == before


def test_a_bad_frames_file_line_is_reported_once(tmp_path, capsys):
    exp = copy_sample(tmp_path)
    lines = (exp / "caustic_frames.csv").read_text().splitlines()
    lines[4] = "3,abc"
    (exp / "caustic_frames.csv").write_text("\n".join(lines) + "\n")
    code, _, err = run(capsys, ["validate", str(exp)])
    assert code == 2
    errors = [ln for ln in err.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 1 and "caustic_frames.csv: line 5: non-numeric" in errors[0]
    assert "1 problem(s) found" in err


def test_frame_times_in_ms_fail_validate_as_they_would_fail_process(tmp_path, capsys):
    exp = copy_sample(tmp_path)
    lines = (exp / "caustic_frames.csv").read_text().splitlines()
    rows = [ln.split(",") for ln in lines[1:]]
    ms = [f"{k},{float(t) * 1000:.1f}" for k, t in rows]
    (exp / "caustic_frames.csv").write_text("\n".join([lines[0], *ms]) + "\n")
    before = digest(exp)
    code, _, err = run(capsys, ["validate", "--quick", str(exp)])
    assert code == 2
    assert (
        f"{exp / 'caustic.avi'}: none of the 73 frames lies in a dwell of the force "
        "log (frames at t = 17294 to" in err
    )
    assert "(they fit it when read as ms)" in err
    assert digest(exp) == before


def test_frames_after_the_force_log_are_a_note(tmp_path, capsys):
    # the force log ends before the caustic record: the late frames have no gap
    exp = copy_sample(tmp_path)
    lines = (exp / "caustic_frames.csv").read_text().splitlines()
    lines.append(f"{len(lines) - 1},99999.0")
    (exp / "caustic_frames.csv").write_text("\n".join(lines) + "\n")
    code, out, err = run(capsys, ["validate", "--quick", str(exp)])
    assert code == 0, err
    assert "note: " in out and "1 of 74 frames lie outside the force log" in out
    assert "1 after it ends" in out


# ------------------------------------------- case 4: a branches file's layout
@pytest.mark.parametrize(
    "remove, named",
    [
        ("branch_000/plate_force", "/branch_000/plate_force: missing dataset"),
        ("branch_000/index", "/branch_000/index: missing dataset"),
        ("branch_000/outline", "/branch_000/outline: missing group"),
        ("attr:aspect_ratio", "/branch_000: missing attribute aspect_ratio"),
    ],
)
def test_compare_with_an_incomplete_branches_file_names_what_is_missing(
    tmp_path, capsys, remove, named
):
    exp = copy_sample(tmp_path)
    sim = tmp_path / "branches.h5"
    shutil.copy(STRIP, sim)
    with h5py.File(sim, "a") as fh:
        if remove.startswith("attr:"):
            del fh["branch_000"].attrs[remove.removeprefix("attr:")]
        else:
            del fh[remove]
    before = digest(exp)
    code, _, err = run(capsys, ["compare", str(exp), "--sim", str(sim)])
    assert code == 2, err
    assert named in err and str(sim) in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert digest(exp) == before


# ------------------------------------------ case 5: ranges at parse time
@pytest.mark.parametrize(
    "argv, message",
    [
        (["solve", "strip", "--quick", "--B", "inf"], "'inf': expected B in [0, 0.01)"),
        (["solve", "strip", "--quick", "--B", "1e5"], "'1e5': expected B in [0, 0.01)"),
        (["solve", "strip", "--B=-1e-9"], "expected B in [0, 0.01)"),
        (["solve", "dynamics", "--B", "0"], "expects B in (0, 0.01)"),
        (["solve", "strip", "--max-steps", "0"], "expected an integer >= 1"),
        (["solve", "strip", "--ds-max", "nan"], "'nan': expected a step > 0"),
        (["solve", "dynamics", "--rate-tol", "1"], "expected a number in (0, 1)"),
        (["solve", "dynamics", "--n-states", "1"], "expected an integer >= 2"),
        (["solve", "beam", "--aspect", "0"], "--aspect: 0.0: expected L/H in [1, 20]"),
        (["synth", "--count", "0"], "argument --count: '0': expected an integer >= 1"),
        (["synth", "--drop-fraction", "1.5"], "expected a fraction in [0, 1)"),
        (
            ["trace", "--geometry", "g", "--profile", "p", "--screen-distance-mm", "0"],
            "expected a distance (mm) > 0",
        ),
    ],
)
def test_out_of_range_parameters_are_usage_errors(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    code, _, err = run(capsys, [*argv, "--out", str(out)])
    assert code == 2
    assert message in err, err
    assert len(err.strip().splitlines()) == 1 and "--help)" in err  # one line
    assert not out.exists()  # refused before anything is written


# ------------------------------------------------- case 6: warnings survive -q
def test_a_warning_of_any_package_logger_reaches_the_summary_and_q(tmp_path, capsys):
    from sulcus_lab.pipeline.stage import Stage, StageOutput

    exp = tiny_folder(tmp_path)

    def quality(ctx):
        logging.getLogger("analysis.somewhere").warning("a library's warning")
        logging.getLogger("analysis.somewhere").info("a library's note")
        return StageOutput(warnings=["quality: a stage's warning"], messages=["fine"])

    from sulcus_lab.log import configure
    from sulcus_lab.pipeline.process import process_folder

    configure(logging.WARNING)  # as -q does
    try:
        res = process_folder(
            exp, progress=False, extra_stages=[Stage("quality", quality)]
        )
    finally:
        configure(logging.INFO)
    err = capsys.readouterr().err
    assert "a library's warning" in err and "quality: a stage's warning" in err
    assert "a library's note" not in err and "fine" not in err
    summary = json.loads((exp / "processed" / "summary.json").read_text())
    assert summary["warnings"] == ["a library's warning", "quality: a stage's warning"]
    assert res.warnings == summary["warnings"]


# ---------------------------------- case 7: a batch writes nothing into the folders
def test_a_batch_writes_no_log_into_the_experiment_folders(tmp_path, capsys):
    good = tiny_folder(tmp_path / "a")
    bad = tiny_folder(tmp_path / "b")
    (bad / "experiment.toml").write_text(TINY_TOML.replace("0.2", "-0.2"))
    locked = tiny_folder(tmp_path / "c")
    before = {d: digest(d) for d in (good, bad, locked)}
    locked.chmod(0o555)
    try:
        code, out, _ = run(capsys, ["process", str(good), str(bad), str(locked)])
    finally:
        locked.chmod(0o755)
    assert code == 2 and "2 of 3 folders failed" in out
    assert sorted(p.name for p in good.iterdir()) == ["experiment.toml", "processed"]
    assert " INFO force: skipped: " in (good / "processed" / "log.txt").read_text()
    assert sorted(p.name for p in bad.iterdir()) == ["experiment.toml"]
    assert sorted(p.name for p in locked.iterdir()) == ["experiment.toml"]
    for d in (bad, locked):
        assert digest(d) == before[d]
    assert not os.path.exists(good / "processed.log")
