"""HDF5 writing and reading with units, NeXus-style (leaf module: the only place h5py
is used for results, besides the solver's own branch files written through it).

A result is a nested mapping: a ``dict`` becomes a group; a ``Quantity`` (array + unit)
or a bare array becomes a dataset; scalars and strings in a group's ``"attrs"`` entry
become attributes (a tuple of strings, such as NeXus ``axes``, an array of strings;
a list or dict, JSON). Every dataset carries ``units`` ("1" when dimensionless) and
``long_name`` ("gap (mm)" for ``gap_mm`` unless given); arrays are gzip-compressed.

NeXus conventions (https://manual.nexusformat.org): the file is an ``NXroot`` with
``creator`` and ``file_time``; a group whose attributes name a ``signal`` and its
``axes`` (one name per dimension, "." for none) gets each axis attached to the
signal's dimension as an HDF5 dimension scale, and ``<axis>_indices`` set, so
viewers (h5py ``dims``, silx, nexpy) plot the signal against its axes.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import h5py
import numpy as np

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_path
from sulcus_lab.version import __version__

#: gzip level of array datasets (a good size/speed balance for float images).
GZIP_LEVEL = 4
#: Name endings that spell a unit, dropped from the derived ``long_name``.
_UNIT_TOKENS = frozenset({"mm", "s", "n", "mm2", "px", "deg", "hz", "um", "nm"})


@dataclass(frozen=True)
class Quantity:
    """An array with its unit, e.g. ``Quantity(gap, "mm")``; ``long_name`` is the
    label a plot shows (default: derived from the dataset's name and unit)."""

    value: Any
    units: str
    long_name: str | None = None


def long_name_of(key: str, units: str) -> str:
    """A readable label of a dataset name: ``gap_mm`` in mm is "gap (mm)",
    ``force_std_N`` "force std (N)", ``cycle`` "cycle"."""
    words = key.split("_")
    while len(words) > 1 and words[-1].lower() in _UNIT_TOKENS:
        words.pop()
    name = " ".join(words)
    return name if units in ("1", "") else f"{name} ({units})"


def _attr_value(value: Any) -> Any:
    if isinstance(value, tuple):
        if all(isinstance(v, str) for v in value):
            return np.array(value, dtype=h5py.string_dtype())
        return np.asarray(value)
    if isinstance(value, (dict, list)):
        return json.dumps(value)
    return value


def _write_dataset(group: h5py.Group, key: str, val: Any) -> h5py.Dataset:
    units, long_name = "1", None
    if isinstance(val, Quantity):
        val, units, long_name = val.value, val.units, val.long_name
    arr = np.asarray(val)
    if arr.dtype.kind in "UO":
        arr = arr.astype(h5py.string_dtype())
    compress = arr.ndim > 0 and arr.size > 1 and arr.dtype.kind in "biufc"
    ds = group.create_dataset(
        key,
        data=arr,
        **({"compression": "gzip", "compression_opts": GZIP_LEVEL} if compress else {}),
    )
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name or long_name_of(key, units)
    return ds


def _attach_axes(group: h5py.Group) -> None:
    """Attach the NeXus ``axes`` of a group with a ``signal`` as dimension scales
    (an axis whose length does not match its dimension is left unattached)."""
    signal, axes = group.attrs.get("signal"), group.attrs.get("axes")
    if signal is None or axes is None or signal not in group:
        return
    names = [str(_decode(a)) for a in np.atleast_1d(axes)]
    data = group[signal]
    for dim, name in enumerate(names[: data.ndim]):
        if name == "." or name not in group:
            continue
        scale = group[name]
        if scale.ndim != 1 or scale.shape[0] != data.shape[dim]:
            continue
        if not scale.is_scale:
            scale.make_scale(name)
        data.dims[dim].attach_scale(scale)
        data.dims[dim].label = name
        group.attrs[f"{name}_indices"] = dim


def _write_group(group: h5py.Group, tree: Mapping[str, Any]) -> None:
    for key, val in tree.items():
        if key == "attrs":
            for ak, av in val.items():
                group.attrs[ak] = _attr_value(av)
        elif isinstance(val, Mapping):
            _write_group(group.create_group(key), val)
        else:
            _write_dataset(group, key, val)
    _attach_axes(group)


def write_h5(
    path: str | os.PathLike[str],
    tree: Mapping[str, Any],
    provenance: Mapping[str, Any] | None = None,
) -> None:
    """Write ``tree`` to ``path`` atomically; ``provenance`` goes to the root attribute
    ``provenance`` as JSON."""
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as fh:
            fh.attrs["NX_class"] = "NXroot"
            fh.attrs["creator"] = f"sulcus-lab {__version__}"
            fh.attrs["file_name"] = os.path.basename(os.fspath(path))
            fh.attrs["file_time"] = datetime.now(UTC).isoformat(timespec="seconds")
            fh.attrs["HDF5_Version"] = h5py.version.hdf5_version
            fh.attrs["h5py_version"] = h5py.version.version
            if provenance is not None:
                fh.attrs["provenance"] = json.dumps(provenance, default=str)
            _write_group(fh, tree)


def open_h5(path: str | os.PathLike[str], expected: str = "an HDF5 file") -> h5py.File:
    """Open ``path`` for reading; a missing, unreadable or non-HDF5 file raises
    :class:`PipelineInputError` naming the file and ``expected``."""
    name = os.fspath(path)
    if not os.path.exists(name):
        raise PipelineInputError(f"{name}: no such file; expected {expected}")
    if os.path.isdir(name):
        raise PipelineInputError(f"{name}: is a folder; expected {expected}")
    try:
        return h5py.File(name, "r")
    except OSError as exc:
        raise PipelineInputError(
            f"{name}: cannot be read as HDF5 ({_h5_reason(exc)}); expected {expected}"
        ) from None


def _h5_reason(exc: OSError) -> str:
    """The short reason in an h5py open error ("file signature not found")."""
    text = str(exc).splitlines()[0]
    if "(" in text:
        text = text.split("(", 1)[1].rstrip(")")
    return text.split(": time =")[0].split(", ")[0]


def _decode(data: Any) -> Any:
    if isinstance(data, bytes):
        return data.decode()
    if getattr(data, "dtype", None) is not None and data.dtype.kind == "O":
        return np.array([d.decode() if isinstance(d, bytes) else d for d in data])
    return data


def read_h5(
    path: str | os.PathLike[str], expected: str = "an HDF5 file"
) -> dict[str, Any]:
    """Read a file written by :func:`write_h5` back into nested dicts of arrays
    (attributes under ``"attrs"``); bad files raise as :func:`open_h5` says."""

    def read(group: h5py.Group) -> dict[str, Any]:
        out: dict[str, Any] = {"attrs": dict(group.attrs)}
        for key, item in group.items():
            if isinstance(item, h5py.Group):
                out[key] = read(item)
            else:
                out[key] = _decode(item[()])
        return out

    with open_h5(path, expected) as fh:
        return read(fh)
