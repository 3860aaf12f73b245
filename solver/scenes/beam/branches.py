"""The beam's bifurcation diagram: the straight branch, branch switching at the
first buckling point along the critical mode, continuation on the buckled branch
and the sulcus nucleating on it at a plate.

Straight branch: the exact homogeneous states (no solve), index from the inertia.
Branch switching (perfect beam): at the first threshold Delta_c (spectrum slicing,
:mod:`.spectrum`) the critical mode phi (lowest constrained eigenvector just
above it) gives the buckled branch's tangent (phi, 0) (a pitchfork: Delta is
stationary along the new branch); its first point solves f = 0 on the hyperplane
<phi, w - w_c> = a (one corrector, :class:`solver.continuation.Corrector`), then
pseudo-arclength continues from there, oriented along the chord. With an
imperfection (:func:`.problem.beam_mesh`) the run starts at Delta = 0 instead and
follows the unfolded branch.

Sulcus nucleation on the buckled branch: the first fold (dDelta/ds changes sign:
a subcritical crease, the loading fold of the strip) or contact corner (a face
node touching the plate: the crease closing onto the mirror) after the
bifurcation; its end strain Delta/L and the inner-face strain at the plate there.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from solver.branch import Branch, StatePoint
from solver.continuation import (
    ArclengthSettings,
    ContinuationPoint,
    Corrector,
    pseudo_arclength,
)
from solver.errors import SolverInputError
from solver.scenes.strip import T_POINT_STRAIN  # quasiconvexity loss, 0.354

from .problem import BeamProblem, beam_mesh
from .spectrum import critical_mode, slice_thresholds

Progress = Callable[[int, int | None, str], None]


@dataclass
class BeamBranch(Branch):
    """One computed branch of the beam ("straight" or "buckled") with its points
    as dicts of :meth:`BeamProblem.measures` plus index and label."""

    kind: str = ""
    rows: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    restart: dict[str, Any] | None = None

    def col(self, name: str) -> np.ndarray:
        return np.array([r[name] for r in self.rows], dtype=float)


@dataclass
class BeamDiagram:
    aspect: float
    B: float
    parameters: dict[str, Any]
    thresholds: list[dict[str, Any]]
    straight: BeamBranch
    buckled: BeamBranch
    nucleation: dict[str, Any] | None
    switch: dict[str, Any]
    wall_time_s: float = 0.0
    states: list[tuple[np.ndarray, float]] = field(default_factory=list, repr=False)
    problem: BeamProblem | None = field(default=None, repr=False)

    def summary(self) -> dict[str, Any]:
        """Headline numbers. ``pitchfork``: "supercritical" if the buckled branch
        leaves the bifurcation toward larger Delta, "subcritical" if toward smaller
        (from the first switched point). ``sulcus_order``: "after buckling" if the
        sulcus nucleates at an end strain above the buckling strain, "before
        buckling" if below it (possible only on a subcritical buckled branch).
        ``quasiconvexity_order``: whether the straight beam reaches the T-point
        strain 0.354 before it buckles."""
        eps_b = self.thresholds[0]["strain"] if self.thresholds else math.nan
        nuc = self.nucleation
        order = None
        if nuc is not None:
            order = "after buckling" if nuc["strain"] >= eps_b else "before buckling"
        dd = self.switch.get("Delta_first_minus_c")
        pitch = None if dd is None else ("supercritical" if dd > 0 else "subcritical")
        return {
            "scene": "beam",
            "aspect": self.aspect,
            "B": self.B,
            "buckling_strain": eps_b,
            "thresholds": self.thresholds,
            "switch": self.switch,
            "pitchfork": pitch,
            "nucleation": nuc,
            "first_fold": next(
                (e for e in self.buckled.events if e["kind"] == "fold"), None
            ),
            "events": self.buckled.events,
            "sulcus_order": order,
            "quasiconvexity_order": (
                "T-point before buckling"
                if eps_b > T_POINT_STRAIN
                else "buckling before the T-point"
            ),
            "buckled_status": self.buckled.status,
            "buckled_message": self.buckled.message,
            "n_points": len(self.buckled.rows),
            "parameters": self.parameters,
            "wall_time_s": self.wall_time_s,
        }


def _row(prob: BeamProblem, w, lam, active, label: str) -> dict[str, Any]:
    m = prob.measures(w, lam, active)
    m["index"] = prob.stability_index(w, lam, active)
    m["label"] = label
    return m


def state_point(prob: BeamProblem, w, lam, active, row: dict[str, Any]) -> StatePoint:
    """The strip's record layout (:class:`solver.branch.StatePoint`) for a beam
    point, lengths in H: ``h`` holds the end-to-end sway, ``plate_force`` the
    compressive end force dE/dDelta, ``strain_x0`` the inner-face strain at the
    plate, ``max_strain_free`` the largest strain on either face outside contact,
    ``surface_*`` the face with the larger strain at X1 = 0, ``outline`` the whole
    deformed boundary."""
    ss = prob.surface_strains(w, lam)
    face = max(ss, key=lambda f: ss[f][1][0])
    X1, strain = ss[face]
    z = prob.full_z(w, lam)
    return StatePoint(
        delta=float(lam), h=row["sway"], energy=row["energy"],
        energy_bulk=row["energy_bulk"], energy_skin=row["energy_skin"],
        plate_force=row["end_force"], index=int(row["index"]),
        n_active_self=row["n_active_self"], n_active_plate=0,
        strain_x0=row["inner_strain"],
        max_strain_free=float(max(np.max(v[1]) for v in ss.values())),
        label=row["label"] if row["label"] in ("fold", "corner") else "regular",
        surface_X1=X1, surface_strain=strain, outline=prob.mp.outline(z),
    )  # fmt: skip


def straight_branch(prob: BeamProblem, strain_max: float, n: int = 60) -> BeamBranch:
    """Homogeneous states at n end strains in [0, strain_max] (with their index)."""
    br = BeamBranch(B=prob.B, aspect_ratio=prob.L, kind="straight",
                    n_unknowns=prob.size, status="complete",
                    message="exact homogeneous states")  # fmt: skip
    act = np.zeros(prob.m, dtype=bool)
    for s in np.linspace(0.0, strain_max, n):
        d = float(s * prob.L)
        w = prob.straight(d)
        br.rows.append(_row(prob, w, d, act, "regular"))
        br.points.append(state_point(prob, w, d, act, br.rows[-1]))
    return br


def nucleation_event(branch: BeamBranch, after_delta: float) -> dict[str, Any] | None:
    """The sulcus on ``branch``: its first contact corner (a face node touching
    the plate: the crease closed onto the mirror) beyond Delta = after_delta, or,
    if the run saw none, its first fold (``kind`` says which)."""
    ev = [e for e in branch.events if e["Delta"] >= after_delta - 1e-12]
    hits = [e for e in ev if e["kind"] == "corner" and e.get("n_active_self", 0)]
    hits = hits or [e for e in ev if e["kind"] == "fold"]
    return dict(hits[0]) if hits else None


def _event_rows(branch: BeamBranch, events) -> list[dict[str, Any]]:
    out = []
    for e in events:
        r = branch.rows[min(e.point_index, len(branch.rows) - 1)]
        out.append({
            "kind": e.kind, "Delta": e.lam, "strain": e.lam / branch.aspect_ratio,
            "point_index": e.point_index, "detail": e.detail,
            "reverses": e.reverses, "inner_strain": r["inner_strain"],
            "index": r["index"], "n_active_self": r["n_active_self"],
        })  # fmt: skip
    return out


def switch_point(
    prob: BeamProblem, strain_c: float, amplitude: float, t_w: np.ndarray | None = None
) -> tuple[np.ndarray, float, np.ndarray, Any]:
    """First point of the buckled branch: f = 0 on <phi, w - w_c> = amplitude
    (phi the critical mode at end strain ``strain_c``, unit in ``prob.inner``;
    ``t_w`` a previously returned phi to reuse). Returns (w, Delta, phi as a
    state vector, corrector result)."""
    dc = strain_c * prob.L
    if t_w is None:
        phi = critical_mode(prob, strain_c, k=1)
        t_w = prob.state_from_z(phi)
        t_w[prob.n_free :] = 0.0
        t_w /= math.sqrt(prob.inner(t_w, t_w))
    wc = prob.straight(dc)
    act0 = np.zeros(prob.m, dtype=bool)
    c = Corrector(tol=1e-10, max_iter=30).solve(
        prob,
        wc + amplitude * t_w,
        dc,
        act0,
        anchor=(wc, dc),
        normal=(t_w, 0.0),
        sigma=amplitude,
    )
    return c.z, float(c.lam), t_w, c


def trace_beam(
    aspect: float,
    B: float = 1e-4,
    *,
    nx: int | None = None,
    ny: int = 12,
    growth: float = 1.25,
    end_h: float | None = None,
    imperfection: float = 0.0,
    element: str = "p2p1-aug",
    kappa: float = 10.0,
    contact_length: float = 1.0,
    strain_stop: float | None = None,
    amplitude: float = 0.02,
    ds: float = 0.02,
    ds_max: float = 0.2,
    max_steps: int = 300,
    max_wall_s: float = 900.0,
    after_nucleation: int = 15,
    progress: Progress | None = None,
) -> BeamDiagram:
    """Bifurcation diagram of the beam of aspect L/H for skin B (module docstring).

    Mesh: ``nx`` columns (default 4 per H, at least 16), ``ny`` rows graded by
    ``growth`` to both faces, columns of ``end_h`` (default B^(1/3) / 1.5, the
    strip's quick rule l_r / 1.5, at most L / nx) at the plates. ``amplitude``:
    the branch-switching offset a along the mode (in the arclength norm, H).
    ``strain_stop``: end strain at which the run stops (default 0.6);
    ``after_nucleation``: points kept once a face touches the
    plate (the sulcus closed).
    """
    t0 = time.perf_counter()
    if not (np.isfinite(B) and B >= 0):
        raise SolverInputError(f"B: expected a skin stiffness >= 0, got {B!r}")
    nx = max(16, int(math.ceil(4 * aspect))) if nx is None else int(nx)
    if end_h is None and B > 0:
        end_h = min(B ** (1.0 / 3.0) / 1.5, aspect / nx)
    mesh = beam_mesh(aspect, nx, ny, growth, imperfection=imperfection, end_h=end_h)
    prob = BeamProblem(mesh, B, element, kappa, contact_length=contact_length)
    params = {
        "aspect": aspect, "B": B, "nx": nx, "ny": ny, "growth": growth,
        "end_h": end_h, "imperfection": imperfection, "element": element,
        "kappa": kappa, "contact_length": contact_length, "amplitude": amplitude,
        "ds": ds, "ds_max": ds_max, "unknowns": prob.size,
    }  # fmt: skip
    # first threshold of the (perfect) straight beam on this mesh
    eps_guess = min(0.45, 3.0 * (math.pi / aspect) ** 2 / 12.0 + 0.01)
    perfect = prob if not imperfection else BeamProblem(
        beam_mesh(aspect, nx, ny, growth, end_h=end_h), B, element, kappa,
        contact_length=contact_length)  # fmt: skip
    th, _, _ = slice_thresholds(perfect, min(0.455, eps_guess), n_scan=8,
                                tol=1e-9, max_thresholds=2)  # fmt: skip
    thresholds = [{"strain": t.strain, "bracket": [t.lo, t.hi],
                   "multiplicity": t.multiplicity} for t in th]  # fmt: skip
    if not th:
        raise SolverInputError(
            f"aspect {aspect}: no instability of the straight beam below strain "
            f"{eps_guess:.3f}"
        )
    eps_c = th[0].strain
    if strain_stop is None:
        strain_stop = 0.6
    straight = straight_branch(perfect, min(0.6, max(strain_stop, 1.5 * eps_c)))
    act0 = np.zeros(prob.m, dtype=bool)
    switch: dict[str, Any] = {"method": "imperfection" if imperfection else "mode"}
    if imperfection:
        w0, d0, direction = prob.straight(0.0), 0.0, 1.0
    else:
        dc = th[0].hi * prob.L
        wc = prob.straight(dc)
        _, _, _, c = switch_point(prob, th[0].hi, amplitude)
        if not c.success:
            raise SolverInputError(f"branch switching failed: {c.message}")
        w0, d0 = c.z, c.lam
        chord = (c.z - wc, c.lam - dc)
        direction = chord
        switch.update(
            Delta_c=dc,
            strain_c=th[0].hi,
            amplitude=amplitude,
            Delta_first=float(c.lam),
            mode_tangent=True,
        )
    buck = BeamBranch(B=B, aspect_ratio=prob.L, kind="buckled", n_unknowns=prob.size)
    states: list[tuple[np.ndarray, float]] = []
    seen = {"nuc": None}

    def on_point(p: ContinuationPoint) -> str | None:
        buck.rows.append(_row(prob, p.z, p.lam, p.active, p.label))
        buck.points.append(state_point(prob, p.z, p.lam, p.active, buck.rows[-1]))
        states.append((np.array(p.z), float(p.lam)))
        if progress is not None:
            progress(len(buck.rows), None,
                     f"L/H={aspect:g} strain={p.lam / prob.L:.4f} "
                     f"inner={buck.rows[-1]['inner_strain']:.3f}")  # fmt: skip
        if buck.rows[-1]["n_active_self"] and seen["nuc"] is None:
            seen["nuc"] = len(buck.rows)  # the crease closed onto the plate
        if seen["nuc"] is not None and len(buck.rows) - seen["nuc"] >= after_nucleation:
            return "past nucleation"
        if time.perf_counter() - t0 > max_wall_s:
            return f"max_wall_s={max_wall_s:g} reached"
        return None

    settings = ArclengthSettings(
        ds=ds, ds_min=1e-7, ds_max=ds_max, lam_min=-1e-9,
        lam_max=strain_stop * prob.L, max_steps=max_steps, tol=1e-9, max_iter=15,
    )  # fmt: skip
    res = pseudo_arclength(prob, w0, d0, settings, active0=act0,
                           direction=direction, callback=on_point)  # fmt: skip
    buck.status, buck.message = res.status, res.message
    buck.events = _event_rows(buck, res.events)
    if not imperfection and buck.rows:
        # tangent check: the first point's offset from the straight state
        r0 = buck.rows[0]
        switch["Delta_first_minus_c"] = r0["delta"] - switch["Delta_c"]
    nuc = nucleation_event(buck, 0.0)
    return BeamDiagram(
        aspect=float(aspect), B=float(B), parameters=params, thresholds=thresholds,
        straight=straight, buckled=buck, nucleation=nuc, switch=switch,
        wall_time_s=time.perf_counter() - t0, states=states, problem=prob,
    )  # fmt: skip
