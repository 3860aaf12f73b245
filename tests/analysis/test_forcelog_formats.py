"""Testing-machine force exports (Instron-, ZwickRoell-style): read to the same samples
as the plain force.csv they were written from, units converted and reported, bad
input named."""

from __future__ import annotations

import gzip

import numpy as np
import pytest

from analysis.errors import ExperimentError
from analysis.forcelog import read_force_log
from sulcus_lab.synth.formats import force_export

LINES = [
    "0.0000,0.1234,15.800",
    "0.0100,0.1240,15.800",
    "0.0200,ERR,15.800",  # a garbled row: dropped, its line reported
    "0.0300,0.1251,15.600",
    "0.0400,-0.0020,15.400",
]


def _plain(tmp_path):
    p = tmp_path / "plain.csv"
    p.write_text("time_s,force_N,gap_mm\n" + "\n".join(LINES) + "\n")
    return read_force_log(p)


@pytest.mark.parametrize("fmt", ["instron", "zwick"])
@pytest.mark.parametrize("gz", [False, True], ids=["csv", "gz"])
def test_export_reads_as_the_plain_log(tmp_path, fmt, gz):
    text = force_export(LINES, fmt)
    path = tmp_path / ("force.csv.gz" if gz else "force.csv")
    if gz:
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    log, plain = read_force_log(path), _plain(tmp_path)
    for name in ("time_s", "force_N", "gap_mm"):
        np.testing.assert_allclose(
            getattr(log, name), getattr(plain, name), rtol=1e-12, atol=1e-12
        )
    assert log.dropped.count == 1
    header_lines = (
        text.splitlines().index(next(ln for ln in text.splitlines() if "ERR" in ln)) + 1
    )
    assert log.dropped.first_line == header_lines  # the file's own line number
    assert all(line > 2 for line in log.lines)


def test_conversions_are_reported(tmp_path):
    path = tmp_path / "force.csv"
    path.write_text(force_export(LINES, "zwick"))
    notes = read_force_log(path).notes
    assert any("'Prüfzeit' in ms converted to time_s (x 0.001)" in n for n in notes)
    assert any(
        "'Standardkraft' in lbf converted to force_N (x 4.4482216" in n for n in notes
    )
    assert any("'Spalt' in in converted to gap_mm (x 25.4)" in n for n in notes)


HEAD = '"Sample","a"\n\n'


def _write(tmp_path, body: str):
    path = tmp_path / "force.csv"
    path.write_text(HEAD + body)
    return path


@pytest.mark.parametrize(
    ("unit", "factor"),
    [("N", 1.0), ("kN", 1e3), ("lbf", 4.4482216152605), ("[kN]", 1e3)],
)
def test_force_units(tmp_path, unit, factor):
    path = _write(tmp_path, f"Time,Force,Gap\ns,{unit},mm\n0,2,10\n1,3,10\n")
    np.testing.assert_allclose(read_force_log(path).force_N, [2 * factor, 3 * factor])


def test_unknown_unit_is_an_error_naming_it(tmp_path):
    path = _write(tmp_path, "Time,Force,Gap\ns,kgf,mm\n0,2,10\n1,3,10\n")
    with pytest.raises(ExperimentError) as err:
        read_force_log(path)
    msg = str(err.value)
    assert "line 4" in msg and "'kgf'" in msg and "'Force'" in msg
    assert "expected one of N, kN, lbf" in msg


def test_missing_gap_column_is_named(tmp_path):
    path = _write(tmp_path, "Time,Load,Extension\ns,N,mm\n0,2,0\n1,3,0\n")
    with pytest.raises(ExperimentError, match=r"line 3 .* none of them is gap_mm"):
        read_force_log(path)


def test_a_quantity_named_twice_is_an_error(tmp_path):
    path = _write(tmp_path, "Time,Load,Force,Gap\ns,N,N,mm\n0,2,2,9\n1,3,3,9\n")
    with pytest.raises(ExperimentError, match=r"'Load', 'Force' all name force_N"):
        read_force_log(path)


def test_no_units_row(tmp_path):
    path = tmp_path / "force.csv"
    path.write_text(HEAD + "Time,Force,Gap")
    with pytest.raises(ExperimentError, match=r"no units row follows"):
        read_force_log(path)


def test_decimal_comma_with_tabs(tmp_path):
    path = _write(
        tmp_path, "Zeit\tKraft\tSpalt\ns\tN\tmm\n0,5\t1,25\t10,5\n1,5\t2\t10\n"
    )
    log = read_force_log(path)
    np.testing.assert_allclose(log.time_s, [0.5, 1.5])
    np.testing.assert_allclose(log.force_N, [1.25, 2.0])
    np.testing.assert_allclose(log.gap_mm, [10.5, 10.0])


def test_time_that_does_not_increase_names_the_file_line(tmp_path):
    path = _write(tmp_path, "Time,Force,Gap\nms,N,mm\n0,2,10\n10,3,10\n5,3,10\n")
    with pytest.raises(ExperimentError, match=r"line 7: time_s = 0\.005"):
        read_force_log(path)


def test_plain_csv_unchanged(tmp_path):
    log = _plain(tmp_path)
    assert log.notes == ()
    assert log.dropped.first_line == 4
