"""Measured against simulated caustic raster histories (the paper's Fig. 4).

A raster history is an array (steps, n_x): the screen irradiance along the raster line
(x in mm) at each loading step. Both histories are compared on the measured x grid,
restricted to where the two grids overlap; the simulated one is resampled by linear
interpolation.

Per-step agreement, the normalized cross-correlation (Pearson coefficient)::

    ncc_k = sum_j (m_kj - <m_k>)(s_kj - <s_k>) / (|m_k - <m_k>| |s_k - <s_k>|)

in [-1, 1], nan for a constant raster (no information).

Shadow detection (per step) is the measurement's own detector,
:func:`analysis.caustic.history_events`, by what the light does against the first
step's raster (the unshadowed sheet): formation where the sheet leaves its core
through an abrupt change (the field going dark, or a shadow whose flanks leave it),
vanishing where the central sheet returns; the smooth branch's precursor (a dark
centre growing continuously) is reported, not taken for a formation.

Cross-check (:func:`cross_check_cycle`): the caustic formation against the force
log's sulcus event of the same cycle, both as plate steps. A difference of more
than one step, a formation without a force event or one the other way round, or a
vanishing not after its formation, is a disagreement: logged at WARNING by this
module's logger, with both values, and kept in the cycle's entry.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from analysis.caustic import history_events
from analysis.shadow import ShadowCriteria
from sulcus_lab.errors import PipelineInputError

log = logging.getLogger(__name__)

#: largest caustic-minus-force formation difference (plate steps) that agrees
MAX_STEP_DIFFERENCE = 1


def cross_check_cycle(
    cycle: int, caustic: dict[str, Any] | None, force_event: dict[str, Any] | None
) -> dict[str, Any]:
    """The caustic formation of one cycle against its force-log event.

    Parameters
    ----------
    cycle : the cycle's index.
    caustic : the cycle's caustic entry (``formation_step``, ``formation_gap_mm``,
        ``vanishing_step``, ``vanishing_gap_mm``, ``formation_frame``,
        ``vanishing_frame``) or None when no formation was seen.
    force_event : the force log's ``sulcus_event`` (``step``, ``gap_mm``) or None.

    Returns
    -------
    dict
        ``force_event_step``, ``force_event_gap_mm``, ``formation_minus_force_steps``
        (None where one is missing), ``agrees`` and ``warnings`` (the sentences
        logged at WARNING).
    """
    f_step = None if force_event is None else force_event.get("step")
    f_gap = None if force_event is None else force_event.get("gap_mm")
    c_step = None if caustic is None else caustic.get("formation_step")
    c_gap = None if caustic is None else caustic.get("formation_gap_mm")
    out: dict[str, Any] = {
        "force_event_step": None if f_step is None else int(f_step),
        "force_event_gap_mm": None if f_gap is None else float(f_gap),
        "formation_minus_force_steps": None,
    }
    warnings = []
    if c_step is not None and f_step is not None:
        diff = int(c_step) - int(f_step)
        out["formation_minus_force_steps"] = diff
        if abs(diff) > MAX_STEP_DIFFERENCE:
            warnings.append(
                f"cycle {cycle}: the caustic shows the sulcus forming at step "
                f"{c_step} (gap {c_gap:g} mm) but the force log at step {f_step} "
                f"(gap {f_gap:g} mm): {abs(diff)} steps apart (more than "
                f"{MAX_STEP_DIFFERENCE})"
            )
    elif (c_step is None) != (f_step is None):
        seen = "force log" if c_step is None else "caustic record"
        where = (
            f"step {f_step} (gap {f_gap:g} mm)"
            if c_step is None
            else f"step {c_step} (gap {c_gap:g} mm)"
        )
        unseen = "caustic record" if c_step is None else "force log"
        warnings.append(
            f"cycle {cycle}: the {seen} shows a sulcus forming at {where} but the "
            f"{unseen} does not"
        )
    if caustic is not None:
        v_frame, f_frame = (
            caustic.get("vanishing_frame"),
            caustic.get("formation_frame"),
        )
        if v_frame is not None and f_frame is not None and v_frame <= f_frame:
            warnings.append(
                f"cycle {cycle}: the caustic shadow vanishes (frame {v_frame}, gap "
                f"{caustic.get('vanishing_gap_mm')} mm) before it forms (frame "
                f"{f_frame}, gap {c_gap} mm)"
            )
    for w in warnings:
        log.warning("caustic: %s", w)
    out["agrees"] = not warnings
    out["warnings"] = warnings
    return out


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


@dataclass(frozen=True)
class ShadowHistory:
    """The shadow of each step of one raster history (:func:`shadow_history`).

    Attributes
    ----------
    shows : shadow flag per step.
    width_mm, left_mm, right_mm : the dark centre's width and edges (``centre -/+
        width / 2``) per step (mm; NaN without a shadow), between the half levels of
        its flanks; a flank outside the field puts its edge at the field's end.
    left_peak_mm, right_peak_mm : the bright caustic flanks bounding the shadow (mm;
        NaN where a flank does not count).
    n_flanks : bright caustic flanks that count (0, 1 or 2) per step.
    events : formation and vanishing per cycle.
    """

    shows: np.ndarray
    width_mm: np.ndarray
    left_mm: np.ndarray
    right_mm: np.ndarray
    left_peak_mm: np.ndarray
    right_peak_mm: np.ndarray
    n_flanks: np.ndarray
    events: list[CausticEvents]

    @property
    def flank_separation_mm(self) -> np.ndarray:
        """``right_peak_mm - left_peak_mm``: the shadow's full extent between its two
        caustic flanks (mm; NaN unless both count)."""
        return np.where(self.shows, self.right_peak_mm - self.left_peak_mm, np.nan)

    def beyond(self, lo_mm: float, hi_mm: float) -> np.ndarray:
        """Per step: the shadow (its band or a bounding flank) reaches past
        ``[lo_mm, hi_mm]`` (e.g. the camera field; False without a shadow)."""
        lo = np.fmin(self.left_mm, self.left_peak_mm)
        hi = np.fmax(self.right_mm, self.right_peak_mm)
        with np.errstate(invalid="ignore"):
            return self.shows & ((lo < lo_mm) | (hi > hi_mm))


def shadow_history(
    x_mm: object,
    history: object,
    gap_mm: object,
    cycle: object | None = None,
    criteria: ShadowCriteria | None = None,
) -> ShadowHistory:
    """Shadow features per step and the formation / vanishing events of each cycle.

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
    shows = features["shows_shadow"].to_numpy(bool)
    width = np.where(shows, features["width_mm"].to_numpy(float), np.nan)
    centre = features["center_mm"].to_numpy(float)
    return ShadowHistory(
        shows=shows,
        width_mm=width,
        left_mm=centre - 0.5 * width,
        right_mm=centre + 0.5 * width,
        left_peak_mm=np.where(shows, features["left_peak_mm"].to_numpy(float), np.nan),
        right_peak_mm=np.where(
            shows, features["right_peak_mm"].to_numpy(float), np.nan
        ),
        n_flanks=features["n_flanks"].fillna(0).to_numpy(int),
        events=events,
    )


def shadow_events(
    x_mm: object,
    history: object,
    gap_mm: object,
    cycle: object | None = None,
    criteria: ShadowCriteria | None = None,
) -> tuple[np.ndarray, list[CausticEvents]]:
    """Shadow flag per step and the events of each cycle (see
    :func:`shadow_history`)."""
    sh = shadow_history(x_mm, history, gap_mm, cycle, criteria)
    return sh.shows, sh.events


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
    extras : e.g. ``simulated_events_source`` and the in-field detector's events
        after :func:`with_simulated_events`.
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
            "simulated_events_source": self.extras.get(
                "simulated_events_source", "the shadow detector in the camera field"
            ),
            "simulated_events_in_field_detector": [
                ev(e)
                for e in self.extras.get(
                    "simulated_events_in_field_detector", self.simulated_events
                )
            ],
            "status": self.status,
            "message": self.message,
        }


def _event_diffs(
    m_ev: list[CausticEvents], s_ev: list[CausticEvents]
) -> tuple[list[float | None], list[float | None], list[str]]:
    """Measured minus simulated formation and vanishing gaps per cycle (None where
    either lacks the event) and what is missing."""
    fdiff, vdiff, missing = [], [], []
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
    return fdiff, vdiff, missing


def with_simulated_events(
    match: CausticMatch, events: list[CausticEvents], source: str
) -> CausticMatch:
    """``match`` with its simulated events replaced (e.g. by the mapping's, which
    need no flank inside the camera field) and the gap differences, status and
    message recomputed; the replaced events are kept in ``extras``."""
    if [e.cycle for e in events] != [e.cycle for e in match.measured_events]:
        raise PipelineInputError(
            f"simulated events of cycles {[e.cycle for e in events]} do not match the "
            f"measured cycles {[e.cycle for e in match.measured_events]}."
        )
    fdiff, vdiff, missing = _event_diffs(match.measured_events, events)
    message = match.message.split(" Missing events:")[0]
    message += f" Simulated events from {source}."
    if missing:
        message += " Missing events: " + "; ".join(missing) + "."
    return dataclasses.replace(
        match,
        simulated_events=events,
        formation_gap_diff_mm=fdiff,
        vanishing_gap_diff_mm=vdiff,
        status=1 if missing else 0,
        message=message,
        extras={
            **match.extras,
            "simulated_events_source": source,
            "simulated_events_in_field_detector": match.simulated_events,
        },
    )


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
        measured step, e.g. from :func:`sulcus_lab.compare.mapping.map_steps`).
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
    fdiff, vdiff, missing = _event_diffs(m_ev, s_ev)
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


# ---------------------------------------------------------------- the paper's Fig. 4
#: What the per-step NCC means (stated in the figure and in ``comparison.json``).
NCC_MEANING = (
    "NCC: Pearson correlation of the measured and simulated rasters of one step "
    "over the camera field; 1 = the same shape, 0 = unrelated, -1 = inverted; "
    "blind to brightness and contrast"
)
#: The common intensity scale of the histories.
INTENSITY_SCALE = (
    "each history divided by the peak of its first step (the unshadowed laser "
    "sheet before the sulcus) in the camera field: 1 = the sheet's peak"
)


def sheet_normalized(history: np.ndarray) -> tuple[np.ndarray, float]:
    """``history / P`` with ``P`` the peak of its first step with a finite sample (the
    unshadowed sheet): measured and simulated histories on one scale."""
    h = np.asarray(history, dtype=float)
    finite = np.flatnonzero(np.isfinite(h).any(axis=1))
    if finite.size == 0:
        raise PipelineInputError("the raster history has no finite sample")
    peak = float(np.nanmax(h[finite[0]]))
    if not peak > 0:
        raise PipelineInputError(
            f"the first step's raster has peak {peak!r}; expected a lit sheet (> 0)"
        )
    return h / peak, peak


def mapped_events(
    formation_steps: list[int],
    vanishing_steps: list[int],
    gap_mm: np.ndarray,
    cycle: np.ndarray,
) -> list[CausticEvents]:
    """Simulated formation and vanishing per cycle from the state mapping
    (:func:`sulcus_lab.compare.mapping.map_steps`): the jump to the sulcus branch at the
    loading fold, and the first step past the end of the sulcus branch."""
    out = []
    for c in np.unique(cycle):
        steps = np.flatnonzero(cycle == c)
        lo, hi = steps[0], steps[-1]
        f = next((k for k in formation_steps if lo <= k <= hi), None)
        v = next((k for k in vanishing_steps if f is not None and f < k <= hi), None)
        out.append(
            CausticEvents(
                cycle=int(c),
                formation_step=f,
                vanishing_step=v,
                formation_gap_mm=None if f is None else float(gap_mm[f]),
                vanishing_gap_mm=None if v is None else float(gap_mm[v]),
            )
        )
    return out


def step_phases(events: list[CausticEvents], cycle: np.ndarray) -> np.ndarray:
    """ "before", "during" or "after" the sulcus for each step, from the events of
    its cycle (formation <= step < vanishing is "during")."""
    phase = np.full(cycle.size, "before", dtype=object)
    k = np.arange(cycle.size)
    for e in events:
        mine = cycle == e.cycle
        if e.formation_step is None:
            continue
        end = e.vanishing_step if e.vanishing_step is not None else k.max() + 1
        phase[mine & (k >= e.formation_step) & (k < end)] = "during"
        phase[mine & (k >= end)] = "after"
    return phase.astype(str)


def ncc_by_phase(ncc: np.ndarray, phase: np.ndarray) -> dict[str, float | None]:
    """Mean finite NCC over the steps before, during and after the (measured)
    sulcus, and over all steps without one (before + after)."""

    def mean(mask: np.ndarray) -> float | None:
        v = ncc[mask & np.isfinite(ncc)]
        return float(v.mean()) if v.size else None

    return {
        "before_sulcus": mean(phase == "before"),
        "during_sulcus": mean(phase == "during"),
        "after_sulcus": mean(phase == "after"),
        "without_sulcus": mean(phase != "during"),
    }


@dataclass(frozen=True)
class Fig4Data:
    """Everything the paper's Fig. 4 shows (:func:`sulcus_lab.figures.compare.
    plot_fig4`): histories on one intensity scale (:data:`INTENSITY_SCALE`), rows =
    steps.

    Attributes
    ----------
    measured, simulated : (steps, n_x) on the camera's ``x_mm``.
    full, full_x_mm : the simulated history on the whole screen (None if not
        traced) and its grid (mm).
    gap_mm, cycle : per step.
    ncc : per step (nan where undefined).
    measured_events : per cycle, from the measured detector.
    mapped_events : per cycle, from the mapping (the jump at the loading fold, the
        end of the sulcus branch).
    full_events : per cycle, the detector on the full-screen trace (or empty).
    beyond_field : per step, the simulated shadow on the full screen reaches past
        the camera field (or None).
    fold_gap_mm, sulcus_end_gap_mm : the mapping's thresholds (mm).
    title : figure title.
    """

    measured: np.ndarray
    simulated: np.ndarray
    x_mm: np.ndarray
    gap_mm: np.ndarray
    cycle: np.ndarray
    ncc: np.ndarray | None = None
    full: np.ndarray | None = None
    full_x_mm: np.ndarray | None = None
    measured_events: list[CausticEvents] = field(default_factory=list)
    mapped_events: list[CausticEvents] = field(default_factory=list)
    full_events: list[CausticEvents] = field(default_factory=list)
    beyond_field: np.ndarray | None = None
    fold_gap_mm: float | None = None
    sulcus_end_gap_mm: float | None = None
    title: str = ""
    #: what the per-step NCC means (:data:`NCC_MEANING`), stated in the figure
    ncc_meaning: str = NCC_MEANING

    def phases(self) -> np.ndarray:
        """Each step "before", "during" or "after" the measured sulcus
        (:func:`step_phases`)."""
        return step_phases(self.measured_events, self.cycle)

    def ncc_by_phase(self) -> dict[str, float | None]:
        """The mean NCC before, during and after the measured sulcus
        (:func:`ncc_by_phase`)."""
        return ncc_by_phase(np.asarray(self.ncc, float), self.phases())


def fig4_from_arrays(
    measured: np.ndarray,
    measured_x_mm: np.ndarray,
    simulated: np.ndarray,
    simulated_x_mm: np.ndarray,
    step_gap_mm: np.ndarray,
    measured_events: tuple[int | None, int | None] = (None, None),
    simulated_events: tuple[int | None, int | None] = (None, None),
    ncc: np.ndarray | None = None,
) -> Fig4Data:
    """Fig. 4 of one cycle from plain arrays (for
    :func:`sulcus_lab.figures.compare.plot_fig4`): ``*_events`` are (formation step,
    vanishing step); the simulated history is resampled onto the measured grid."""
    gap = np.asarray(step_gap_mm, dtype=float)

    def events(ev: tuple[int | None, int | None]) -> list[CausticEvents]:
        f, v = ev
        return [
            CausticEvents(
                0,
                f,
                v,
                None if f is None else float(gap[f]),
                None if v is None else float(gap[v]),
            )
        ]

    x = np.asarray(measured_x_mm, dtype=float)
    sim = resample(np.asarray(simulated_x_mm, float), np.asarray(simulated, float), x)
    return Fig4Data(
        measured=sheet_normalized(measured)[0],
        simulated=sheet_normalized(sim)[0],
        x_mm=x,
        gap_mm=gap,
        cycle=np.zeros(gap.size, dtype=int),
        ncc=ncc,
        measured_events=events(measured_events),
        mapped_events=events(simulated_events),
    )


def _event_dict(e: CausticEvents | None) -> dict | None:
    if e is None:
        return None
    return {
        "formation_step": e.formation_step,
        "vanishing_step": e.vanishing_step,
        "formation_gap_mm": e.formation_gap_mm,
        "vanishing_gap_mm": e.vanishing_gap_mm,
    }


def _diff(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else round(a - b, 9)


def _nan_to_none(v: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(x) else float(x) for x in v]


def fig4_record(
    fig: Fig4Data, measured_shadow: ShadowHistory, full_shadow: ShadowHistory | None
) -> dict:
    """The quantitative version of Fig. 4 (the ``caustic_history`` of
    ``comparison.json``): NCC by phase, formation and vanishing gaps per cycle
    (measured, simulated from the mapping and from the full-screen trace), and the
    shadow's width against the gap (measured in the camera field, simulated on the
    full screen)."""
    phase = step_phases(fig.measured_events, fig.cycle)
    return {
        "intensity_scale": INTENSITY_SCALE,
        "ncc_meaning": NCC_MEANING,
        "ncc_mean_by_phase": ncc_by_phase(
            fig.ncc if fig.ncc is not None else np.full(phase.size, np.nan), phase
        ),
        "phase_definition": "per cycle, from the measured events: before = steps "
        "before the measured formation, during = formation <= step < vanishing, "
        "after = from the vanishing step on",
        "camera_field_mm": [float(fig.x_mm[0]), float(fig.x_mm[-1])],
        "full_screen_mm": None
        if fig.full_x_mm is None
        else [float(fig.full_x_mm[0]), float(fig.full_x_mm[-1])],
        "fold_jump_gap_mm": fig.fold_gap_mm,
        "sulcus_end_gap_mm": fig.sulcus_end_gap_mm,
        "cycles": _cycle_events_record(fig),
        "shadow_width": _shadow_width_record(fig, phase, measured_shadow, full_shadow),
    }


def _cycle_events_record(fig: Fig4Data) -> list[dict]:
    """Per measured cycle: its events, the mapping's and the full-screen trace's,
    and the measured − mapped formation and vanishing gaps (mm)."""
    by_cycle = {e.cycle: e for e in fig.mapped_events}
    full_by_cycle = {e.cycle: e for e in fig.full_events}
    cycles = []
    for m in fig.measured_events:
        s = by_cycle.get(m.cycle)
        fs = full_by_cycle.get(m.cycle)
        cycles.append(
            {
                "cycle": m.cycle,
                "measured": _event_dict(m),
                "simulated_mapping": _event_dict(s),
                "simulated_full_screen": _event_dict(fs),
                "formation_gap_diff_mm": _diff(
                    m.formation_gap_mm, s and s.formation_gap_mm
                ),
                "vanishing_gap_diff_mm": _diff(
                    m.vanishing_gap_mm, s and s.vanishing_gap_mm
                ),
            }
        )
    return cycles


def _shadow_width_record(
    fig: Fig4Data,
    phase: np.ndarray,
    measured_shadow: ShadowHistory,
    full_shadow: ShadowHistory | None,
) -> dict:
    """The shadow's width per step (flank separation and dark band, mm), measured
    in the camera field and simulated on the whole screen, and their median ratio."""
    nan = np.full(fig.gap_mm.size, np.nan)
    w_m = measured_shadow.flank_separation_mm
    w_s = full_shadow.flank_separation_mm if full_shadow is not None else nan
    b_m = measured_shadow.width_mm
    b_s = full_shadow.width_mm if full_shadow is not None else nan
    both = np.isfinite(w_m) & np.isfinite(w_s)
    return {
        "step": list(range(w_m.size)),
        "gap_mm": [float(g) for g in fig.gap_mm],
        "cycle": [int(c) for c in fig.cycle],
        "phase": phase.tolist(),
        "measured_mm": _nan_to_none(w_m),
        "simulated_full_screen_mm": _nan_to_none(w_s),
        "measured_band_mm": _nan_to_none(b_m),
        "simulated_full_screen_band_mm": _nan_to_none(b_s),
        "simulated_beyond_camera_field": None
        if fig.beyond_field is None
        else [bool(b) for b in fig.beyond_field],
        "n_steps_both": int(both.sum()),
        "median_ratio_simulated_over_measured": float(np.median(w_s[both] / w_m[both]))
        if both.any()
        else None,
        "n_steps_simulated_beyond_field": None
        if fig.beyond_field is None
        else int(np.sum(fig.beyond_field)),
        "note": "*_mm: the shadow's extent between its two bright caustic flanks "
        "(analysis.shadow.light_features flank maxima; null unless both flanks lie "
        "in the field); *_band_mm: the dark centre's width between the flanks' half "
        "levels (a lower bound where a flank lies outside the field)",
    }
