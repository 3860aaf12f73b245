"""The beam's branches (:class:`solver.scenes.beam.record.BeamBranch`) to and from
HDF5, in the beam's own named fields, with units.

Layout of ``branches.h5`` of ``sulcus-lab solve beam`` (written atomically through
:mod:`sulcus_lab.io.hdf5`)::

    /attrs: provenance (JSON), format = "sulcus-lab beam branches 2", branches
        (JSON list of the group names: ["straight", "buckled"])
    /straight, /buckled  one group per branch
        attrs: kind, B, aspect_ratio, status, message, wall_time_s, n_unknowns,
            n_points, events (JSON list of {kind, Delta, strain, point_index, ...})
        delta, strain, sway, end_force, inner_strain, strain_upper_0, ...,
            index, n_active_self (n_points,)  one dataset per BeamPoint scalar
            (:data:`solver.scenes.beam.record.SCALARS`, with its units)
        label (n_points,) strings
        surface/offsets (n_points + 1,), X1, strain  the face with the larger
            strain at X1 = 0, concatenated
        outline/offsets (n_points + 1,), xy (sum m_i, 2)  deformed boundaries

Lengths in the thickness H, energies in mu0 H^2, forces in mu0 H per unit depth.
Format 2: format 1 was the strip's layout ("sulcus-lab branches 1", ``h`` holding
the sway, ``plate_force`` the end force); such a file is refused with a one-line
error (re-run ``sulcus-lab solve beam``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from solver.scenes.beam.record import INTS, SCALARS, BeamBranch, BeamPoint
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.branches import ragged
from sulcus_lab.io.hdf5 import Quantity, read_h5, write_h5

FORMAT = "sulcus-lab beam branches 2"
#: What a reader of a beam branches file expects (said when a file is something else).
EXPECTED = "a beam branches .h5 file of `sulcus-lab solve beam`"
#: Attributes every branch group carries.
BRANCH_ATTRS = ("kind", "B", "aspect_ratio", "status", "message", "wall_time_s",
                "n_unknowns", "n_points")  # fmt: skip


def beam_branch_tree(branch: BeamBranch) -> dict[str, Any]:
    """One beam branch as an :func:`sulcus_lab.io.hdf5.write_h5` tree."""
    pts = branch.points
    tree: dict[str, Any] = {
        "attrs": {
            "kind": branch.kind,
            "B": float(branch.B),
            "aspect_ratio": float(branch.aspect_ratio),
            "status": branch.status,
            "message": branch.message,
            "wall_time_s": float(branch.wall_time_s),
            "n_unknowns": int(branch.n_unknowns),
            "n_points": len(pts),
            "events": json.dumps(list(branch.events), default=float),
        }
    }
    for name, units in SCALARS.items():
        dtype = np.int64 if name in INTS else float
        vals = np.array([getattr(p, name) for p in pts], dtype=dtype)
        tree[name] = Quantity(vals, units)
    tree["label"] = np.array([p.label for p in pts], dtype=object)
    off, x1 = ragged([p.surface_X1 for p in pts], None)
    _, strain = ragged([p.surface_strain for p in pts], None)
    tree["surface"] = {"offsets": off, "X1": Quantity(x1, "H"),
                       "strain": Quantity(strain, "1")}  # fmt: skip
    off, xy = ragged([np.asarray(p.outline, float).reshape(-1, 2) for p in pts], 2)
    tree["outline"] = {"offsets": off, "xy": Quantity(xy.reshape(-1, 2), "H")}
    return tree


def write_beam_branches(
    path: str | os.PathLike[str],
    branches: Sequence[BeamBranch],
    provenance: Mapping[str, Any] | None = None,
) -> None:
    """Write the beam's ``branches`` (each under its ``kind``) atomically."""
    kinds = [b.kind for b in branches]
    if len(set(kinds)) != len(kinds) or not all(kinds):
        raise ValueError(f"beam branches need distinct kinds, got {kinds}")
    tree: dict[str, Any] = {"attrs": {"format": FORMAT, "branches": json.dumps(kinds)}}
    for b in branches:
        tree[b.kind] = beam_branch_tree(b)
    write_h5(path, tree, provenance)


def _branch(path: str, key: str, g: Mapping[str, Any]) -> BeamBranch:
    """The branch of group ``/key`` (one-line error naming what is missing)."""
    where = f"{path!r}: /{key}"
    a = g.get("attrs", {})
    for name in BRANCH_ATTRS:
        if name not in a:
            raise PipelineInputError(f"{where}: missing attribute {name}; expected "
                                     f"{EXPECTED}")  # fmt: skip
    n = int(a["n_points"])
    for name in (*SCALARS, "label"):
        if name not in g or isinstance(g[name], Mapping) or len(g[name]) != n:
            raise PipelineInputError(
                f"{where}/{name}: missing or not {n} values; expected {EXPECTED}"
            )
    groups = {"surface": ("offsets", "X1", "strain"), "outline": ("offsets", "xy")}
    for group, names in groups.items():
        node = g.get(group)
        if not isinstance(node, Mapping) or any(k not in node for k in names):
            raise PipelineInputError(f"{where}/{group}: missing or incomplete group; "
                                     f"expected {EXPECTED}")  # fmt: skip
        if len(node["offsets"]) != n + 1:
            raise PipelineInputError(
                f"{where}/{group}/offsets: expected {n + 1} offsets"
            )
    s_off, o_off = g["surface"]["offsets"], g["outline"]["offsets"]
    xy = np.asarray(g["outline"]["xy"]).reshape(-1, 2)
    pts = []
    for i in range(n):
        kw: dict[str, Any] = {
            k: int(g[k][i]) if k in INTS else float(g[k][i]) for k in SCALARS
        }
        lab = g["label"][i]
        kw["label"] = lab.decode() if isinstance(lab, bytes) else str(lab)
        kw["surface_X1"] = g["surface"]["X1"][s_off[i] : s_off[i + 1]]
        kw["surface_strain"] = g["surface"]["strain"][s_off[i] : s_off[i + 1]]
        kw["outline"] = xy[o_off[i] : o_off[i + 1]]
        pts.append(BeamPoint(**kw))
    return BeamBranch(
        B=float(a["B"]), aspect_ratio=float(a["aspect_ratio"]), points=pts,
        status=str(a["status"]), message=str(a["message"]),
        wall_time_s=float(a["wall_time_s"]), n_unknowns=int(a["n_unknowns"]),
        kind=str(a["kind"]), events=json.loads(a["events"]) if "events" in a else [],
    )  # fmt: skip


def read_beam_branches(path: str | os.PathLike[str]) -> dict[str, BeamBranch]:
    """The branches of a file of :func:`write_beam_branches`, by kind."""
    p = os.fspath(path)
    if not os.path.exists(p):
        raise PipelineInputError(f"beam branches file {p!r} does not exist")
    data = read_h5(p, expected=EXPECTED)
    fmt = data["attrs"].get("format")
    if fmt != FORMAT:
        hint = (" (format 1, the strip's layout: re-run `sulcus-lab solve beam`)"
                if fmt == "sulcus-lab branches 1" else "")  # fmt: skip
        raise PipelineInputError(
            f"{p!r}: attribute format={fmt!r}, expected {FORMAT!r}{hint}"
        )
    try:
        kinds = json.loads(data["attrs"]["branches"])
    except (KeyError, TypeError, ValueError) as exc:
        raise PipelineInputError(
            f"{p!r}: attribute branches: expected a JSON list of group names ({exc})"
        ) from exc
    missing = [k for k in kinds if not isinstance(data.get(k), Mapping)]
    if missing:
        raise PipelineInputError(f"{p!r}: /{missing[0]}: missing group; expected "
                                 f"{EXPECTED}")  # fmt: skip
    return {k: _branch(p, k, data[k]) for k in kinds}
