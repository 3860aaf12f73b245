"""Measured against simulated caustic raster histories (the paper's Fig. 4).

A raster history is an array (steps, n_x): the screen irradiance along the raster line
(x in mm) at each loading step. Both histories are compared on the measured x grid,
restricted to where the two grids overlap; the simulated one is resampled by linear
interpolation.

Per-step agreement, the normalized cross-correlation (Pearson coefficient)::

    ncc_k = sum_j (m_kj - <m_k>)(s_kj - <s_k>) / (|m_k - <m_k>| |s_k - <s_k>|)

in [-1, 1], nan for a constant raster (no information).

Shadow detection (per step) is the measurement's own detector,
:func:`analysis.caustic.history_events`: a dark band against the first step's raster
(the unshadowed sheet) bounded by one bright caustic flank or two. Formation: the
first step of a cycle with a shadow; vanishing: the first later step of that cycle
without one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from analysis.caustic import history_events
from analysis.shadow import ShadowCriteria
from sulcus_lab.errors import PipelineInputError


def _history(name: str, value: object) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 3:
        raise PipelineInputError(
            f"`{name}` must be a (steps, n_x) raster history with n_x >= 3, got shape "
            f"{arr.shape}."
        )
    return arr


def _grid(name: str, value: object, n: int) -> np.ndarray:
    x = np.asarray(value, dtype=float)
    if x.shape != (n,):
        raise PipelineInputError(
            f"`{name}` must have shape ({n},) to match its rasters, got {x.shape}."
        )
    if not np.all(np.diff(x) > 0):
        raise PipelineInputError(f"`{name}` must be strictly increasing.")
    return x


def resample(x_src: np.ndarray, rasters: np.ndarray, x_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of each row of ``rasters`` (on ``x_src``) onto ``x_dst``;
    points of ``x_dst`` outside ``x_src`` are nan."""
    out = np.empty((rasters.shape[0], x_dst.size))
    outside = (x_dst < x_src[0]) | (x_dst > x_src[-1])
    for k, row in enumerate(rasters):
        out[k] = np.interp(x_dst, x_src, row)
    out[:, outside] = np.nan
    return out


def ncc_per_step(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Normalized cross-correlation of matching rows of ``a`` and ``b`` (same shape;
    nan columns are ignored)."""
    if a.shape != b.shape:
        raise PipelineInputError(
            f"rasters to correlate differ in shape: {a.shape} and {b.shape}."
        )
    out = np.full(a.shape[0], np.nan)
    for k in range(a.shape[0]):
        ok = np.isfinite(a[k]) & np.isfinite(b[k])
        da = a[k, ok] - a[k, ok].mean()
        db = b[k, ok] - b[k, ok].mean()
        den = np.sqrt(np.sum(da * da) * np.sum(db * db))
        if ok.sum() >= 3 and den > 0:
            out[k] = float(np.sum(da * db) / den)
    return out


@dataclass(frozen=True)
class CausticEvents:
    """Formation and vanishing of the shadow in one cycle (steps are 0-based indices
    into the history; gaps in mm; None when not seen)."""

    cycle: int
    formation_step: int | None
    vanishing_step: int | None
    formation_gap_mm: float | None
    vanishing_gap_mm: float | None


def _step_or_none(k: float) -> int | None:
    return None if k < 0 else int(k)


def _gap_or_none(g: float) -> float | None:
    return None if not np.isfinite(g) else float(g)


def shadow_events(
    x_mm: object,
    history: object,
    gap_mm: object,
    cycle: object | None = None,
    criteria: ShadowCriteria | None = None,
) -> tuple[np.ndarray, list[CausticEvents]]:
    """Shadow flag per step and the formation / vanishing events of each cycle.

    The detector is :func:`analysis.caustic.history_events` (the first step's
    raster is the unshadowed reference; one bright flank or two). ``cycle`` (per
    step) defaults to one cycle.
    """
    h = _history("history", history)
    x = _grid("x_mm", x_mm, h.shape[1])
    g = np.asarray(gap_mm, dtype=float)
    if g.shape != (h.shape[0],):
        raise PipelineInputError(
            f"`gap_mm` must have one gap per step ({h.shape[0]}), got shape {g.shape}."
        )
    features, table = history_events(x, h, g, cycle, criteria)
    events = [
        CausticEvents(
            cycle=int(e.cycle),
            formation_step=_step_or_none(e.formation_step),
            vanishing_step=_step_or_none(e.vanishing_step),
            formation_gap_mm=_gap_or_none(e.formation_gap_mm),
            vanishing_gap_mm=_gap_or_none(e.vanishing_gap_mm),
        )
        for e in table.itertuples(index=False)
    ]
    return features["shows_shadow"].to_numpy(bool), events


@dataclass(frozen=True)
class CausticMatch:
    """Result of :func:`compare_caustics`.

    Attributes
    ----------
    ncc : per-step normalized cross-correlation (nan where undefined).
    ncc_mean : mean of the finite ``ncc``.
    x_mm : the common grid (measured grid inside the overlap).
    simulated_resampled : simulated history on ``x_mm``.
    measured_shadow, simulated_shadow : shadow flag per step.
    measured_events, simulated_events : per cycle.
    formation_gap_diff_mm, vanishing_gap_diff_mm : measured minus simulated gap, per
        cycle (None when either side lacks the event).
    status : 0 when every cycle has both events on both sides, 1 otherwise.
    message : what was compared and what is missing.
    """

    ncc: np.ndarray
    ncc_mean: float
    x_mm: np.ndarray
    simulated_resampled: np.ndarray
    measured_shadow: np.ndarray
    simulated_shadow: np.ndarray
    measured_events: list[CausticEvents]
    simulated_events: list[CausticEvents]
    formation_gap_diff_mm: list[float | None]
    vanishing_gap_diff_mm: list[float | None]
    status: int
    message: str
    extras: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The ``caustic_match`` fields of ``comparison.json``."""

        def ev(e: CausticEvents) -> dict:
            return {
                "cycle": e.cycle,
                "formation_step": e.formation_step,
                "vanishing_step": e.vanishing_step,
                "formation_gap_mm": e.formation_gap_mm,
                "vanishing_gap_mm": e.vanishing_gap_mm,
            }

        return {
            "ncc_mean": None if not np.isfinite(self.ncc_mean) else self.ncc_mean,
            "ncc": [None if not np.isfinite(v) else float(v) for v in self.ncc],
            "measured_events": [ev(e) for e in self.measured_events],
            "simulated_events": [ev(e) for e in self.simulated_events],
            "formation_gap_diff_mm": self.formation_gap_diff_mm,
            "vanishing_gap_diff_mm": self.vanishing_gap_diff_mm,
            "status": self.status,
            "message": self.message,
        }


def compare_caustics(
    measured: object,
    measured_x_mm: object,
    simulated: object,
    simulated_x_mm: object,
    gap_mm: object,
    cycle: object | None = None,
    criteria: ShadowCriteria | None = None,
) -> CausticMatch:
    """Compare a measured raster history with the simulated one of the same steps.

    Parameters
    ----------
    measured : (steps, n_m) measured irradiance on ``measured_x_mm`` (any scale).
    simulated : (steps, n_s) simulated irradiance on ``simulated_x_mm`` (one state per
        measured step, e.g. from :func:`sulcus_lab.mapping.map_steps`).
    gap_mm : plate gap of each step (mm); ``cycle``: cycle index of each step.
    criteria : thresholds of the shadow decision
        (:class:`analysis.shadow.ShadowCriteria`).
    """
    m = _history("measured", measured)
    s = _history("simulated", simulated)
    if m.shape[0] != s.shape[0]:
        raise PipelineInputError(
            f"measured and simulated histories have {m.shape[0]} and {s.shape[0]} "
            "steps; map each measured step to one simulated state first."
        )
    xm = _grid("measured_x_mm", measured_x_mm, m.shape[1])
    xs = _grid("simulated_x_mm", simulated_x_mm, s.shape[1])
    inside = (xm >= xs[0]) & (xm <= xs[-1])
    if inside.sum() < 3:
        raise PipelineInputError(
            f"the x grids do not overlap: measured [{xm[0]:g}, {xm[-1]:g}] mm, "
            f"simulated [{xs[0]:g}, {xs[-1]:g}] mm."
        )
    x = xm[inside]
    m_in = m[:, inside]
    s_in = resample(xs, s, x)
    ncc = ncc_per_step(m_in, s_in)
    m_flags, m_ev = shadow_events(x, m_in, gap_mm, cycle, criteria)
    s_flags, s_ev = shadow_events(x, s_in, gap_mm, cycle, criteria)
    fdiff, vdiff = [], []
    missing = []
    for a, b in zip(m_ev, s_ev, strict=True):
        for name, ga, gb, out in (
            ("formation", a.formation_gap_mm, b.formation_gap_mm, fdiff),
            ("vanishing", a.vanishing_gap_mm, b.vanishing_gap_mm, vdiff),
        ):
            if ga is None or gb is None:
                out.append(None)
                side = "measured" if ga is None else "simulated"
                missing.append(f"cycle {a.cycle}: no {side} {name}")
            else:
                out.append(round(ga - gb, 9))
    finite = ncc[np.isfinite(ncc)]
    ncc_mean = float(finite.mean()) if finite.size else float("nan")
    message = (
        f"{m.shape[0]} steps compared on {x.size} points of [{x[0]:g}, {x[-1]:g}] mm; "
        f"mean NCC {ncc_mean:.3f}."
    )
    if missing:
        message += " Missing events: " + "; ".join(missing) + "."
    return CausticMatch(
        ncc=ncc,
        ncc_mean=ncc_mean,
        x_mm=x,
        simulated_resampled=s_in,
        measured_shadow=m_flags,
        simulated_shadow=s_flags,
        measured_events=m_ev,
        simulated_events=s_ev,
        formation_gap_diff_mm=fdiff,
        vanishing_gap_diff_mm=vdiff,
        status=1 if missing else 0,
        message=message,
    )
