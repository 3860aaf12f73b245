"""The ``traj.h5`` file of ``sulcus-lab solve dynamics`` (format
``sulcus-lab-dynamics/1``): :class:`DynamicsRun` (the flows of one B, what
:func:`sulcus_lab.pipeline.dynamics.solve_dynamics` returns), :func:`write_trajectory`
and :func:`read_trajectory`.

Per flow a group with the step table (t, Δt, energy, dissipation, energy-inequality
defect, velocity), the sulcus size against t, the states at chosen times
(continuation states w, active sets and deformed outlines, enough to ray-trace them),
the upper-surface profiles and the fits; root attributes say the units: lengths L_s,
energies μ0 L_s² (whole slab, per unit depth), time η L_s²/μ0 (η the drag
coefficient of η ∂x/∂t = ∇·S).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.hdf5 import Quantity, read_h5, write_h5
from sulcus_lab.io.jsonable import jsonable

FORMAT = "sulcus-lab-dynamics/1"
TIME_UNIT = "eta L_s^2/mu0"
KINDS = ("loading", "unloading")


@dataclass
class DynamicsRun:
    """Flows of one B: ``flows[kind]`` (:class:`solver.flow.strip_flow.StripFlow`),
    ``analyses[kind]`` (:func:`sulcus_lab.pipeline.dynamics.analyse_flow`),
    ``stored[kind]`` the indices of the steps whose states go to the file,
    ``outlines[kind]`` their deformed outlines."""

    B: float
    W: float
    scene: dict[str, Any]
    branch: dict[str, Any]
    flows: dict[str, Any] = field(default_factory=dict)
    analyses: dict[str, dict[str, Any]] = field(default_factory=dict)
    stored: dict[str, np.ndarray] = field(default_factory=dict)
    outlines: dict[str, list[np.ndarray]] = field(default_factory=dict)
    wall_time_s: float = 0.0


def _padded(arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    n = max(a.shape[0] for a in arrays)
    out = np.full((len(arrays), n, 2), np.nan)
    for i, a in enumerate(arrays):
        out[i, : a.shape[0]] = a
    return out, np.array([a.shape[0] for a in arrays])


def _kind_tree(run: DynamicsRun, kind: str) -> dict[str, Any]:
    """The group of one flow in ``traj.h5`` (over 80 lines: the file's layout written
    out as one literal tree, every dataset with its unit)."""
    fl = run.flows[kind]
    an = run.analyses[kind]
    r = fl.flow
    idx = run.stored[kind]
    pos = {s: i for i, s in enumerate(r.state_steps)}
    t = fl.times
    outline, n_out = _padded(run.outlines[kind])
    scalars = {k: v for k, v in an.items() if k not in ("collapse", "growth")}
    if "growth" in an:
        scalars["growth"] = {
            k: v for k, v in an["growth"].items() if k not in ("series", "contact")
        }
        scalars["growth"]["contact"] = {
            k: v for k, v in an["growth"]["contact"].items()
            if k != "contact_over_depth"
        }  # fmt: skip
    tree: dict[str, Any] = {
        "attrs": {
            "NX_class": "NXentry",
            "kind": kind,
            "delta": fl.start.delta,
            "delta_event": fl.start.delta_event,
            "d_delta": fl.start.d_delta,
            "eps": fl.start.eps,
            "analysis": jsonable(scalars),
        },
        "steps": {
            "attrs": {"NX_class": "NXdata", "signal": "energy", "axes": ("t",)},
            "t": Quantity(t, TIME_UNIT),
            "dt": Quantity(np.r_[0.0, r.column("dt")], TIME_UNIT),
            "energy": Quantity(r.energies, "mu0 L_s^2", "energy (whole slab)"),
            "dissipation": Quantity(
                np.r_[0.0, r.column("dissipation")],
                "mu0 L_s^2",
                "|x_n+1 - x_n|^2_M / dt per step",
            ),
            "defect": Quantity(
                np.r_[0.0, r.column("defect")],
                "mu0 L_s^2",
                "E_n+1 + |dx|^2_M/(2 dt) - E_n (<= 0)",
            ),
            "velocity": Quantity(
                np.r_[np.nan, r.column("velocity")], f"L_s^2 / ({TIME_UNIT})"
            ),
            "newton_iterations": np.r_[0, r.column("iterations")].astype(int),
        },
        "size": {
            "attrs": {"NX_class": "NXdata", "signal": "depth", "axes": ("t",)},
            "t": Quantity(t, TIME_UNIT),
            **{k: Quantity(v, "L_s") for k, v in fl.size.items()},
            "plate_force": Quantity(fl.measures["plate_force"], "mu0 L_s"),
            "n_active_self": fl.measures["n_active_self"].astype(int),
        },
        "states": {
            "attrs": {"NX_class": "NXcollection"},
            "step": idx,
            "t": Quantity(t[idx], TIME_UNIT),
            "depth": Quantity(fl.size["depth"][idx], "L_s"),
            "w": np.array([r.states[pos[i]] for i in idx]),
            "active": np.array([r.actives[pos[i]] for i in idx]).astype(np.int8),
            "outline": Quantity(outline, "L_s", "deformed outline (x1, x2)"),
            "outline_n": n_out,
        },
        "profiles": {
            "attrs": {"NX_class": "NXcollection"},
            "X1": Quantity(fl.profile_X1, "L_s", "reference abscissa on Gamma"),
            "x": Quantity(fl.profiles, "L_s", "upper-surface positions per step"),
            "x_s": Quantity(fl.profile_s, "L_s", "fold state x_s(Delta*)"),
        },
    }  # fmt: skip
    if "growth" in an:
        g = an["growth"]["series"]
        tree["growth"] = {
            "attrs": {
                "NX_class": "NXdata",
                "signal": "Lambda",
                "axes": ("l",),
                "note": "per step n -> n+1 at l = (l_n + l_n+1)/2 "
                "(solver.flow.growth)",
            },
            "l": Quantity(g["l"], "L_s", "sulcus depth from the flow's start"),
            "t": Quantity(g["t"], TIME_UNIT),
            "Lambda": Quantity(g["Lambda"], f"L_s^2 / ({TIME_UNIT})", "d(l^2)/dt"),
            "beta_Lambda": Quantity(
                g["beta_Lambda"], "1", "1 / (2 - dln Lambda / dln l)"
            ),
            "c_eff": Quantity(g["c_eff"], "mu0", "-E'(l) / (2 l)"),
            "friction": Quantity(
                g["friction"], f"mu0 ({TIME_UNIT})", "D / (l^2 ldot^2)"
            ),
            "contact_length": Quantity(fl.size["contact_length"], "L_s"),
            "contact_over_depth": Quantity(
                an["growth"]["contact"]["contact_over_depth"], "1",
                "contact length / depth per step (index 0 = start)",
            ),
        }  # fmt: skip
    if "collapse" in an:
        c = an["collapse"]
        tree["collapse"] = {
            "attrs": {
                "NX_class": "NXcollection",
                "spread_scaled": list(c["spread_scaled"]),
                "spread_unscaled": list(c["spread_unscaled"]),
            },
            "steps": np.asarray(c["steps"], dtype=int),
            "xi": Quantity(c["xi"], "1", "X1 / l"),
            "v": Quantity(c["v"], "1", "(x - x_s) / l"),
        }
    return tree


def write_trajectory(
    path: str | os.PathLike[str], run: DynamicsRun, prov: dict[str, Any]
) -> Path:
    """Write ``run`` to ``path`` (atomically; layout in the module docstring)."""
    tree: dict[str, Any] = {
        "attrs": {
            "format": FORMAT,
            "B": run.B,
            "W": run.W,
            "aspect_ratio": 1.0 / run.W,
            "l_r": run.B ** (1.0 / 3.0),
            "length_unit": "L_s",
            "energy_unit": "mu0 L_s^2 (whole slab, per unit depth)",
            "time_unit": TIME_UNIT,
            "law": "L2 gradient flow: <dx/dt, v>_L2 = -dE[v] under J = 1 and contact",
            "metric": "consistent P2 mass matrix on the free displacement dofs",
            "scheme": "backward Euler, one Newton/active-set minimisation per step",
            "scene": jsonable(run.scene),
            "branch": jsonable(run.branch),
            "kinds": tuple(run.flows),
            "wall_time_s": run.wall_time_s,
        }
    }
    for kind in run.flows:
        tree[kind] = _kind_tree(run, kind)
    path = Path(path)
    write_h5(path, tree, prov)
    return path


def read_trajectory(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a ``traj.h5`` of ``sulcus-lab solve dynamics``; anything else raises a
    one-line :class:`PipelineInputError` naming the file and what was expected."""
    expected = "a traj.h5 file of `sulcus-lab solve dynamics`"
    data = read_h5(path, expected)
    fmt = data["attrs"].get("format")
    if isinstance(fmt, bytes):
        fmt = fmt.decode()
    if fmt != FORMAT:
        raise PipelineInputError(
            f"{os.fspath(path)}: format {fmt!r}, expected {FORMAT!r} ({expected})"
        )
    for kind in KINDS:
        if kind in data:
            a = data[kind]["attrs"].get("analysis")
            data[kind]["analysis"] = json.loads(a) if isinstance(a, str) else a
    return data
