"""Digital twin, force log: plate protocol, equilibrium force, relaxation, sensor.

PlateMotion: a first rest at ``start_gap_mm``, then per cycle steps of ``step_mm`` down
to ``min_gap_mm`` and back up, each plate move a smooth ramp of ``move_s`` followed by a
dwell of ``dwell_s`` (end of one move to the start of the next).

Force, compressive positive (N)::

    F_eq(t)  = scale_N * [f(g(t)) - s(t) * D(g(t))] + offset_N + drift_N_per_s * t
    D(g)     = f(g) - f_sulcus(g)  for g < vanishing_gap_mm, else 0
    q'(t)    = -q / tau_s + relax_fraction * dF_eq/dt          (viscoelastic overshoot)
    F(t)     = F_eq(t) + q(t) + noise_N * N(0, 1)

``s(t)`` is 0 on the smooth branch and 1 on the sulcus branch; at a sulcification it
rises smoothly (a raised cosine) from the nucleation time to the span time, so the force
is half-way at their midpoint; it returns to 0 when an unloading move crosses the
vanishing gap, where D = 0 (the sulcus vanishes continuously, no jump). The relaxation
overshoot follows every change of F_eq, decays with ``tau_s`` and is negligible at the
end of a dwell (``tau_s`` <= dwell_s / 8 is enforced). Times carry jitter; rows may be
dropped or garbled (reported in the truth).

The test helper ``tests/analysis/synthetic_force.py`` builds its protocol with
:func:`step_schedule`, :func:`plate_motion` and :func:`raised_cosine` but keeps a
force model of its own (constant jump, per-step exponential relaxation, random-walk
drift, dwells of random length): the detectors are tested on a signal whose events are
known, not on this twin's model curve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sulcus_lab.errors import PipelineInputError


@dataclass(frozen=True)
class PlateMotion:
    """Piecewise plate motion: dwell i at ``gaps[i]`` from ``t_start[i]`` to
    ``t_end[i]``; move i+1 from ``t_end[i]`` to ``t_start[i + 1]``."""

    gaps: np.ndarray
    t_start: np.ndarray
    t_end: np.ndarray
    cycle: np.ndarray
    loading: np.ndarray

    def gap_at(self, t: np.ndarray) -> np.ndarray:
        """Plate gap at times ``t`` (mm): constant in dwells, raised-cosine ramps in
        moves."""
        t = np.asarray(t, dtype=float)
        g = np.full(t.shape, self.gaps[0])
        for i in range(1, self.gaps.size):
            a, b = self.t_end[i - 1], self.t_start[i]
            g0, g1 = self.gaps[i - 1], self.gaps[i]
            m = (t > a) & (t < b)
            g[m] = g0 + (g1 - g0) * raised_cosine((t[m] - a) / (b - a))
            g[t >= b] = g1
        return g


def raised_cosine(u: np.ndarray) -> np.ndarray:
    """Smooth step from 0 to 1 on ``u`` in [0, 1] (dimensionless), constant outside:
    ``r(u) = (1 - cos(pi * clip(u, 0, 1))) / 2``. The shape of every plate move and
    of the rise of s(t) at a sulcification."""
    return 0.5 * (1 - np.cos(np.pi * np.clip(u, 0.0, 1.0)))


def step_schedule(
    start_gap_mm: float, step_mm: float, n_down: int, n_cycles: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The held gaps of the protocol (mm), with each dwell's cycle and loading flag:
    the first rest at ``start_gap_mm``, then per cycle ``n_down`` dwells stepping down
    by ``step_mm`` and ``n_down`` stepping back up to ``start_gap_mm``
    (``g = start_gap_mm - i * step_mm``, rounded to 1e-9 mm)."""
    down = start_gap_mm - step_mm * np.arange(1, n_down + 1)
    up = down[-2::-1]
    gaps, cycles, loading = [start_gap_mm], [0], [True]
    for c in range(n_cycles):
        gaps += list(down) + list(up) + [start_gap_mm]
        cycles += [c] * (2 * n_down)
        loading += [True] * n_down + [False] * n_down
    return np.round(np.array(gaps), 9), np.array(cycles), np.array(loading)


def plate_motion(
    gaps: np.ndarray,
    cycle: np.ndarray,
    loading: np.ndarray,
    durations_s: np.ndarray,
    move_s: float,
) -> PlateMotion:
    """The timeline of held ``gaps`` (mm): dwell i lasts ``durations_s[i]`` (s), each
    move between two dwells ``move_s`` (s), dwell 0 starts at t = 0."""
    n = gaps.size
    t_start = np.zeros(n)
    t_end = np.zeros(n)
    t = 0.0
    for i in range(n):
        if i > 0:
            t += move_s
        t_start[i] = t
        t += durations_s[i]
        t_end[i] = t
    return PlateMotion(
        gaps=gaps, t_start=t_start, t_end=t_end, cycle=cycle, loading=loading
    )


def make_protocol(
    start_gap_mm: float,
    min_gap_mm: float,
    step_mm: float,
    n_cycles: int,
    dwell_s: float,
    move_s: float,
    first_rest_s: float,
) -> PlateMotion:
    """Build the step-and-dwell protocol (see the module docstring)."""
    if step_mm <= 0 or min_gap_mm >= start_gap_mm:
        raise PipelineInputError(
            f"protocol: need step_mm > 0 and min_gap_mm < start_gap_mm, got "
            f"step_mm={step_mm!r}, min_gap_mm={min_gap_mm!r}, "
            f"start_gap_mm={start_gap_mm!r}."
        )
    n_down = int(np.floor((start_gap_mm - min_gap_mm) / step_mm + 1e-9))
    if n_down < 2:
        raise PipelineInputError(
            f"protocol: only {n_down} step(s) between {start_gap_mm} and "
            f"{min_gap_mm} mm; need at least 2."
        )
    gaps, cycle, loading = step_schedule(start_gap_mm, step_mm, n_down, n_cycles)
    durations = np.full(gaps.size, dwell_s)
    durations[0] = first_rest_s
    return plate_motion(gaps, cycle, loading, durations, move_s)


@dataclass(frozen=True)
class SulcusEvent:
    """A sulcification in dwell ``dwell``: s(t) rises from ``t_nucleation_s`` to
    ``t_span_s``; ``t_vanish_s`` is when an unloading move crosses the vanishing gap
    (inf if never)."""

    cycle: int
    dwell: int
    gap_mm: float
    t_nucleation_s: float
    t_span_s: float
    t_vanish_s: float

    @property
    def time_s(self) -> float:
        """Half-way time of the force drop (midpoint of the raised cosine)."""
        return 0.5 * (self.t_nucleation_s + self.t_span_s)


def sulcus_fraction(t: np.ndarray, events: list[SulcusEvent]) -> np.ndarray:
    """s(t) in [0, 1]: 0 on the smooth branch, 1 on the sulcus branch."""
    t = np.asarray(t, dtype=float)
    s = np.zeros(t.shape)
    for ev in events:
        on = raised_cosine((t - ev.t_nucleation_s) / (ev.t_span_s - ev.t_nucleation_s))
        s = np.where((t >= ev.t_nucleation_s) & (t < ev.t_vanish_s), on, s)
    return s


@dataclass(frozen=True)
class SimulatedForceLog:
    """The written force log (rows kept after dropping) and its noiseless signal on
    every sample time (``time_clean_s``, ``force_clean_N``)."""

    time_s: np.ndarray
    force_N: np.ndarray
    gap_mm: np.ndarray
    time_clean_s: np.ndarray
    force_clean_N: np.ndarray
    lines: list[str]
    n_dropped: int
    garbled_lines: list[int]


def simulate_force(
    protocol: PlateMotion,
    events: list[SulcusEvent],
    f_smooth,
    depletion,
    scale_N: float,
    offset_N: float,
    rate_hz: float,
    noise_N: float,
    drift_N_per_s: float,
    tau_s: float,
    relax_fraction: float,
    jitter_fraction: float,
    drop_fraction: float,
    garble_fraction: float,
    rng: np.random.Generator,
) -> SimulatedForceLog:
    """Sample the force log (see the module docstring); ``f_smooth(g)`` and
    ``depletion(g)`` = D(g) are callables on gaps in mm."""
    t_total = protocol.t_end[-1]
    n = int(np.floor(t_total * rate_hz)) + 1
    dt = 1.0 / rate_hz
    t = np.arange(n) * dt
    if jitter_fraction > 0:
        t = t + rng.uniform(-jitter_fraction, jitter_fraction, n) * dt
        t[0] = max(t[0], 0.0)
    g = protocol.gap_at(t)
    s = sulcus_fraction(t, events)
    feq = scale_N * (f_smooth(g) - s * depletion(g)) + offset_N + drift_N_per_s * t
    # exact decay of the overshoot between samples, fed by each increment of F_eq
    decay = np.exp(-np.diff(t) / tau_s)
    inc = relax_fraction * np.diff(feq)
    q = np.zeros(n)
    for k in range(1, n):
        q[k] = q[k - 1] * decay[k - 1] + inc[k - 1]
    clean = feq + q
    meas = clean + noise_N * rng.standard_normal(n)
    g_rep = np.round(g, 3)  # the motors report 1 um
    keep = rng.random(n) >= drop_fraction
    keep[0] = True
    idx = np.flatnonzero(keep)
    lines = [f"{t[i]:.4f},{meas[i]:.4f},{g_rep[i]:.3f}" for i in idx]
    garbled = []
    if garble_fraction > 0:
        choice = np.flatnonzero(rng.random(idx.size) < garble_fraction)
        kinds = ("", "nan", "ERR", "-")
        for j in choice:
            parts = lines[j].split(",")
            col = int(rng.integers(1, 3))
            parts[col] = kinds[int(rng.integers(len(kinds)))]
            lines[j] = ",".join(parts)
            garbled.append(int(j) + 2)  # 1-based file line, header is line 1
    return SimulatedForceLog(
        time_s=t[idx],
        force_N=meas[idx],
        gap_mm=g_rep[idx],
        time_clean_s=t,
        force_clean_N=clean,
        lines=lines,
        n_dropped=int(n - idx.size),
        garbled_lines=garbled,
    )


def window_jump(
    t: np.ndarray, force: np.ndarray, t_event: float, window_s: float
) -> float:
    """Mean force over ``window_s`` after ``t_event`` minus the mean over ``window_s``
    before it (N), the summary's ``force_jump_N``."""
    after = (t > t_event) & (t <= t_event + window_s)
    before = (t >= t_event - window_s) & (t < t_event)
    return float(force[after].mean() - force[before].mean())
