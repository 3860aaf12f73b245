"""Measured against simulated caustic raster histories (the paper's Fig. 4).

A raster history is an array (steps, n_x): the screen irradiance along the raster line
(x in mm) at each loading step. Both histories are compared on the measured x grid,
restricted to where the two grids overlap; the simulated one is resampled by linear
interpolation.

Per-step agreement, the normalized cross-correlation (Pearson coefficient)::

    ncc_k = sum_j (m_kj - <m_k>)(s_kj - <s_k>) / (|m_k - <m_k>| |s_k - <s_k>|)

in [-1, 1], nan for a constant raster (no information).

Shadow detection (per step): after subtracting the raster's 5th percentile (camera dark
level) and a 3-point smoothing, the raster shows the sulcus shadow when, between its
highest local maximum and another local maximum at least ``min_separation_mm`` away and
above ``peak_fraction`` of the highest, the smallest value is below ``dip_ratio`` times
the smaller of the two peaks. Formation: the first step of a cycle
with a shadow; vanishing: the first later step of that cycle without one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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


def has_shadow(
    x_mm: np.ndarray,
    raster: np.ndarray,
    min_separation_mm: float = 0.2,
    dip_ratio: float = 0.5,
    peak_fraction: float = 0.25,
) -> bool:
    """True when the raster shows a dark shadow flanked by two bright peaks (see the
    module docstring)."""
    r = np.asarray(raster, dtype=float)
    r = r - np.nanpercentile(r, 5)
    r = np.convolve(np.nan_to_num(r), np.ones(3) / 3, mode="same")
    top = r.max()
    if not top > 0:
        return False
    inner = r[1:-1]
    peaks = np.flatnonzero((inner >= r[:-2]) & (inner > r[2:])) + 1
    peaks = peaks[r[peaks] >= peak_fraction * top]
    if peaks.size < 2:
        return False
    p1 = peaks[np.argmax(r[peaks])]
    # any significant peak far enough from the highest one, with a deep enough valley
    # between them (a saturated flank has several maxima on its plateau: testing
    # only the second highest would pick a neighbour on the same plateau)
    for p2 in peaks[np.abs(x_mm[peaks] - x_mm[p1]) >= min_separation_mm]:
        lo, hi = sorted((p1, p2))
        if r[lo : hi + 1].min() < dip_ratio * min(r[p1], r[p2]):
            return True
    return False


@dataclass(frozen=True)
class CausticEvents:
    """Formation and vanishing of the shadow in one cycle (steps are 0-based indices
    into the history; gaps in mm; None when not seen)."""

    cycle: int
    formation_step: int | None
    vanishing_step: int | None
    formation_gap_mm: float | None
    vanishing_gap_mm: float | None


def caustic_events(
    x_mm: object,
    history: object,
    gap_mm: object,
    cycle: object | None = None,
    **detector,
) -> tuple[np.ndarray, list[CausticEvents]]:
    """Shadow flag per step and the formation / vanishing events of each cycle.

    ``cycle`` (per step) defaults to one cycle. ``detector`` keywords go to
    :func:`has_shadow`.
    """
    h = _history("history", history)
    x = _grid("x_mm", x_mm, h.shape[1])
    g = np.asarray(gap_mm, dtype=float)
    if g.shape != (h.shape[0],):
        raise PipelineInputError(
            f"`gap_mm` must have one gap per step ({h.shape[0]}), got shape {g.shape}."
        )
    c = np.zeros(h.shape[0], int) if cycle is None else np.asarray(cycle, int)
    flags = np.array([has_shadow(x, row, **detector) for row in h])
    events = []
    for ci in np.unique(c):
        steps = np.flatnonzero(c == ci)
        on = steps[flags[steps]]
        form = int(on[0]) if on.size else None
        van = None
        if form is not None:
            later = steps[(steps > form) & ~flags[steps]]
            van = int(later[0]) if later.size else None
        events.append(
            CausticEvents(
                cycle=int(ci),
                formation_step=form,
                vanishing_step=van,
                formation_gap_mm=None if form is None else float(g[form]),
                vanishing_gap_mm=None if van is None else float(g[van]),
            )
        )
    return flags, events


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
    **detector,
) -> CausticMatch:
    """Compare a measured raster history with the simulated one of the same steps.

    Parameters
    ----------
    measured : (steps, n_m) measured irradiance on ``measured_x_mm`` (any scale).
    simulated : (steps, n_s) simulated irradiance on ``simulated_x_mm`` (one state per
        measured step, e.g. from :func:`sulcus_lab.mapping.map_steps`).
    gap_mm : plate gap of each step (mm); ``cycle``: cycle index of each step.
    detector : keywords of :func:`has_shadow`.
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
    m_flags, m_ev = caustic_events(x, m_in, gap_mm, cycle, **detector)
    s_flags, s_ev = caustic_events(x, s_in, gap_mm, cycle, **detector)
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
