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
from typing import Any

import numpy as np

from solver.continuation import (
    ArclengthSettings,
    ContinuationPoint,
    Corrector,
    pseudo_arclength,
)
from solver.errors import SolverInputError

from .problem import BeamProblem, beam_mesh
from .record import BeamBranch, BeamDiagram, BeamPoint
from .spectrum import critical_mode, slice_thresholds

Progress = Callable[[int, int | None, str], None]


def beam_point(prob: BeamProblem, w, lam, active, label: str) -> BeamPoint:
    """The record of a beam point (:class:`.record.BeamPoint`, lengths in H): the
    measures of :meth:`BeamProblem.measures`, the index, ``max_face_strain`` the
    largest strain on either face, ``surface_*`` the face with the larger strain
    at X1 = 0, ``outline`` the whole deformed boundary."""
    m = prob.measures(w, lam, active)
    index = prob.stability_index(w, lam, active)
    ss = prob.surface_strains(w, lam)
    face = max(ss, key=lambda f: ss[f][1][0])
    X1, strain = ss[face]
    z = prob.full_z(w, lam)
    return BeamPoint(
        delta=float(lam), strain=m["strain"], sway=m["sway"],
        end_force=m["end_force"], inner_strain=m["inner_strain"],
        strain_upper_0=m["strain_upper_0"], strain_upper_L=m["strain_upper_L"],
        strain_lower_0=m["strain_lower_0"], strain_lower_L=m["strain_lower_L"],
        max_face_strain=float(max(np.max(v[1]) for v in ss.values())),
        energy=m["energy"], energy_bulk=m["energy_bulk"],
        energy_skin=m["energy_skin"], index=int(index),
        n_active_self=m["n_active_self"],
        label=label if label in ("fold", "corner") else "regular",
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
        br.points.append(beam_point(prob, prob.straight(d), d, act, "regular"))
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
        r = branch.points[min(e.point_index, len(branch.points) - 1)]
        out.append({
            "kind": e.kind, "Delta": e.lam, "strain": e.lam / branch.aspect_ratio,
            "point_index": e.point_index, "detail": e.detail,
            "reverses": e.reverses, "inner_strain": r.inner_strain,
            "index": r.index, "n_active_self": r.n_active_self,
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


def _first_thresholds(perfect: BeamProblem, aspect: float) -> tuple[list, list]:
    """The first two thresholds of the (perfect) straight beam on this mesh by
    spectrum slicing, and their records (strain, bracket, multiplicity)."""
    eps_guess = min(0.45, 3.0 * (math.pi / aspect) ** 2 / 12.0 + 0.01)
    th, _, _ = slice_thresholds(perfect, min(0.455, eps_guess), n_scan=8,
                                tol=1e-9, max_thresholds=2)  # fmt: skip
    thresholds = [{"strain": t.strain, "bracket": [t.lo, t.hi],
                   "multiplicity": t.multiplicity} for t in th]  # fmt: skip
    if not th:
        raise SolverInputError(
            f"aspect {aspect}: no instability of the straight beam below strain "
            f"{eps_guess:.3f}"
        )
    return th, thresholds


def _branch_start(
    prob: BeamProblem, first, amplitude: float, imperfection: float
) -> tuple[np.ndarray, float, Any, dict[str, Any]]:
    """(w0, Delta0, direction, switch record) of the buckled branch's first point:
    the switched point off the first threshold ``first`` (perfect beam) or the
    unloaded state (imperfect beam)."""
    switch: dict[str, Any] = {"method": "imperfection" if imperfection else "mode"}
    if imperfection:
        return prob.straight(0.0), 0.0, 1.0, switch
    dc = first.hi * prob.L
    wc = prob.straight(dc)
    _, _, _, c = switch_point(prob, first.hi, amplitude)
    if not c.success:
        raise SolverInputError(f"branch switching failed: {c.message}")
    switch.update(
        Delta_c=dc,
        strain_c=first.hi,
        amplitude=amplitude,
        Delta_first=float(c.lam),
        mode_tangent=True,
    )
    return c.z, c.lam, (c.z - wc, c.lam - dc), switch


def _follow_buckled(
    prob: BeamProblem,
    w0,
    d0,
    direction,
    *,
    ds: float,
    ds_max: float,
    lam_max: float,
    max_steps: int,
    after_nucleation: int,
    stop: Callable[[int], str | None],
    progress: Progress | None,
) -> tuple[BeamBranch, list[tuple[np.ndarray, float]]]:
    """Pseudo-arclength continuation of the buckled branch from (w0, Delta0) up to
    Delta = ``lam_max``, stopped ``after_nucleation`` points after a face first
    touches a plate or when ``stop`` says so; the branch and its states."""
    buck = BeamBranch(B=prob.B, aspect_ratio=prob.L, kind="buckled",
                      n_unknowns=prob.size)  # fmt: skip
    states: list[tuple[np.ndarray, float]] = []
    seen = {"nuc": None}

    def on_point(p: ContinuationPoint) -> str | None:
        pt = beam_point(prob, p.z, p.lam, p.active, p.label)
        buck.points.append(pt)
        states.append((np.array(p.z), float(p.lam)))
        n = len(buck.points)
        if progress is not None:
            progress(n, None, f"L/H={prob.L:g} strain={p.lam / prob.L:.4f} "
                     f"inner={pt.inner_strain:.3f}")  # fmt: skip
        if pt.n_active_self and seen["nuc"] is None:
            seen["nuc"] = n  # the crease closed onto the plate
        if seen["nuc"] is not None and n - seen["nuc"] >= after_nucleation:
            return "past nucleation"
        return stop(n)

    settings = ArclengthSettings(
        ds=ds, ds_min=1e-7, ds_max=ds_max, lam_min=-1e-9, lam_max=lam_max,
        max_steps=max_steps, tol=1e-9, max_iter=15,
    )  # fmt: skip
    res = pseudo_arclength(prob, w0, d0, settings,
                           active0=np.zeros(prob.m, dtype=bool),
                           direction=direction, callback=on_point)  # fmt: skip
    buck.status, buck.message = res.status, res.message
    buck.events = _event_rows(buck, res.events)
    return buck, states


def follow_beam(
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
    perfect = prob if not imperfection else BeamProblem(
        beam_mesh(aspect, nx, ny, growth, end_h=end_h), B, element, kappa,
        contact_length=contact_length)  # fmt: skip
    th, thresholds = _first_thresholds(perfect, aspect)
    eps_c = th[0].strain
    if strain_stop is None:
        strain_stop = 0.6
    straight = straight_branch(perfect, min(0.6, max(strain_stop, 1.5 * eps_c)))
    w0, d0, direction, switch = _branch_start(prob, th[0], amplitude, imperfection)

    def stop(n_points: int) -> str | None:
        if time.perf_counter() - t0 > max_wall_s:
            return f"max_wall_s={max_wall_s:g} reached"
        return None

    buck, states = _follow_buckled(
        prob, w0, d0, direction, ds=ds, ds_max=ds_max, lam_max=strain_stop * prob.L,
        max_steps=max_steps, after_nucleation=after_nucleation, stop=stop,
        progress=progress,
    )  # fmt: skip
    if not imperfection and buck.points:
        # tangent check: the first point's offset from the straight state
        switch["Delta_first_minus_c"] = buck.points[0].delta - switch["Delta_c"]
    nuc = nucleation_event(buck, 0.0)
    return BeamDiagram(
        aspect=float(aspect), B=float(B), parameters=params, thresholds=thresholds,
        straight=straight, buckled=buck, nucleation=nuc, switch=switch,
        wall_time_s=time.perf_counter() - t0, states=states, problem=prob,
    )  # fmt: skip
