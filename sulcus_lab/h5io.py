"""HDF5 writing and reading with units (leaf module: the only place h5py is used for
results, besides the solver's own branch files written through it).

A result is a nested mapping: a ``dict`` becomes a group; a ``Quantity`` (array + unit)
or a bare array becomes a dataset; scalars and strings in a group's ``"attrs"`` entry
become attributes. Every dataset carries a ``units`` attribute ("1" when dimensionless).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import h5py
import numpy as np

from sulcus_lab.atomic import atomic_path


@dataclass(frozen=True)
class Quantity:
    """An array with its unit, e.g. ``Quantity(gap, "mm")``."""

    value: Any
    units: str


def _write_group(group: h5py.Group, tree: Mapping[str, Any]) -> None:
    for key, val in tree.items():
        if key == "attrs":
            for ak, av in val.items():
                group.attrs[ak] = (
                    av if not isinstance(av, (dict, list)) else json.dumps(av)
                )
            continue
        if isinstance(val, Mapping):
            _write_group(group.create_group(key), val)
            continue
        units = "1"
        if isinstance(val, Quantity):
            val, units = val.value, val.units
        arr = np.asarray(val)
        if arr.dtype.kind in "UO":
            arr = arr.astype(h5py.string_dtype())
        ds = group.create_dataset(key, data=arr)
        ds.attrs["units"] = units


def write_h5(
    path: str | os.PathLike[str],
    tree: Mapping[str, Any],
    provenance: Mapping[str, Any] | None = None,
) -> None:
    """Write ``tree`` to ``path`` atomically; ``provenance`` goes to the root attribute
    ``provenance`` as JSON."""
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as fh:
            if provenance is not None:
                fh.attrs["provenance"] = json.dumps(provenance, default=str)
            _write_group(fh, tree)


def read_h5(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a file written by :func:`write_h5` back into nested dicts of arrays
    (attributes under ``"attrs"``)."""

    def read(group: h5py.Group) -> dict[str, Any]:
        out: dict[str, Any] = {"attrs": dict(group.attrs)}
        for key, item in group.items():
            if isinstance(item, h5py.Group):
                out[key] = read(item)
            else:
                data = item[()]
                if isinstance(data, bytes):
                    data = data.decode()
                elif (
                    getattr(data, "dtype", None) is not None and data.dtype.kind == "O"
                ):
                    data = np.array(
                        [d.decode() if isinstance(d, bytes) else d for d in data]
                    )
                out[key] = data
        return out

    with h5py.File(path, "r") as fh:
        return read(fh)
