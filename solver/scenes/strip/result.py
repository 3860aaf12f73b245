"""The summary of a family of strip diagrams: :class:`StripResult`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .analysis import analyse_branch
from .branch import StripBranch, with_fine_outlines
from .extrapolation import extrapolate_B

BIOT_STRAIN = 1.0 - 0.5436890127  # 0.456311
T_POINT_STRAIN = 0.354
FIT_B_MAX = 1e-9  # the B <= FIT_B_MAX values enter the B -> 0 extrapolations


@dataclass
class StripResult:
    """Branches for each B and their analysis.

    ``summary()``: per B the folds and corners (Delta, h, strain at X = 0), the
    loading fold and unloading corner strains, the energy barrier at Delta evenly
    between them; over B the extrapolated limits of the loading-fold strain
    (``biot_limit``, target 0.456) and of the largest free-surface strain at the
    unloading corner (``t_point_limit``, target 0.354).
    """

    branches: list[StripBranch]
    parameters: dict[str, Any]
    wall_time_s: float = 0.0

    def __post_init__(self) -> None:
        # a P2 displacement (p2p1, p2b-p1dg and their augmented forms: the bubble
        # vanishes on edges) bends each boundary edge into a quadratic: keep it at
        # sub-points for the optics
        if str(self.parameters.get("element", "")).startswith("p2"):
            for b in self.branches:
                with_fine_outlines(b)

    def analyses(self) -> list[dict[str, Any]]:
        return [analyse_branch(b) for b in self.branches]

    def summary(self) -> dict[str, Any]:
        an = self.analyses()
        folds, corners, barrier = _events_and_barriers(self.branches, an)
        Bs = [a["B"] for a in an]
        lf = [
            a["loading_fold"]["strain_X0"] if a["loading_fold"] else math.nan
            for a in an
        ]
        uf = [
            a["unloading"]["max_strain_free"] if a["unloading"] else math.nan
            for a in an
        ]
        us = [
            a["unloading"]["strain_X0_smooth"] if a["unloading"] else math.nan
            for a in an
        ]
        dT = [a["unloading"]["Delta"] if a["unloading"] else math.nan for a in an]
        biot, tpt, t_smooth, t_delta = _limits(Bs, lf, uf, us, dT)
        return {
            "B": Bs,
            "folds": folds,
            "corners": [c for c in corners if c["reverses"]],
            "n_corners": len(corners),
            "energy_barrier": barrier,
            "loading_fold_strain": lf,
            "unloading_max_strain_free": uf,
            "unloading_strain_X0_smooth": us,
            "biot_limit": biot,
            "t_point_limit": tpt,
            "t_point": _t_point_rows(an),
            "t_point_smooth_strain_limit": t_smooth,
            "t_point_Delta_limit": t_delta,
            "status": [b.status for b in self.branches],
            "messages": [b.message for b in self.branches],
            "wall_time_s": self.wall_time_s,
            "wall_time_per_B_s": [b.wall_time_s for b in self.branches],
            "unknowns": [b.n_unknowns for b in self.branches],
            "parameters": self.parameters,
        }

    def arrays(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for i, b in enumerate(self.branches):
            out[f"B_{i}"] = {
                "B": (np.float64(b.B), "mu0 L_s^3"),
                "delta": (b.column("delta"), "L_s"),
                "h": (b.column("h"), "L_s"),
                "energy": (b.column("energy"), "mu0 L_s^2"),
                "plate_force": (b.column("plate_force"), "mu0 L_s"),
                "index": (b.column("index"), "1"),
                "strain_x0": (b.column("strain_x0"), "1"),
                "max_strain_free": (b.column("max_strain_free"), "1"),
            }
        return out


def _event_record(b: StripBranch, e: dict[str, Any]) -> dict[str, Any]:
    """One fold or corner of branch ``b``: B, kind, Delta, h, strain at X = 0 and
    index there; a fold adds the index on each side and its location (a fold not
    located keeps its bracket and no values), a corner whether it reverses, the
    largest free-surface strain and its detail."""
    p = b.points[e["point_index"]]
    rec = {
        "B": b.B,
        "kind": e["kind"],
        "Delta": p.delta,
        "h": p.h,
        "strain_X0": p.strain_x0,
        "index": p.index,
    }
    if e["kind"] == "fold":
        # the index on each side (at the fold itself the Hessian is
        # singular: the count there is not the branch's)
        i = e["point_index"]
        rec["index_sides"] = [
            b.points[j].index if 0 <= j < len(b.points) else None
            for j in (i - 1, i + 1)
        ]
        rec["located"] = e.get("located", True) is not False
        rec["t_Delta"] = e.get("t_Delta")
        rec["t_Delta_tol"] = e.get("t_Delta_tol")
        if not rec["located"]:
            # a missing fold: its bracket, no values
            rec.update(Delta=None, h=None, strain_X0=None, index=None,
                       bracket_Delta=e.get("bracket_Delta"),
                       detail=e.get("detail", ""))  # fmt: skip
    else:
        rec.update(
            reverses=bool(e.get("reverses")),
            max_strain_free=p.max_strain_free,
            detail=e.get("detail", ""),
        )
    return rec


def _events_and_barriers(
    branches: list[StripBranch], analyses: list[dict[str, Any]]
) -> tuple[list[dict], list[dict], list[dict]]:
    """Over all branches: the fold records, the corner records (reversing or not)
    and the energy barriers (with their B)."""
    folds, corners, barrier = [], [], []
    for b, a in zip(branches, analyses, strict=True):
        for e in b.events:
            rec = _event_record(b, e)
            (folds if e["kind"] == "fold" else corners).append(rec)
        if a["energy_barrier"] is not None:
            barrier.append({"B": b.B, **a["energy_barrier"]})
    return folds, corners, barrier


def _limits(
    Bs: list[float],
    lf: list[float],
    uf: list[float],
    us: list[float],
    dT: list[float],
) -> tuple[dict, dict, dict, dict]:
    """The B -> 0 limits of the loading-fold strain ``lf`` (Biot, with target and
    error), of the unloading corner's largest free-surface strain ``uf`` (the T
    point, with target and error), of its smooth-branch strain at X = 0 ``us``
    (with target and error) and of its Delta ``dT``."""
    # fit the asymptotic range only: for B >= 1e-8 the unloading corner starts
    # on several nodes at once and the strains are far from the trend
    # the fits B -> 0 over the skins B > 0; a skinless diagram (B = 0) is the
    # limit itself, set beside each fit (``skinless``, ``fit_minus_skinless``)
    pos = [i for i, b in enumerate(Bs) if b > 0]
    zero = [i for i, b in enumerate(Bs) if b == 0]

    def fit(vals):
        ex = extrapolate_B([Bs[i] for i in pos], [vals[i] for i in pos],
                           B_max=FIT_B_MAX)  # fmt: skip
        if zero:
            v0 = vals[zero[0]]
            ex["skinless"] = None if v0 != v0 else v0
            ex["fit_minus_skinless"] = (
                None
                if ex.get("limit") is None or ex["skinless"] is None
                else ex["limit"] - ex["skinless"]
            )
        return ex

    biot = fit(lf)
    tpt = fit(uf)
    # the T point read as the paper's middle curve: the smooth branch's strain
    # at X = 0 at Delta_T, and Delta_T itself (largest Delta after the turn)
    t_smooth = fit(us)
    t_delta = fit(dT)
    for rec, target in (
        (biot, BIOT_STRAIN),
        (tpt, T_POINT_STRAIN),
        (t_smooth, T_POINT_STRAIN),
    ):
        rec["target"] = target
        rec["error"] = None if rec["limit"] is None else rec["limit"] - target
    return biot, tpt, t_smooth, t_delta


def _t_point_rows(analyses: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per branch with an unloading event: its B, Delta_T, kind, first reversal,
    number of reversals and smooth-branch strain at X = 0."""
    return [
        {
            "B": a["B"],
            "Delta_T": a["unloading"]["Delta"],
            "kind": a["unloading"]["kind"],
            "first_reversal_Delta": a["unloading"]["first_reversal_Delta"],
            "n_reversals": a["unloading"]["n_reversals"],
            "strain_X0_smooth": a["unloading"]["strain_X0_smooth"],
        }
        for a in analyses
        if a["unloading"]
    ]
