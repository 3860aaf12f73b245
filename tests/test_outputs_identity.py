"""``benchmarks/outputs_identity.py`` compares two output folders: on synthetic folders
with known differences it finds each of them (and only them), and it ignores the
provenance and wall times it is meant to ignore."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str):
    if name != "_record" and "_record" not in sys.modules:
        _load("_record")
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


oi = _load("outputs_identity")


def _folder(root: Path, *, x, label=b"fold", wall=1.0, prov="a", extra=False,
            strain=0.5, path_in_text=None) -> Path:  # fmt: skip
    root.mkdir(parents=True)
    with h5py.File(root / "branches.h5", "w") as f:
        f["branch/x"] = np.asarray(x, float)
        f["branch/index"] = np.arange(3)
        f["branch/label"] = np.array([label], dtype=object)
        f["branch/wall_s"] = np.array([wall])  # a run time: not compared
        f["provenance/command_line"] = np.array([prov], dtype=object)
        if extra:
            f["branch/extra"] = np.zeros(2)
    summary = {
        "summary": {"strain": strain, "wall_time_s": wall, "nan": float("nan"),
                    "out": f"{path_in_text or root}/fig.png", "flag": True},
        "provenance": {"command_line": prov},
    }  # fmt: skip
    (root / "summary.json").write_text(json.dumps(summary))
    return root


def test_identical_folders_differ_only_in_times_and_provenance(tmp_path):
    a = _folder(tmp_path / "a", x=[1.0, np.nan, 3.0], wall=1.0, prov="run a")
    b = _folder(tmp_path / "b", x=[1.0, np.nan, 3.0], wall=9.0, prov="run b")
    r = oi.compare_outputs(a, b)
    assert r["identical"], r["differing"]
    assert r["max_abs_diff"] == 0.0 and r["n_differing_items"] == 0
    assert r["files"] == ["branches.h5", "summary.json"]
    # x (3), index (3), label, and strain, nan, out, flag of the summary
    assert r["values_compared"] == 3 + 3 + 1 + 4


def test_each_known_difference_is_found_with_its_size(tmp_path):
    a = _folder(tmp_path / "a", x=[1.0, 2.0, 3.0], strain=0.5)
    b = _folder(tmp_path / "b", x=[1.0, 2.0 + 4e-12, 3.0], strain=0.5 + 1e-15,
                label=b"corner", extra=True)  # fmt: skip
    r = oi.compare_outputs(a, b)
    assert not r["identical"]
    where = {d["where"]: d for d in r["differing"]}
    assert set(where) == {"branches.h5:branch/x", "branches.h5:branch/label",
                          "summary.json:/summary/strain"}  # fmt: skip
    x = where["branches.h5:branch/x"]
    assert (x["n"], x["of"], x["at"]) == (1, 3, 1)
    assert x["max_abs"] == pytest.approx(4e-12, rel=1e-3)
    assert r["max_abs_diff"] == x["max_abs"]
    assert r["max_rel_diff"] == pytest.approx(2e-12, rel=1e-3)
    assert r["only_in_new"] == ["branches.h5:branch/extra"] and not r["only_in_ref"]


def test_nan_on_one_side_only_is_a_difference(tmp_path):
    a = _folder(tmp_path / "a", x=[1.0, np.nan, 3.0])
    b = _folder(tmp_path / "b", x=[1.0, 2.0, 3.0])
    r = oi.compare_outputs(a, b)
    assert r["n_differing_items"] == 1 and r["max_abs_diff"] == np.inf


def test_a_shape_change_and_a_missing_file_are_reported(tmp_path):
    a = _folder(tmp_path / "a", x=[1.0, 2.0, 3.0])
    b = _folder(tmp_path / "b", x=[1.0, 2.0])
    (a / "sub").mkdir()
    (a / "sub" / "summary.json").write_text("{}")
    r = oi.compare_outputs(a, b)
    assert r["only_in_ref"] == ["sub/summary.json"]
    assert any("shape (3,) vs (2,)" in d.get("what", "") for d in r["differing"])
