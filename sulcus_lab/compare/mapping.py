"""Experiment <-> simulation: units, and the states a loading protocol visits.

Units. The solver is dimensionless with mu0 = 1 and lengths in L_s; for an experiment
``L_s = sample.length_mm``:

    gap_mm  = delta * L_s[mm]
    force_N = mu0[Pa] * L_s[m] * width[m] * f

where ``f`` is the simulated plate force per unit depth in units of mu0 L_s (plane
strain: the slab's width along the bending axis z multiplies it) and
``mu0 = 1e3 * sample.shear_modulus_kPa``.

States. The computed diagram has a smooth (top) branch and a sulcus (bottom) branch,
each with stable (index 0) and unstable parts. Quasi-static loading follows the one-way
hysteresis of the paper: while the gap decreases the slab stays on the stable smooth
branch down to the loading fold (the smallest gap of that stable branch); a step beyond
it jumps to the stable sulcus branch. On unloading the slab follows the sulcus branch
back until it ends (corner / T point: the largest gap of the stable sulcus branch); past
it the sulcus has vanished and the slab is on the smooth branch again.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from analysis.config import parse_experiment
from solver.stability import is_stable
from sulcus_lab.compare.force_model import branch_force_model
from sulcus_lab.errors import PipelineInputError

if TYPE_CHECKING:
    from sulcus_lab.compare.force_model import ForceModel

SMOOTH = "smooth"
SULCUS = "sulcus"


def delta_to_gap_mm(delta: object, length_mm: float) -> np.ndarray:
    """``gap_mm = delta * length_mm`` (delta in units of L_s)."""
    _check_positive("length_mm", length_mm)
    return np.asarray(delta, dtype=float) * length_mm


def gap_mm_to_delta(gap_mm: object, length_mm: float) -> np.ndarray:
    """``delta = gap_mm / length_mm`` (the inverse of :func:`delta_to_gap_mm`)."""
    _check_positive("length_mm", length_mm)
    return np.asarray(gap_mm, dtype=float) / length_mm


def force_scale_N(shear_modulus_kPa: float, length_mm: float, width_mm: float) -> float:
    """``mu0 * L_s * width`` in N: the physical force of a unit simulated plate force.

    ``mu0`` in Pa (``1e3 * shear_modulus_kPa``), ``L_s`` and ``width`` in m.
    """
    for name, v in (
        ("shear_modulus_kPa", shear_modulus_kPa),
        ("length_mm", length_mm),
        ("width_mm", width_mm),
    ):
        _check_positive(name, v)
    return 1e3 * shear_modulus_kPa * (1e-3 * length_mm) * (1e-3 * width_mm)


def plate_force_to_N(
    plate_force: object, shear_modulus_kPa: float, length_mm: float, width_mm: float
) -> np.ndarray:
    """``force_N = mu0 * L_s * width * f``; ``f`` per unit depth in mu0 L_s."""
    return np.asarray(plate_force, dtype=float) * force_scale_N(
        shear_modulus_kPa, length_mm, width_mm
    )


def _check_positive(name: str, v: float) -> None:
    if not (isinstance(v, (int, float, np.floating, np.integer)) and np.isfinite(v)):
        raise PipelineInputError(f"`{name}` must be a finite number, got {v!r}.")
    if v <= 0:
        raise PipelineInputError(f"`{name}` must be > 0, got {v!r}.")


@dataclass(frozen=True)
class BranchData:
    """A computed bifurcation diagram as plain arrays, one entry per state point.

    Attributes
    ----------
    delta : plate separation (L_s).
    index : stability index (number of negative constrained-Hessian directions;
        0 = stable).
    h : minimum height of the inner surface (L_s).
    plate_force : plate force per unit depth (mu0 L_s).
    branch : branch-type label per point, "smooth" or "sulcus" (other labels, e.g. of
        a connecting unstable branch, are kept but never visited).
    plate_force_slope : dF/dDelta per point (mu0; NaN where not computed), for the
        Hermite force model (:mod:`sulcus_lab.compare.force_model`).
    point_label : the solver's point label ("regular", "corner", "fold").
    """

    delta: np.ndarray
    index: np.ndarray
    h: np.ndarray
    plate_force: np.ndarray
    branch: np.ndarray
    plate_force_slope: np.ndarray | None = None
    point_label: np.ndarray | None = None

    @classmethod
    def from_arrays(
        cls,
        delta: object,
        index: object,
        h: object,
        plate_force: object,
        branch: object,
        plate_force_slope: object | None = None,
        point_label: object | None = None,
    ) -> BranchData:
        """Validate and build; every array must have the same length (the slopes
        default to NaN, the point labels to "regular")."""
        d = np.asarray(delta, dtype=float)
        idx = np.asarray(index)
        hh = np.asarray(h, dtype=float)
        f = np.asarray(plate_force, dtype=float)
        lab = np.asarray(branch).astype(str)
        slope = (
            np.full(d.shape, np.nan)
            if plate_force_slope is None
            else np.asarray(plate_force_slope, dtype=float)
        )
        plab = (
            np.full(d.shape, "regular")
            if point_label is None
            else np.asarray(point_label).astype(str)
        )
        for name, arr in (
            ("index", idx),
            ("h", hh),
            ("plate_force", f),
            ("branch", lab),
            ("plate_force_slope", slope),
            ("point_label", plab),
        ):
            if arr.shape != d.shape:
                raise PipelineInputError(
                    f"branch data: `{name}` has shape {arr.shape}, expected the shape "
                    f"of `delta`, {d.shape}."
                )
        if d.ndim != 1:
            raise PipelineInputError(
                f"branch data: `delta` must be one-dimensional, got shape {d.shape}."
            )
        for name, arr in (("delta", d), ("h", hh), ("plate_force", f)):
            if not np.all(np.isfinite(arr)):
                raise PipelineInputError(
                    f"branch data: `{name}` has non-finite values."
                )
        if idx.dtype.kind not in "iu":
            if not np.all(np.equal(np.mod(idx.astype(float), 1), 0)):
                raise PipelineInputError(
                    "branch data: `index` must hold integers (numbers of negative "
                    "directions)."
                )
            idx = idx.astype(int)
        br = cls(
            delta=d,
            index=idx,
            h=hh,
            plate_force=f,
            branch=lab,
            plate_force_slope=slope,
            point_label=plab,
        )
        for label in (SMOOTH, SULCUS):
            if not np.any(br.stable(label)):
                raise PipelineInputError(
                    f"branch data: no stable point (index 0) labelled {label!r}; "
                    "labels found: "
                    f"{sorted(set(lab.tolist()))}. Both a stable smooth and a "
                    "stable sulcus branch are needed to follow the hysteresis."
                )
        return br

    def stable(self, label: str) -> np.ndarray:
        """Mask of the stable points of the branch ``label``."""
        return (self.branch == label) & is_stable(self.index)

    @property
    def loading_fold_delta(self) -> float:
        """Smallest delta of the stable smooth branch: the loading fold."""
        return float(self.delta[self.stable(SMOOTH)].min())

    @property
    def vanishing_delta(self) -> float:
        """Largest delta of the stable sulcus branch: where the sulcus vanishes."""
        return float(self.delta[self.stable(SULCUS)].max())

    def curve(
        self, label: str
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The stable part of a branch sorted by delta: ``(delta, h, f, point_ids)``.

        Repeated deltas keep the first point.
        """
        ids = np.flatnonzero(self.stable(label))
        ids = ids[np.argsort(self.delta[ids], kind="stable")]
        _, first = np.unique(self.delta[ids], return_index=True)
        ids = ids[np.sort(first)]
        return self.delta[ids], self.h[ids], self.plate_force[ids], ids

    def force_model(
        self, label: str, length_mm: float, source: str = "branch"
    ) -> ForceModel:
        """The stable part of branch ``label`` as a Hermite
        :class:`sulcus_lab.compare.force_model.ForceModel` of the gap (mm); the smooth
        branch ends at the loading fold (its square-root zone takes no slope)."""
        d, _, f, ids = self.curve(label)
        return branch_force_model(
            d,
            f,
            self.plate_force_slope[ids],
            self.point_label[ids],
            ids,
            length_mm,
            source=f"{source}, {label} branch",
            fold_delta=self.loading_fold_delta if label == SMOOTH else None,
        )


@dataclass(frozen=True)
class StateMap:
    """States visited by a sequence of plate gaps.

    Attributes
    ----------
    gap_mm, delta : the steps (mm, L_s).
    branch : "smooth" or "sulcus" per step.
    point : id of the nearest computed point of that branch (into the BranchData
        arrays), e.g. to pick a shape to ray-trace.
    h : minimum height interpolated on that branch at the step's delta (L_s).
    plate_force : plate force interpolated likewise (mu0 L_s).
    formation_steps : steps where the slab jumps to the sulcus branch.
    vanishing_steps : first steps back on the smooth branch after a sulcus.
    status, message : 0 when every step lies inside its branch's range; 1 when some
        step lies outside and its values are clamped to the branch end (listed in
        ``message``).
    """

    gap_mm: np.ndarray
    delta: np.ndarray
    branch: np.ndarray
    point: np.ndarray
    h: np.ndarray
    plate_force: np.ndarray
    formation_steps: list[int]
    vanishing_steps: list[int]
    status: int
    message: str


def map_steps(gap_mm: object, branches: BranchData, length_mm: float) -> StateMap:
    """Follow the one-way hysteresis along the plate gaps ``gap_mm`` (in step order).

    The slab starts on the smooth branch. A step with ``delta < loading_fold_delta``
    while on the smooth branch jumps to the sulcus branch (formation); a step with
    ``delta > vanishing_delta`` while on the sulcus branch returns to the smooth branch
    (vanishing). Otherwise the slab stays on its branch, whatever the direction of the
    step (the sulcus does not vanish on a partial unloading, nor re-form on the smooth
    branch before the fold).
    """
    g = np.asarray(gap_mm, dtype=float)
    if g.ndim != 1 or g.size == 0 or not np.all(np.isfinite(g)):
        raise PipelineInputError(
            "`gap_mm` must be a non-empty one-dimensional array of finite gaps, got "
            f"shape {g.shape}."
        )
    d = gap_mm_to_delta(g, length_mm)
    fold, vanish = branches.loading_fold_delta, branches.vanishing_delta
    curves = {lab: branches.curve(lab) for lab in (SMOOTH, SULCUS)}
    state = SMOOTH
    labels, points, hs, fs = [], [], [], []
    formation, vanishing, clamped = [], [], []
    for k, dk in enumerate(d):
        if state == SMOOTH and dk < fold:
            state = SULCUS
            formation.append(k)
        elif state == SULCUS and dk > vanish:
            state = SMOOTH
            vanishing.append(k)
        cd, ch, cf, ids = curves[state]
        if dk < cd[0] or dk > cd[-1]:
            clamped.append(k)
        labels.append(state)
        points.append(int(ids[np.argmin(np.abs(cd - dk))]))
        hs.append(float(np.interp(dk, cd, ch)))
        fs.append(float(np.interp(dk, cd, cf)))
    status = 0
    message = (
        f"{g.size} steps mapped; loading fold at {fold * length_mm:g} mm, sulcus "
        f"vanishes above {vanish * length_mm:g} mm."
    )
    if clamped:
        status = 1
        message += (
            f" {len(clamped)} step(s) lie outside their branch's computed range and "
            f"were clamped to its end (first: step {clamped[0]}, gap "
            f"{g[clamped[0]]:g} mm)."
        )
    return StateMap(
        gap_mm=g,
        delta=d,
        branch=np.array(labels),
        point=np.array(points, dtype=int),
        h=np.array(hs),
        plate_force=np.array(fs),
        formation_steps=formation,
        vanishing_steps=vanishing,
        status=status,
        message=message,
    )


@dataclass(frozen=True)
class SceneParameters:
    """Dimensionless strip scene of an experiment.

    Attributes
    ----------
    length_mm : L_s, the length unit of the simulation (mm).
    aspect_ratio : L_s / W_s (``sample.length_mm / sample.thickness_mm``).
    B : skin stiffness ``B0 / (mu0 L_s^3) = (l_r / L_s)**3``.
    regularization_length_mm : ``l_r = (B0 / mu0)**(1/3) = B**(1/3) L_s`` (mm).
    """

    length_mm: float
    aspect_ratio: float
    B: float
    regularization_length_mm: float


def scene_parameters(
    length_mm: float,
    thickness_mm: float,
    B: float | None = None,
    regularization_length_mm: float | None = None,
) -> SceneParameters:
    """Map a sample to the strip scene: ``aspect_ratio = L_s / W_s`` and
    ``B = (l_r / L_s)**3``; give exactly one of ``B`` or ``regularization_length_mm``.

    The paper used B = 1e-11 and quotes l_r ~ 18 um; by the definition
    ``l_r = B**(1/3) L_s`` that holds for L_s ~ 84 mm, while L_s = 36 mm gives
    7.8 um. This function applies the definition.
    """
    _check_positive("length_mm", length_mm)
    _check_positive("thickness_mm", thickness_mm)
    if (B is None) == (regularization_length_mm is None):
        raise PipelineInputError(
            "give exactly one of `B` and `regularization_length_mm`, got "
            f"B={B!r}, regularization_length_mm={regularization_length_mm!r}."
        )
    if B is not None:
        _check_positive("B", B)
        lr = B ** (1 / 3) * length_mm
    else:
        _check_positive("regularization_length_mm", regularization_length_mm)
        lr = float(regularization_length_mm)
        B = (lr / length_mm) ** 3
    return SceneParameters(
        length_mm=float(length_mm),
        aspect_ratio=float(length_mm / thickness_mm),
        B=float(B),
        regularization_length_mm=float(lr),
    )


#: relative difference of aspect ratios L_s/W_s accepted between a diagram and a slab
ASPECT_RTOL = 0.01


def check_aspect_ratio(
    diagram_aspect: float, length_mm: float, thickness_mm: float, source: str
) -> None:
    """Refuse a diagram computed for another slab shape: its ``aspect_ratio``
    (L_s/W_s, recorded in branches.h5) must match the folder's sample
    ``length_mm / thickness_mm`` to ``ASPECT_RTOL``."""
    sample = float(length_mm) / float(thickness_mm)
    a = float(diagram_aspect)
    if not abs(a - sample) <= ASPECT_RTOL * sample:
        raise PipelineInputError(
            f"{source}: the diagram is for a slab of aspect ratio L_s/W_s = {a:.4g}, "
            f"the folder's sample is {length_mm:g} × {thickness_mm:g} mm "
            f"(L_s/W_s = {sample:.4g}); make a diagram for this slab with "
            "`sulcus-lab solve strip --experiment DIR --out SIM`"
        )


#: aspect ratios L_s/W_s the strip scene is made for (mesh rules scale with W)
ASPECT_RANGE = (4.0, 20.0)
PAPER_B = 1e-11


def strip_scene_of(
    folder: Path, Bs: list[float] | None = None
) -> tuple[list[float], float]:
    """(B values, W = W_s/L_s) of the strip scene for the sample in
    ``folder/experiment.toml``: ``Bs`` when given, else from the sample's
    ``regularization_length_mm`` (B = (l_r/L_s)**3) or ``skin_B``, else
    :data:`PAPER_B`; refused (one line) outside :data:`ASPECT_RANGE`."""
    exp, problems = parse_experiment(folder)
    if exp is None:
        raise PipelineInputError(
            f"--experiment {folder}: " + "; ".join(str(p) for p in problems[:3])
        )
    s = exp.sample
    if s.skin_B is not None and s.regularization_length_mm is not None:
        raise PipelineInputError(
            f"{folder}/experiment.toml: [sample] gives both skin_B and "
            "regularization_length_mm; give one"
        )
    if Bs:
        B_list = [float(b) for b in Bs]
    elif s.regularization_length_mm is not None:
        B_list = [
            scene_parameters(
                s.length_mm, s.thickness_mm,
                regularization_length_mm=s.regularization_length_mm,
            ).B
        ]  # fmt: skip
    else:
        B_list = [s.skin_B if s.skin_B is not None else PAPER_B]
    aspect = scene_parameters(s.length_mm, s.thickness_mm, B=B_list[0]).aspect_ratio
    lo, hi = ASPECT_RANGE
    if not lo <= aspect <= hi:
        raise PipelineInputError(
            f"{folder}/experiment.toml: [sample] length_mm/thickness_mm = "
            f"{s.length_mm:g}/{s.thickness_mm:g} = {aspect:.3g}; the strip scene "
            f"takes aspect ratios {lo:g} … {hi:g}"
        )
    return B_list, 1.0 / aspect
