"""The simulation a twin is made from, as plain data (:class:`SimCurves`), and its
readers: a branches file of ``sulcus-lab solve strip`` (:func:`sim_from_branches`), a
JSON force model such as a truth file (:func:`sim_from_json`), or the analytic
stand-in :func:`default_sim`."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sulcus_lab.compare.diagram import model_from_h5
from sulcus_lab.errors import PipelineInputError


@dataclass(frozen=True)
class SimCurves:
    """A simulation as plain data, in experiment units (gaps in mm).

    Attributes
    ----------
    gap_mm : gap grid of the curves (mm), increasing.
    f : smooth-branch plate force per unit depth (mu0 L_s) at ``gap_mm``.
    f_sulcus : sulcus-branch plate force at ``gap_mm`` (used below the vanishing gap).
    fold_gap_mm : loading fold: on loading the slab sulcifies at the first step below.
    vanishing_gap_mm : on unloading the sulcus vanishes above it.
    rasters : optional ray-traced screen irradiance per state: a dict with ``x_mm``
        (m,), ``gap_mm`` (k,), ``branch`` (k,) of "smooth"/"sulcus" and
        ``irradiance`` (k, m); None uses the analytic model of
        :mod:`sulcus_lab.synth.caustic`.
    branches_file : the branches file the curves were read from (None for other
        sources); with it and no ``rasters`` a twin draws the light of its states as
        the project's ray tracer computes it (:mod:`sulcus_lab.synth.traced`).
    length_mm : L_s (mm) the branches file was scaled with.
    """

    gap_mm: np.ndarray
    f: np.ndarray
    f_sulcus: np.ndarray
    fold_gap_mm: float
    vanishing_gap_mm: float
    rasters: dict | None = None
    branches_file: str | None = None
    length_mm: float | None = None

    def __post_init__(self) -> None:
        g = np.asarray(self.gap_mm, float)
        if g.ndim != 1 or g.size < 2 or np.any(np.diff(g) <= 0):
            raise PipelineInputError(
                "SimCurves: gap_mm must be a strictly increasing 1-D grid of at least "
                "2 gaps."
            )
        for name in ("f", "f_sulcus"):
            if np.shape(getattr(self, name)) != g.shape:
                raise PipelineInputError(
                    f"SimCurves: {name} has shape {np.shape(getattr(self, name))}, "
                    f"expected {g.shape}."
                )
        if not (g[0] < self.fold_gap_mm < self.vanishing_gap_mm <= g[-1]):
            raise PipelineInputError(
                "SimCurves: need gap_mm[0] < fold_gap_mm < vanishing_gap_mm <= "
                f"gap_mm[-1], got {g[0]:g} < {self.fold_gap_mm:g} < "
                f"{self.vanishing_gap_mm:g} <= {g[-1]:g}."
            )

    def smooth(self, gap: np.ndarray) -> np.ndarray:
        return np.interp(gap, self.gap_mm, self.f)

    def depletion(self, gap: np.ndarray) -> np.ndarray:
        """D(g) = f - f_sulcus below the vanishing gap, 0 above."""
        d = self.smooth(gap) - np.interp(gap, self.gap_mm, self.f_sulcus)
        return np.where(np.asarray(gap) < self.vanishing_gap_mm, d, 0.0)


def default_sim() -> SimCurves:
    """An analytic stand-in for a strip simulation at L_s/W_s = 9, shaped like the
    bundled sample's model curves: ``f(g) = 0.0129781 - 0.00192187 (g - 14)
    + 0.00015317 (g - 14)**2`` (a least-squares quadratic through sample-a's
    ``force_model.f``, within 7.5e-5 of it on 11.6-16.4 mm) and
    ``f - f_sulcus = 1.73e-4 (15.1 - g)**1.2`` below the vanishing gap 15.1 mm (matched
    to sample-a at 12.8 and 14.0 mm); loading fold at 12.9 mm."""
    g = np.round(np.arange(11.0, 17.0 + 1e-9, 0.05), 6)
    f = 0.0129781 - 0.00192187 * (g - 14) + 0.00015317 * (g - 14) ** 2
    d = 1.73e-4 * np.clip(15.1 - g, 0, None) ** 1.2
    return SimCurves(g, f, f - d, fold_gap_mm=12.9, vanishing_gap_mm=15.1)


def sim_from_json(
    path: Path, fold: float | None = None, vanish: float | None = None
) -> SimCurves:
    """The curves of a JSON with ``force_model {gap_mm, f, f_sulcus[, fold_gap_mm,
    vanishing_gap_mm]}`` (a truth file, for example); ``fold`` and ``vanish`` (mm)
    override its gaps. Without a vanishing gap the sulcus branch ends where it
    rejoins the smooth curve."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise PipelineInputError(
            f"--sim {str(path)!r}: cannot read JSON ({exc})."
        ) from exc
    fm = doc.get("force_model", doc)
    for key in ("gap_mm", "f", "f_sulcus"):
        if key not in fm:
            raise PipelineInputError(
                f"--sim {str(path)!r}: force_model has no {key!r}; expected gap_mm, f, "
                "f_sulcus."
            )
    g = np.asarray(fm["gap_mm"], float)
    f = np.asarray(fm["f"], float)
    fs = np.asarray(fm["f_sulcus"], float)
    if vanish is None:
        vanish = fm.get("vanishing_gap_mm")
    if vanish is None:
        # the sulcus branch ends where it rejoins the smooth curve
        differs = np.flatnonzero(np.abs(f - fs) > 1e-12 * np.abs(f).max())
        if differs.size == 0:
            raise PipelineInputError(f"--sim {path}: f_sulcus equals f everywhere.")
        vanish = float(g[min(differs.max() + 1, g.size - 1)])
    if fold is None:
        fold = fm.get("fold_gap_mm")
    if fold is None:
        raise PipelineInputError(
            f"--sim {str(path)!r}: no fold_gap_mm in force_model; give --fold-gap-mm."
        )
    return SimCurves(g, f, fs, float(fold), float(vanish))


def sim_from_branches(path: Path, length_mm: float) -> SimCurves:
    """The curves of a branches file (its smallest B) in mm for a slab of length
    ``length_mm``: the loading fold at the smooth branch's lowest stable gap, the
    vanishing gap at the sulcus branch's highest, on one grid of 400 gaps."""
    g, f, gs, fs = model_from_h5(path, length_mm)
    if gs is None:
        raise PipelineInputError(
            f"--sim {str(path)!r}: needs labelled 'smooth' and 'sulcus' branches."
        )
    # the slab jumps below the smooth branch's lowest stable gap and the sulcus
    # vanishes above the sulcus branch's highest stable gap
    fold, vanish = float(g.min()), float(gs.max())
    grid = np.linspace(min(g.min(), gs.min()), g.max(), 400)
    f_s = np.interp(grid, gs, fs)
    f_g = np.interp(grid, g, f)
    # below the fold only the sulcus branch exists: extend the smooth curve there by
    # the sulcus one plus the fold's force gap (never visited on the smooth state)
    below = grid < g.min()
    f_g[below] = f_s[below] + (np.interp(g.min(), g, f) - np.interp(g.min(), gs, fs))
    return SimCurves(
        grid, f_g, f_s, fold, vanish, branches_file=str(path), length_mm=length_mm
    )
