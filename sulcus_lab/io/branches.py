"""Computed branches (:class:`solver.branch.Branch`) to and from HDF5, with units.

Layout of ``branches.h5`` (written atomically through :mod:`sulcus_lab.io.hdf5`)::

    /attrs: provenance (JSON), format = "sulcus-lab branches 1", n_branches
    /branch_000/attrs: B, aspect_ratio, status, message, wall_time_s, n_unknowns,
        events (JSON list of {kind, Delta, point_index, ...} if the branch has them),
        samples (JSON: the solver's fixed-Delta samples of the branches, if any)
    /branch_000/delta, h, energy, ... (n_points,)  one dataset per StatePoint scalar
    /branch_000/label (n_points,) strings
    /branch_000/surface/offsets (n_points + 1,), X1, strain (concatenated samples)
    /branch_000/outline/offsets (n_points + 1,), xy (sum m_i, 2)  deformed polylines
    /branch_000/outline_fine/offsets, xy  optional: the same boundaries with each
        element edge drawn at sub-points of the P2 field
        (:func:`solver.scenes.strip.branch.p2_outline`), when every point has one
    /branch_000/restart/...  optional: the branch's restart record
        (:class:`solver.scenes.strip.StripRestart`: states w, Delta, tangents and
        active sets of every point as datasets, the scene parameters
        :class:`~solver.scenes.strip.StripParams` as JSON attributes), so the diagram
        resumes from this file alone; parameters missing from an older file take
        their defaults.

Branches are read back as :class:`solver.scenes.strip.StripBranch` (events
``[]``, samples and restart None where the file has none).

Lengths in L_s, energies in mu0 L_s^2 and forces in mu0 L_s per unit depth
(dimensionless: the ``units`` attribute names the scale).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from solver.branch import Branch, StatePoint
from solver.errors import SolverInputError
from solver.scenes.strip import StripBranch, StripRestart
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.hdf5 import Quantity, read_h5, write_h5

FORMAT = "sulcus-lab branches 1"

#: StatePoint scalar fields and their units.
SCALARS: dict[str, str] = {
    "delta": "L_s",
    "h": "L_s",
    "energy": "mu0 L_s^2",
    "energy_bulk": "mu0 L_s^2",
    "energy_skin": "mu0 L_s^2",
    "plate_force": "mu0 L_s",
    "index": "1",
    "n_active_self": "1",
    "n_active_plate": "1",
    "strain_x0": "1",
    "max_strain_free": "1",
    "index_upper": "1",
    "n_weak": "1",
    "plate_force_slope": "mu0",
}
_INTS = {"index", "n_active_self", "n_active_plate", "index_upper", "n_weak"}
#: fields added later: absent in older files, read as their defaults
_OPTIONAL = {"index_upper": -1, "n_weak": 0, "plate_force_slope": float("nan")}


def ragged(arrays: Sequence[np.ndarray], width: int | None) -> tuple[np.ndarray, ...]:
    lengths = [len(a) for a in arrays]
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    shape = (0,) if width is None else (0, width)
    data = (
        np.concatenate([np.asarray(a, float) for a in arrays])
        if arrays
        else (np.zeros(shape))
    )
    return offsets, data


def _restart_tree(restart: Mapping[str, Any]) -> dict[str, Any]:
    tree: dict[str, Any] = {"attrs": {}}
    for key, val in restart.items():
        if isinstance(val, Quantity):
            tree[key] = val
        elif isinstance(val, Mapping):
            tree[key] = _restart_tree(val)
        elif isinstance(val, (str, int, float, bool)) or val is None:
            tree["attrs"][key] = json.dumps(val)
        else:
            tree[key] = Quantity(np.asarray(val), "1")
    return tree


def branch_tree(branch: Branch) -> dict[str, Any]:
    """One branch as an :func:`sulcus_lab.io.hdf5.write_h5` tree."""
    pts = branch.points
    tree: dict[str, Any] = {
        "attrs": {
            "B": float(branch.B),
            "aspect_ratio": float(branch.aspect_ratio),
            "status": branch.status,
            "message": branch.message,
            "wall_time_s": float(branch.wall_time_s),
            "n_unknowns": int(branch.n_unknowns),
            "n_points": len(pts),
        }
    }
    for name, units in SCALARS.items():
        dtype = np.int64 if name in _INTS else float
        tree[name] = Quantity(
            np.array([getattr(p, name) for p in pts], dtype=dtype), units
        )
    tree["label"] = np.array([p.label for p in pts], dtype=object)
    off, x1 = ragged([p.surface_X1 for p in pts], None)
    _, strain = ragged([p.surface_strain for p in pts], None)
    tree["surface"] = {
        "offsets": off,
        "X1": Quantity(x1, "L_s"),
        "strain": Quantity(strain, "1"),
    }
    off, xy = ragged([np.asarray(p.outline, float).reshape(-1, 2) for p in pts], 2)
    tree["outline"] = {"offsets": off, "xy": Quantity(xy.reshape(-1, 2), "L_s")}
    if pts and all(getattr(p, "outline_fine", None) is not None for p in pts):
        off, xy = ragged([np.asarray(p.outline_fine).reshape(-1, 2) for p in pts], 2)
        tree["outline_fine"] = {"offsets": off, "xy": Quantity(xy, "L_s")}
    if isinstance(branch, StripBranch):
        if branch.events:
            tree["attrs"]["events"] = json.dumps(list(branch.events), default=float)
        if branch.samples:
            tree["attrs"]["samples"] = json.dumps(branch.samples, default=float)
        if branch.restart is not None:
            tree["restart"] = _restart_tree(branch.restart.to_dict())
    return tree


def write_branches(
    path: str | os.PathLike[str],
    branches: Sequence[Branch],
    provenance: Mapping[str, Any] | None = None,
) -> None:
    """Write ``branches`` to ``path`` (atomically) with units and provenance.

    A :class:`~solver.scenes.strip.StripBranch` keeps its events, samples and
    restart record (states, tangents, active sets and the scene parameters, stored
    under ``restart/`` for resuming).
    """
    tree: dict[str, Any] = {"attrs": {"format": FORMAT, "n_branches": len(branches)}}
    for i, b in enumerate(branches):
        tree[f"branch_{i:03d}"] = branch_tree(b)
    write_h5(path, tree, provenance)


def _untree_restart(node: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, val in node.items():
        if key == "attrs":
            for ak, av in val.items():
                if ak != "units":
                    out[ak] = json.loads(av) if isinstance(av, str) else av
        elif isinstance(val, Mapping):
            out[key] = _untree_restart(val)
        else:
            out[key] = val
    return out


#: What a reader of a branches file expects (said when a file is something else).
EXPECTED = "a branches .h5 file of `sulcus-lab solve strip`"


def _restart(path: str | os.PathLike[str], key: str, node: Mapping) -> StripRestart:
    """The typed restart record of ``/key/restart`` (one-line error if it is not a
    strip restart record)."""
    try:
        return StripRestart.from_dict(_untree_restart(node))
    except (SolverInputError, TypeError, ValueError, KeyError) as exc:
        raise PipelineInputError(f"{os.fspath(path)!r}: /{key}/restart: {exc}") from exc


#: Attributes every ``/branch_NNN`` group carries.
BRANCH_ATTRS = ("B", "aspect_ratio", "status", "message", "wall_time_s", "n_unknowns")
#: Ragged groups: their datasets, with offsets of length n_points + 1.
RAGGED = {"surface": ("offsets", "X1", "strain"), "outline": ("offsets", "xy")}


def check_layout(g: Mapping[str, Any], key: str, path: str | os.PathLike[str]) -> None:
    """Raise :class:`PipelineInputError` naming the first missing attribute or
    dataset of the group ``/key`` (or one of the wrong length), so that a reader
    never fails with a ``KeyError``."""
    where = f"{os.fspath(path)!r}: /{key}"

    def bad(what: str) -> PipelineInputError:
        return PipelineInputError(f"{where}{what}; expected {EXPECTED}")

    attrs = g.get("attrs", {})
    for name in ("n_points", *BRANCH_ATTRS):
        if name not in attrs:
            raise bad(f": missing attribute {name}")
    n = int(attrs["n_points"])
    for name in (*SCALARS, "label"):
        if name not in g:
            if name in _OPTIONAL:
                continue
            raise bad(f"/{name}: missing dataset")
        if isinstance(g[name], Mapping) or len(g[name]) != n:
            raise bad(f"/{name}: {_size(g[name])}, expected {n} values (n_points)")
    for group, names in RAGGED.items():
        node = g.get(group)
        if not isinstance(node, Mapping):
            raise bad(f"/{group}: missing group")
        for name in names:
            if name not in node or isinstance(node[name], Mapping):
                raise bad(f"/{group}/{name}: missing dataset")
        off = np.asarray(node["offsets"])
        total = len(node[names[-1]])
        if off.shape != (n + 1,) or off[0] != 0 or off[-1] != total:
            raise bad(
                f"/{group}/offsets: {_size(off)}, expected {n + 1} offsets from 0 to "
                f"{total}"
            )


def _size(v: Any) -> str:
    return "a group" if isinstance(v, Mapping) else f"{len(v)} values"


def read_branches(path: str | os.PathLike[str]) -> list[StripBranch]:
    """Read a file written by :func:`write_branches` back into
    :class:`~solver.scenes.strip.StripBranch` objects (a stored restart record comes
    back typed as ``restart``, None if the file has none)."""
    if not os.path.exists(path):
        raise PipelineInputError(f"branches file {os.fspath(path)!r} does not exist")
    data = read_h5(path, expected=EXPECTED)
    fmt = data["attrs"].get("format")
    if fmt != FORMAT:
        raise PipelineInputError(
            f"{os.fspath(path)!r}: attribute format={fmt!r}, expected {FORMAT!r} "
            "(write it with sulcus_lab.io.branches.write_branches)"
        )
    out = []
    for key in sorted(k for k in data if k.startswith("branch_")):
        g = data[key]
        check_layout(g, key, path)
        a = g["attrs"]
        n = int(a["n_points"])
        s_off = g["surface"]["offsets"]
        o_off = g["outline"]["offsets"]
        xy = g["outline"]["xy"].reshape(-1, 2)
        fine = g.get("outline_fine")
        pts = []
        for i in range(n):
            kw: dict[str, Any] = {}
            for name in SCALARS:
                if name not in g and name in _OPTIONAL:
                    kw[name] = _OPTIONAL[name]
                    continue
                v = g[name][i]
                kw[name] = int(v) if name in _INTS else float(v)
            lab = g["label"][i]
            kw["label"] = lab.decode() if isinstance(lab, bytes) else str(lab)
            kw["surface_X1"] = g["surface"]["X1"][s_off[i] : s_off[i + 1]]
            kw["surface_strain"] = g["surface"]["strain"][s_off[i] : s_off[i + 1]]
            kw["outline"] = xy[o_off[i] : o_off[i + 1]]
            if fine is not None:
                f_off = fine["offsets"]
                kw["outline_fine"] = fine["xy"].reshape(-1, 2)[f_off[i] : f_off[i + 1]]
            pts.append(StatePoint(**kw))
        br = StripBranch(
            B=float(a["B"]),
            aspect_ratio=float(a["aspect_ratio"]),
            points=pts,
            status=str(a["status"]),
            message=str(a["message"]),
            wall_time_s=float(a["wall_time_s"]),
            n_unknowns=int(a["n_unknowns"]),
            events=json.loads(a["events"]) if "events" in a else [],
            samples=json.loads(a["samples"]) if "samples" in a else None,
            restart=_restart(path, key, g["restart"]) if "restart" in g else None,
        )
        out.append(br)
    return out


def tracing_outline(point: Any) -> np.ndarray:
    """The outline of a state the optics traces: its fine outline (each element edge
    at sub-points of the P2 field) when the branches file stores one, else the
    outline through the element nodes."""
    fine = getattr(point, "outline_fine", None)
    return point.outline if fine is None else fine


def read_provenance(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The provenance record stored with a branches file."""
    prov = read_h5(path, expected=EXPECTED)["attrs"].get("provenance")
    return json.loads(prov) if prov else {}
