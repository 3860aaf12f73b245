"""Reading force logs: values, dropped rows with their line numbers, bad input."""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest

from analysis.errors import ExperimentError
from analysis.forcelog import read_force_log

HEADER = "time_s,force_N,gap_mm\n"


def write(tmp_path: Path, body: str, name: str = "force.csv") -> Path:
    p = tmp_path / name
    text = HEADER + body
    if name.endswith(".gz"):
        with gzip.open(p, "wt") as fh:
            fh.write(text)
    else:
        p.write_text(text)
    return p


@pytest.mark.parametrize("name", ["force.csv", "force.csv.gz"], ids=["csv", "gz"])
def test_values_round_trip(tmp_path, name):
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.005, 0.015, 500))
    f = rng.normal(3.0, 0.01, 500)
    g = np.round(15.0 - 0.001 * np.arange(500), 3)
    rows = zip(t.tolist(), f.tolist(), g.tolist(), strict=True)
    body = "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in rows)
    log = read_force_log(write(tmp_path, body, name))
    np.testing.assert_array_equal(log.time_s, t)
    np.testing.assert_array_equal(log.force_N, f)
    np.testing.assert_array_equal(log.gap_mm, g)
    assert log.dropped.count == 0 and log.dropped.first_line is None
    np.testing.assert_array_equal(log.lines, np.arange(2, 502))


def test_bad_rows_counted_with_first_line_and_dropped(tmp_path):
    body = (
        "0.00,1.0,15.0\n"  # line 2
        "0.01,1.1,15.0\n"  # line 3
        "\n"  # line 4: blank, ignored
        "0.02,oops,15.0\n"  # line 5: non-numeric
        "0.03,1.3,\n"  # line 6: missing
        ",,\n"  # line 7: all missing (not blank)
        "0.05,nan,15.0\n"  # line 8: not finite
        "0.06,1.6,15.0\n"  # line 9
    )
    log = read_force_log(write(tmp_path, body))
    assert log.dropped.count == 4
    assert log.dropped.first_line == 5
    np.testing.assert_array_equal(log.time_s, [0.0, 0.01, 0.06])
    np.testing.assert_array_equal(log.lines, [2, 3, 9])
    assert "dropped 4 row(s)" in log.dropped.message("f.csv")
    assert "(first at line 5)" in log.dropped.message("f.csv")


def test_blank_lines_are_not_counted(tmp_path):
    log = read_force_log(write(tmp_path, "0,1,2\n\n\n0.1,1,2\n\n"))
    assert log.dropped.count == 0 and len(log) == 2
    np.testing.assert_array_equal(log.lines, [2, 5])


@pytest.mark.parametrize(
    ("body", "line"),
    [("0,1,2\n0.1,1,2\n0.1,1,2\n", 4), ("0,1,2\n\n0.2,1,2\n0.1,1,2\n", 5)],
    ids=["repeated", "decreasing-after-blank"],
)
def test_non_increasing_time_names_its_line(tmp_path, body, line):
    with pytest.raises(ExperimentError) as exc:
        read_force_log(write(tmp_path, body))
    msg = str(exc.value)
    assert f"line {line}: time_s = " in msg and "does not increase" in msg
    assert "force.csv" in msg


def test_missing_column(tmp_path):
    p = tmp_path / "force.csv"
    p.write_text("time_s,force_N,gap\n0,1,2\n")
    with pytest.raises(ExperimentError) as exc:
        read_force_log(p)
    assert "missing column(s) gap_mm in the header (line 1)" in str(exc.value)
    assert "found time_s, force_N, gap" in str(exc.value)


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(ExperimentError, match="no such force log"):
        read_force_log(tmp_path / "nope.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(ExperimentError, match="not a readable CSV file"):
        read_force_log(tmp_path / "empty.csv")
    with pytest.raises(ExperimentError, match="1 valid row"):
        read_force_log(write(tmp_path, "0,1,2\n0.1,x,2\n"))


def test_extra_columns_are_ignored(tmp_path):
    p = tmp_path / "force.csv"
    p.write_text("temp_C,time_s,force_N,gap_mm\n20,0,1,2\n21,0.1,1,2\n")
    log = read_force_log(p)
    np.testing.assert_array_equal(log.time_s, [0.0, 0.1])


def test_progress_reports_bytes(tmp_path):
    p = write(tmp_path, "".join(f"{i * 0.01},1,2\n" for i in range(1000)))
    seen = []
    read_force_log(p, progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1] == (p.stat().st_size, p.stat().st_size)
