"""Fold/corner bookkeeping of one S-curve and the fixed-Delta samples of its top
and middle branches (energies in mu0 L_s^2, Delta in L_s)."""

from __future__ import annotations

from typing import Any

import numpy as np

from solver.branch import StatePoint
from solver.continuation import FixedParameter
from solver.newton import newton
from solver.stability import is_stable

from .branch import StripBranch
from .problem import StripProblem


def _interp(x: np.ndarray, y: np.ndarray, xq: np.ndarray) -> np.ndarray:
    o = np.argsort(x)
    return np.interp(xq, x[o], y[o], left=np.nan, right=np.nan)


def fold_and_unloading(branch: StripBranch) -> tuple[int | None, int | None, list]:
    """Point indices of the loading fold (the first fold) and of the unloading
    event (largest Delta after it, once the branch has turned back), and the turning
    events after the fold (folds and reversing corners); None where absent."""
    ev = branch.events
    folds = [e for e in ev if e["kind"] == "fold"]
    if not folds:
        return None, None, []
    iL = folds[0]["point_index"]
    later = [
        e
        for e in ev
        if e["point_index"] > iL and (e["kind"] == "fold" or e.get("reverses"))
    ]
    if not later:
        return iL, None, []
    d = branch.column("delta")
    return iL, iL + int(np.argmax(d[iL:])), later


def analyse_branch(branch: StripBranch, n_barrier: int = 5) -> dict[str, Any]:
    """Fold/corner bookkeeping of one S-curve (see :class:`StripResult`).

    The loading fold is the first fold met while Delta decreases from the start. The
    unloading event (the T point) is the point of largest Delta on the branch after
    it: the end of the self-contacting branch followed upward in Delta. Corners are
    located one contact node at a time, so near it the discrete branch can be a
    sawtooth of reversing corners and folds; ``first_reversal_Delta`` and
    ``n_reversals`` (events where dDelta/ds turns from + to - after the loading fold)
    describe it. Top branch: points before the loading fold; middle: between it and
    the unloading event.
    """
    ev = branch.events
    pts = branch.points
    d = branch.column("delta")
    out: dict[str, Any] = {
        "B": branch.B,
        "loading_fold": None,
        "unloading": None,
        "energy_barrier": None,
    }
    iL, iU, later = fold_and_unloading(branch)
    if iL is None:
        return out
    pL = pts[iL]
    first = next(e for e in ev if e["kind"] == "fold")
    key, value = _loading_fold(first, pL)
    out[key] = value
    if iU is None:
        return out
    pU = pts[iU]
    top = slice(0, iL + 1)
    mid = slice(iL, iU + 1)
    dt, et = d[top], branch.column("energy")[top]
    out["unloading"] = _unloading(branch, iU, later, d, top, dt)
    out["energy_barrier"] = _energy_barrier(branch, pL, pU, d, mid, dt, et, n_barrier)
    return out


def _loading_fold(first: dict[str, Any], pL: StatePoint) -> tuple[str, dict[str, Any]]:
    """The loading fold's entry of :func:`analyse_branch`: ("loading_fold", its
    Delta, h, strain at X = 0 and location), or ("loading_fold_not_located", the
    bracket and the reason) when the search ended without it."""
    if first.get("located") is False or str(first.get("detail", "")).startswith(
        "fold not located"
    ):
        # the search ended without the fold: missing, not a value (the bracket and
        # the reason are kept)
        return "loading_fold_not_located", {
            "bracket_Delta": first.get("bracket_Delta"),
            "detail": first.get("detail", ""),
        }
    return "loading_fold", {
        "Delta": pL.delta,
        "h": pL.h,
        "strain_X0": pL.strain_x0,
        "t_Delta": first.get("t_Delta"),
        "t_Delta_tol": first.get("t_Delta_tol"),
        "index_sides": first.get("index_sides"),
    }


def _unloading(
    branch: StripBranch,
    iU: int,
    later: list,
    d: np.ndarray,
    top: slice,
    dt: np.ndarray,
) -> dict[str, Any]:
    """The unloading event (point ``iU``): its kind, Delta, the first reversal and
    the number of turning events ``later``, h, strains, and the top branch's strain
    at X = 0 at its Delta (the stored sample, else interpolated along ``top``)."""
    pU = branch.points[iU]
    at_U = [e for e in branch.events if e["point_index"] == iU]
    kind_U = at_U[0]["kind"] if at_U else pU.label
    samples = branch.samples or {}
    if samples.get("strain_X0_top_at_unloading") is not None:
        s_top = samples["strain_X0_top_at_unloading"]
    else:
        s_top = _interp(dt, branch.column("strain_x0")[top], np.array([pU.delta]))[0]
    return {
        "kind": kind_U,
        "Delta": pU.delta,
        "first_reversal_Delta": float(d[later[0]["point_index"]]),
        "n_reversals": len(later),
        "h": pU.h,
        "strain_X0": pU.strain_x0,
        "strain_X0_smooth": float(s_top),
        "max_strain_free": pU.max_strain_free,
    }


def _energy_barrier(
    branch: StripBranch,
    pL: StatePoint,
    pU: StatePoint,
    d: np.ndarray,
    mid: slice,
    dt: np.ndarray,
    et: np.ndarray,
    n_barrier: int,
) -> dict[str, Any]:
    """E_mid - E_top at Delta evenly from the loading fold ``pL`` to the unloading
    event ``pU``: the branch's fixed-Delta Newton samples if stored, else
    ``n_barrier`` linear interpolations along the top (``dt``, ``et``) and middle
    (``mid``) branches."""
    samples = branch.samples or {}
    if samples.get("dE") is not None:
        return {
            "fractions": list(samples["fractions"]),
            "Delta": list(samples["Delta"]),
            "dE": list(samples["dE"]),
            "method": "fixed-Delta Newton on both branches",
        }
    fr = np.linspace(0.0, 1.0, n_barrier)
    dq = pL.delta + fr * (pU.delta - pL.delta)
    e_top = _interp(dt, et, dq)
    e_mid = _interp(d[mid], branch.column("energy")[mid], dq)
    return {
        "fractions": fr.tolist(),
        "Delta": dq.tolist(),
        "dE": (e_mid - e_top).tolist(),
        "method": "linear interpolation along the branches",
    }


def sample_branches(
    prob: StripProblem, branch: StripBranch, states: list[tuple], n_barrier: int = 5
) -> dict[str, Any] | None:
    """Energies of the top (smooth, stable) and middle (pendant) branches at Delta
    evenly between the loading fold and the unloading event, each by Newton at fixed
    Delta from the branch's nearest stored state (so no interpolation error), and
    the strain at X = 0 on the top branch at the unloading Delta. The barrier is
    E_mid - E_top (0 at the fold by definition)."""
    if analyse_branch(branch)["unloading"] is None:
        return None
    iL, iU, _ = fold_and_unloading(branch)
    d = branch.column("delta")
    fr = np.linspace(0.0, 1.0, n_barrier)
    dq = d[iL] + fr * (d[iU] - d[iL])
    at = _FixedDelta(prob, states, d)
    mid = (d[iL : iU + 1], branch.column("energy")[iL : iU + 1])
    rows = []
    for f, dv in zip(fr, dq, strict=True):
        if f == 0.0:
            e = branch.points[iL].energy
            rows.append((e, e, 0.0, "fold", None))
            continue
        top = at.measures(dv, 0, iL - 1, stable=True)
        if f == 1.0:
            em, how = branch.points[iU].energy, "corner point"
        else:
            em, how = _mid_energy(at, dv, iL, iU, *mid)
        et = None if top is None else top["energy"]
        dE = None if et is None or em is None or em != em else em - et
        s_top = top["strain_x0"] if f == 1.0 and top is not None else None
        rows.append((et, em, dE, how, s_top))
    e_top, e_mid, dE, how, s_top = (list(c) for c in zip(*rows, strict=True))
    return {
        "fractions": fr.tolist(),
        "Delta": dq.tolist(),
        "E_top": e_top,
        "E_mid": e_mid,
        "dE": dE,
        "E_mid_method": how,
        "strain_X0_top_at_unloading": s_top[-1],
    }


#: a sample's Newton starts on the nearest state's tangent line (an Euler
#: predictor, w + (Delta - Delta_j) / t_Delta t_w) where |t_Delta| is at least this
#: (away from a fold, where the line runs off), else, or when that start fails or
#: lands on the other branch, at the state itself (measured on the full-mesh
#: B = 1e-11 strip diagram: the seven samples' Newton from the states took 24
#: factorizations)
EULER_MIN_TLAM = 1e-2


class _FixedDelta:
    """Equilibria at a fixed Delta from a branch's nearest stored state."""

    def __init__(self, prob: StripProblem, states: list[tuple], d: np.ndarray):
        self.prob, self.states, self.d = prob, states, d

    def measures(
        self, delta: float, lo: int, hi: int, stable: bool
    ) -> dict[str, Any] | None:
        """Newton at fixed Delta from the nearest state of points lo..hi (from its
        tangent line first, :data:`EULER_MIN_TLAM`); its measures, or None if it
        fails or lands on the other branch (index 0 wanted
        on the top branch, > 0 on the middle one: for small B the two are close and
        Newton can slide)."""
        j = lo + int(np.argmin(np.abs(self.d[lo : hi + 1] - delta)))
        w, lam_j, tz, tl, act = self.states[j]
        starts = [w]
        if abs(tl) >= EULER_MIN_TLAM:  # the state's tangent line to Delta first
            starts.insert(0, w + ((delta - lam_j) / tl) * tz)
        for w0 in starts:
            c = newton(self.prob, w0, FixedParameter(delta, act),
                       tol=self.prob.newton_tol(), max_iter=25)  # fmt: skip
            if not c.success:
                continue
            idx = self.prob.stability_index(c.z, c.lam, c.active)
            if is_stable(idx) == stable:
                return self.prob.measures(c.z, c.lam, c.active)
        return None


def _mid_energy(
    at: _FixedDelta,
    delta: float,
    iL: int,
    iU: int,
    d_mid: np.ndarray,
    e_mid: np.ndarray,
) -> tuple[float, str]:
    """The middle branch's energy at ``delta`` and how it was found: by Newton, or
    (where that fails; the middle branch is densely sampled) interpolated."""
    r = at.measures(delta, iL + 1, iU, stable=False)
    if r is not None:
        return r["energy"], "newton"
    return float(_interp(d_mid, e_mid, np.array([delta]))[0]), "interpolated"


def resample_branch(branch: StripBranch, n_barrier: int = 5) -> dict[str, Any] | None:
    """:func:`sample_branches` of a stored branch, on the problem its restart record
    defines and from its stored states (e.g. after joining a resumed run)."""
    if branch.restart is None:
        raise ValueError(f"B={branch.B:g}: no restart record to sample from")
    prob = branch.restart.params.problem()
    return sample_branches(prob, branch, branch.restart.states(), n_barrier)
