"""Strict JSON from results with numpy values."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sulcus_lab.io.jsonable import jsonable


def test_numpy_nan_and_paths_become_strict_json():
    doc = {
        "a": np.float64(1.5),
        "b": np.int32(3),
        "c": np.array([1.0, np.nan]),
        "d": (np.bool_(True), float("inf")),
        "e": Path("x/y"),
        1: None,
    }
    out = jsonable(doc)
    assert out == {
        "a": 1.5,
        "b": 3,
        "c": [1.0, None],
        "d": [True, None],
        "e": "x/y",
        "1": None,
    }
    json.dumps(out, allow_nan=False)  # raises on any NaN left
