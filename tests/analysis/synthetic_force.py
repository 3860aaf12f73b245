"""Seeded synthetic force logs with known steps, cycles and sulcification events.

The plates step the gap down by ``step_mm`` from ``gap0_mm`` ``n_down`` times, then
back up, for ``n_cycles`` cycles; each move is a smooth ramp of ``move_s`` followed by
a dwell. Force model (N)::

    f = f0 + k (gap0 - gap)                            elastic response
        + A (-dgap / step) exp(-(t - t_end) / tau)     relaxation after each move
        + J s(t)                                       sulcus branch (J < 0)
        + drift (random walk) + white noise,

where ``s`` rises from 0 to 1 as a smooth ramp of ``event_s`` centred on the event
time (the half-way time) and returns to 0 during the unloading move that reaches
``vanish_gap_mm`` (no second jump, as in the paper). Sampling: ``rate_hz`` with
uniform jitter, optional missing stretches. The gap is reported quantised to
``gap_quantum_mm`` with optional reading noise.

The plate protocol and the raised-cosine ramps are those of the digital twin,
:mod:`sulcus_lab.synth.force` (``step_schedule``, ``plate_motion``,
``PlateMotion.gap_at``, ``raised_cosine``); the force model is not, on purpose: this
helper tests the detectors against a constant jump ``J``, a per-step exponential
relaxation and a random-walk drift, with dwells of random length and missing
stretches, while the twin's force is ``scale * [f(g) - s D(g)]`` of a model curve
with a viscoelastic overshoot ODE, a linear drift and dropped or garbled rows.
"""

from __future__ import annotations

import gzip
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from sulcus_lab.synth.force import plate_motion, raised_cosine, step_schedule


@dataclass(frozen=True)
class Spec:
    seed: int = 0
    rate_hz: float = 100.0
    noise_N: float = 0.006
    step_mm: float = 0.2
    gap0_mm: float = 15.8
    n_down: int = 12
    n_cycles: int = 2
    dwell_s: float = 30.0
    move_s: float = 0.9
    rest_s: float = 15.0
    f0_N: float = 2.9
    k_N_per_mm: float = 0.45
    relax_N: float = 0.008
    relax_tau_s: float = 3.0
    drift_N_per_sqrt_s: float = 0.0
    jitter: float = 0.0  # fraction of the sampling interval (uniform, +-)
    missing: int = 0  # number of missing stretches of 0.5-2 s
    gap_quantum_mm: float = 0.001
    gap_noise_mm: float = 0.0
    # Critical gaps of each cycle (None: no event in that cycle).
    critical_gap_mm: tuple[float | None, ...] = (13.7, 13.9)
    vanish_gap_mm: float = 15.0
    jump_N: float = -0.12
    event_s: float = 0.2
    event_margin_s: float = 3.0  # events at least this far from the dwell's ends
    # When set, events at this time after the move's end instead (negative: during
    # the move).
    event_offset_s: float | None = None


@dataclass
class Synthetic:
    spec: Spec
    time_s: np.ndarray
    force_N: np.ndarray
    gap_mm: np.ndarray
    steps: pd.DataFrame  # true steps (same columns as analysis.steps)
    events: list[dict] = field(default_factory=list)  # true events


def make_log(spec: Spec) -> Synthetic:
    """The log of ``spec`` (see the module docstring) with its true steps and events;
    the protocol is :func:`sulcus_lab.synth.force.step_schedule` with random dwells
    (``dwell_s`` times U(0.9, 1.1)) timed by
    :func:`~sulcus_lab.synth.force.plate_motion`,
    the gap its :meth:`~sulcus_lab.synth.force.PlateMotion.gap_at`."""
    rng = np.random.default_rng(spec.seed)
    # Schedule of held gaps: rest, then n_down down and n_down up per cycle.
    levels_a, cycles, loading = step_schedule(
        spec.gap0_mm, spec.step_mm, spec.n_down, spec.n_cycles
    )
    n_moves = levels_a.size - 1
    dwells = spec.dwell_s * rng.uniform(0.9, 1.1, n_moves)
    plates = plate_motion(
        levels_a, cycles, loading, np.r_[spec.rest_s, dwells], spec.move_s
    )
    move_start, move_end = plates.t_end[:-1], plates.t_start[1:]
    t_end = plates.t_end[-1]
    dt = 1.0 / spec.rate_hz
    time = np.arange(0.0, t_end, dt)
    if spec.jitter:
        time = time + rng.uniform(-spec.jitter, spec.jitter, time.size) * dt * 0.5
        time[0] = 0.0
    keep = np.ones(time.size, dtype=bool)
    for _ in range(spec.missing):
        a = rng.uniform(0.05, 0.95) * t_end
        keep &= ~((time >= a) & (time < a + rng.uniform(0.5, 2.0)))
    time = np.round(time[keep], 6)

    gap = plates.gap_at(time)
    relax = np.zeros(time.size)
    for j in range(n_moves):
        b = move_end[j]
        d = levels_a[j + 1] - levels_a[j]
        relax_j = np.where(
            time >= b,
            spec.relax_N
            * (-d / spec.step_mm)
            * np.exp(-np.clip(time - b, 0, None) / spec.relax_tau_s),
            0.0,
        )
        nxt = move_start[j + 1] if j + 1 < n_moves else np.inf
        relax += np.where(time < nxt, relax_j, 0.0)

    # Steps truth (step 0 the rest).
    steps = pd.DataFrame(
        {
            "step": np.arange(levels_a.size),
            "cycle": cycles,
            "branch": np.where(loading, "loading", "unloading").tolist(),
            "move_start_s": np.r_[np.nan, move_start],
            "move_end_s": np.r_[0.0, move_end],
            "dwell_end_s": np.r_[move_start, time[-1]],
            "gap_mm": levels_a,
            "gap_before_mm": np.r_[np.nan, levels_a[:-1]],
        }
    )

    sulcus = np.zeros(time.size)
    events = []
    for c in range(spec.n_cycles):
        gc = spec.critical_gap_mm[c] if c < len(spec.critical_gap_mm) else None
        if gc is None:
            continue
        cyc_steps = steps[(steps["cycle"] == c) & (steps["branch"] == "loading")]
        hit = cyc_steps[cyc_steps["gap_mm"] <= gc + 1e-9]
        if not len(hit):
            continue
        s = hit.iloc[0]
        lo = s.move_end_s + spec.event_margin_s
        hi = s.dwell_end_s - spec.event_margin_s
        te = float(rng.uniform(lo, hi))
        if spec.event_offset_s is not None:
            te = float(s.move_end_s + spec.event_offset_s)
        # The sulcus vanishes during the unloading move reaching vanish_gap_mm.
        unl = steps[
            (steps["cycle"] == c)
            & (steps["branch"] == "unloading")
            & (steps["gap_mm"] >= spec.vanish_gap_mm - 1e-9)
        ]
        s_on = raised_cosine((time - te) / spec.event_s + 0.5)
        if len(unl):
            u = unl.iloc[0]
            s_off = 1.0 - raised_cosine((time - u.move_start_s) / spec.move_s)
        else:
            s_off = np.ones(time.size)
        sulcus += s_on * s_off
        events.append(
            {
                "cycle": c,
                "step": int(s.step),
                "time_s": te,
                "gap_mm": float(s.gap_mm),
                "jump_N": spec.jump_N,
            }
        )
    drift = np.zeros(time.size)
    if spec.drift_N_per_sqrt_s:
        steps_rw = rng.normal(0.0, spec.drift_N_per_sqrt_s * np.sqrt(dt), time.size)
        drift = np.cumsum(steps_rw)
    force = (
        spec.f0_N
        + spec.k_N_per_mm * (spec.gap0_mm - gap)
        + relax
        + spec.jump_N * sulcus
        + drift
        + rng.normal(0.0, spec.noise_N, time.size)
    )
    reported = gap + (
        rng.normal(0.0, spec.gap_noise_mm, time.size) if spec.gap_noise_mm else 0.0
    )
    if spec.gap_quantum_mm:
        reported = np.round(reported / spec.gap_quantum_mm) * spec.gap_quantum_mm
    return Synthetic(spec, time, force, np.round(reported, 9), steps, events)


def write_csv(
    path: Path,
    syn: Synthetic,
    *,
    bad_lines: dict[int, str] | None = None,
    blank_after: tuple[int, ...] = (),
) -> Path:
    """Write ``syn`` as a force CSV (gzipped when ``path`` ends in .gz).

    ``bad_lines`` maps a data-row index to the text written instead of that row;
    ``blank_after`` inserts blank lines after those data rows.
    """
    bad_lines = bad_lines or {}
    rows = ["time_s,force_N,gap_mm"]
    blanks = set(blank_after)
    for i, (t, f, g) in enumerate(
        zip(syn.time_s, syn.force_N, syn.gap_mm, strict=True)
    ):
        rows.append(bad_lines.get(i, f"{t:.6f},{f:.6f},{g:.6f}"))
        if i in blanks:
            rows.append("")
    text = "\n".join(rows) + "\n"
    if str(path).endswith(".gz"):
        with gzip.open(path, "wt") as fh:
            fh.write(text)
    else:
        path.write_text(text)
    return path
