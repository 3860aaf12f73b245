"""The NeXus layout of ``processed/results.h5`` (leaf module, no h5py here).

``process`` writes one group per analysis stage (``force``, ``caustic``,
``highspeed``, ``beads``, and any plug-in stage); each becomes an ``NXentry``. Inside,
the groups listed in :data:`RESULTS_DATA` are ``NXdata`` with their ``signal`` and
``axes`` (attached as dimension scales by :func:`sulcus_lab.io.hdf5.write_h5`), every
other group an ``NXcollection``. ``provenance`` is an ``NXprocess`` (program, version,
commit, command line, date, parameters, input hashes) holding the folder's
``experiment.toml`` as an ``NXnote``. Each entry's ``default`` names the plot a NeXus
viewer opens first.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

#: ``stage/group`` -> (signal, axes): what each NXdata group plots against what.
RESULTS_DATA: dict[str, tuple[str, tuple[str, ...]]] = {
    "force/windows": ("force_N", ("t_mid_s",)),
    "force/force_gap": ("force_N", ("gap_mm",)),
    "force/events": ("force_jump_N", ("time_s",)),
    "force/steps": ("gap_mm", ("step",)),
    "caustic/raster": ("profiles", ("time_s", "x_mm")),
    "caustic/history": ("image", ("gap_mm", "x_mm")),
    "caustic/frames": ("shows_shadow", ("time_s",)),
    "highspeed/frames": ("area_mm2", ("time_s",)),
    "beads/profile": ("width_mm", ("z_mm",)),
}
#: The NXdata group of each entry that a viewer shows first.
DEFAULT_PLOT = {
    "force": "force_gap",
    "caustic": "history",
    "highspeed": "frames",
    "beads": "profile",
}
#: Groups under ``force/event_traces``: each one event's raw force against time.
TRACE_DATA = ("force_N", ("time_s",))


def _nxdata(group: dict[str, Any], signal: str, axes: tuple[str, ...]) -> bool:
    """Mark ``group`` NXdata when it holds the signal and axes; say whether it did."""
    if signal not in group or not all(a in group for a in axes):
        return False
    group.setdefault("attrs", {}).update(
        {"NX_class": "NXdata", "signal": signal, "axes": axes}
    )
    return True


def _collections(node: dict[str, Any]) -> None:
    """Mark every unmarked group below ``node`` an NXcollection."""
    for key, child in node.items():
        if key != "attrs" and isinstance(child, dict):
            child.setdefault("attrs", {}).setdefault("NX_class", "NXcollection")
            _collections(child)


def results_tree(
    stages: Mapping[str, dict[str, Any]], provenance: Mapping[str, Any], toml: str
) -> dict[str, Any]:
    """The tree of ``results.h5``: the stages' subtrees as NXentry groups, and the
    provenance with the ``experiment.toml`` text."""
    tree: dict[str, Any] = {}
    for name, sub in stages.items():
        entry = dict(sub)
        entry["attrs"] = {**sub.get("attrs", {}), "NX_class": "NXentry"}
        for path, (signal, axes) in RESULTS_DATA.items():
            stage, _, group = path.partition("/")
            if stage == name and isinstance(entry.get(group), dict):
                entry[group] = dict(entry[group])
                _nxdata(entry[group], signal, axes)
        for trace in entry.get("event_traces", {}).values():
            if isinstance(trace, dict):
                _nxdata(trace, *TRACE_DATA)
        plot = DEFAULT_PLOT.get(name)
        if plot in entry:
            entry["attrs"]["default"] = plot
        _collections(entry)
        tree[name] = entry
    tree["provenance"] = provenance_group(provenance, toml)
    first = next((n for n in stages if n in DEFAULT_PLOT), None)
    tree["attrs"] = {"default": first} if first else {}
    return tree


def provenance_group(provenance: Mapping[str, Any], toml: str) -> dict[str, Any]:
    """An NXprocess of a :func:`sulcus_lab.io.provenance.provenance` record, with the
    ``experiment.toml`` text as an NXnote."""
    versions = provenance.get("versions", {})
    return {
        "attrs": {"NX_class": "NXprocess"},
        "program": "sulcus-lab",
        "version": str(versions.get("sulcus-lab", "")),
        "git_commit": str(provenance.get("git_commit") or "unknown"),
        "command_line": str(provenance.get("command_line", "")),
        "date": str(provenance.get("created_utc", "")),
        "parameters": json.dumps(provenance.get("parameters", {}), default=str),
        "inputs_sha256": json.dumps(provenance.get("inputs", {})),
        "versions": json.dumps(versions),
        "machine": json.dumps(provenance.get("machine", {})),
        "experiment_toml": {
            "attrs": {"NX_class": "NXnote"},
            "type": "text/x-toml",
            "file_name": "experiment.toml",
            "data": toml,
        },
    }
