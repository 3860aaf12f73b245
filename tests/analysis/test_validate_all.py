"""``validate`` reports every problem of every kind, each once, and the table of
those kinds in ``docs/experiment-format.md`` is the code's (:data:`PROBLEMS`)."""

from __future__ import annotations

import re
import shutil
import stat
from pathlib import Path

import pytest

import analysis.folder as folder
from analysis.folder import PROBLEMS, Problem, problem_table, validate_folder

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a"
DOC = ROOT / "docs" / "experiment-format.md"


def test_the_docs_table_is_the_codes_table():
    text = DOC.read_text(encoding="utf-8")
    begin, end = "<!-- problem-table:begin -->\n", "<!-- problem-table:end -->"
    assert begin in text and end in text
    table = text[text.index(begin) + len(begin) : text.index(end)]
    assert table == problem_table(), (
        "docs/experiment-format.md's problem table is out of date: paste "
        "analysis.folder.problem_table() between the problem-table markers"
    )


def test_every_code_validate_uses_is_in_the_table_and_every_entry_is_used():
    source = Path(folder.__file__).read_text(encoding="utf-8")
    body = source[source.index("def validate_folder") :]
    used = set(re.findall(r'(?:\.add|_attempt)\(\s*(?:report,\s*)?"([a-z-]+)"', body))
    assert used == set(PROBLEMS), used ^ set(PROBLEMS)


def test_a_problem_must_have_a_known_code_of_its_severity():
    Problem("error", "x", "toml")
    with pytest.raises(ValueError, match="not a note"):
        Problem("note", "x", "toml")
    with pytest.raises(ValueError):
        Problem("error", "x", "no-such-code")


def copy_sample(tmp_path: Path) -> Path:
    dst = tmp_path / "exp"
    shutil.copytree(SAMPLE, dst)
    for p in [dst, *dst.rglob("*")]:
        p.chmod(p.stat().st_mode | stat.S_IWUSR)
    return dst


def test_problems_of_every_kind_are_collected_at_once(tmp_path):
    exp = copy_sample(tmp_path)
    toml = (exp / "experiment.toml").read_text()
    toml = toml.replace("thickness_mm = 4.0", "thickness_mm = 0")  # a TOML value
    toml = toml.replace('file = "beads.png"', 'file = "bead.png"')  # a named file
    (exp / "experiment.toml").write_text(toml)
    (exp / "laser_profile.csv").write_text("x_mm,intensity\n0,1\n")  # too short
    lines = (exp / "caustic_frames.csv").read_text().splitlines()
    lines[3] = lines[2]  # a time that does not increase
    (exp / "caustic_frames.csv").write_text("\n".join(lines) + "\n")
    (exp / "highspeed.avi").write_bytes(
        (SAMPLE / "highspeed.avi").read_bytes()[:100_000]
    )
    report = validate_folder(exp)
    codes = [p.code for p in report.errors]
    assert codes == [
        "toml",
        "named-file",
        "laser-profile",
        "frames-file",
        "frame-count",
    ]
    assert len({p.message for p in report.problems}) == len(report.problems)


def test_the_same_line_is_added_once(tmp_path):
    report = validate_folder(tmp_path / "nowhere")
    n = len(report.problems)
    report.add("toml", report.problems[0].message)
    assert len(report.problems) == n
