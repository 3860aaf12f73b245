"""The fold strains the results doc reports are folds (issue 24): every fold value
in the critical-strain records (``benchmarks/results/critical_strains.json``,
``skinless_strip.json``) carries the fold search's t_Delta and stop tolerance, with
|t_Delta| within it, and the stability index one apart on its two sides. A cell
recorded before the search checked its fold holds its value as
``fold_strain_unverified`` (not reported)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
RECORDS = ("critical_strains.json", "skinless_strip.json")


def _fold_cells(name: str) -> list[dict]:
    path = RESULTS / name
    if not path.exists():
        pytest.fail(f"{path} is missing: run the benchmark that writes it")
    cells = json.loads(path.read_text())["cells"]
    return [c for c in cells if c.get("fold_strain") is not None]


def test_every_recorded_fold_meets_its_stop_tolerance() -> None:
    checked = 0
    for name in RECORDS:
        for c in _fold_cells(name):
            where = f"{name}: {c.get('command')} cell {c}"
            assert c.get("fold_located") is True, where
            t, tol = c.get("t_Delta"), c.get("t_Delta_tol")
            assert t is not None and tol is not None, where
            assert abs(t) <= tol, f"|t_Delta| = {abs(t):.3g} > {tol:.3g}: {where}"
            sides = c.get("index_sides")
            assert sides is not None and min(sides) >= 0, where
            assert abs(sides[1] - sides[0]) == 1, where
            checked += 1
    assert checked > 0, "no fold value recorded in " + ", ".join(RECORDS)


def test_unverified_folds_are_not_reported() -> None:
    """Cells kept from before the check carry no fold value the analysis reads."""
    cells = json.loads((RESULTS / "critical_strains.json").read_text())["cells"]
    for c in cells:
        if "t_Delta" not in c:
            assert c.get("fold_strain") is None and c.get("fold_Delta") is None, c
