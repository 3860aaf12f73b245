"""Sulcification events: abrupt drops of compressive force inside dwells.

Each dwell ``[move_end_s + guard, dwell_end_s - guard]`` (known from the gap record,
see :mod:`analysis.steps`) is tested for one change point on the raw force. The
model of a dwell is a smooth viscoelastic relaxation plus one step::

    f(t) = a + b t' + sum_i c_i exp(-t' / tau_i) + d H(t - t_k) + noise,
    t' = t - move_end_s,  tau_i in {0.3, 1, 3, 10, 30} s,

linear in (a, b, c_i, d) for a given split ``t_k``. With ``Q`` an orthonormal basis of
the smooth part and ``y_r = y - Q Q^T y``, the residual sum of squares falls by
``T_k = S_k^2 / (m_k - |q_k|^2)`` when the step is added, with ``S_k = sum_{i>=k} y_r``,
``q_k = sum_{i>=k} Q_i`` and ``m_k`` the number of samples after the split: all
splits with at least half a window on each side are scanned in O(n p) with
reverse cumulative sums, and the best split with
``S_k < 0`` (a drop: the sulcus branch is less compressive) is kept.

Significance is self-calibrated against the in-dwell noise at the scale of the
reported jump: ``D(t)`` = mean over ``window_s`` after ``t`` minus mean over
``window_s`` before ``t``. The drop is ``D(t_k)`` of the force with the smooth model
(no step) removed; its noise is ``sigma_D = 1.4826 MAD(D)`` over the dwell of the
residual of the full model (smooth part and step), which includes any coloured
noise or drift at that scale. A dwell holds only about duration / window_s
independent values of ``D``, too few for a precise spread, so ``sigma_D`` is the
largest of the dwell's own value, the median over all dwells of the record (the
noise is the sensor's), and the white-noise value ``sigma sqrt(2 / n_w)``
(``sigma`` from the sample-to-sample differences, ``n_w`` samples per window),
times ``sqrt((1/n_b + 1/n_a) / (2/n_w))`` when a gap in the sampling leaves fewer
samples in the split's windows. The change point is an event when
``D(t_k) < -z* sigma_D`` with ``z* = Phi^{-1}(1 - alpha / (2 N))``: a Bonferroni
bound over the ``N`` candidate splits of the whole record for a false-alarm
probability ``alpha`` per record (default 0.01; ``z*`` is about 5.55 for 3.6e5
samples).

The event time is where the lightly smoothed force crosses half-way between the
levels before and after the drop; ``force_jump_N`` is the mean over ``window_s`` after
the drop minus the mean over ``window_s`` before it, the drop's own duration (found
from its 10 % and 90 % crossings) excluded.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.stats import norm

EVENT_COLUMNS = (
    "cycle",
    "step",
    "branch",
    "time_s",
    "time_err_s",
    "gap_mm",
    "force_jump_N",
    "force_jump_err_N",
    "force_before_N",
    "force_after_N",
    "duration_s",
    "significance",
)

RELAXATION_TAUS_S = (0.3, 1.0, 3.0, 10.0, 30.0)
#: A candidate split needs this fraction of a window on each side in its dwell.
MIN_SIDE = 0.5


@dataclass(frozen=True)
class EventSearch:
    """Result of :func:`find_events`: accepted events and the per-dwell scan."""

    events: pd.DataFrame  # EVENT_COLUMNS, one row per accepted event
    scans: pd.DataFrame  # one row per tested dwell: best candidate, z, accepted
    threshold_sigma: float
    false_alarm_rate: float
    message: str
    parameters: dict = field(default_factory=dict)


def _window_counts(t: np.ndarray, w: float, at: np.ndarray):
    i0 = np.searchsorted(t, at - w, side="left")
    i1 = np.searchsorted(t, at, side="left")
    i2 = np.searchsorted(t, at + w, side="left")
    return i0, i1, i2


def _windowed_diff(
    t: np.ndarray, y: np.ndarray, w: float, at: np.ndarray, partial: bool = False
):
    """Mean of y over [at, at + w) minus over [at - w, at); NaN without a full
    window on both sides (unless ``partial``: windows cut by the segment's ends)."""
    c = np.r_[0.0, np.cumsum(y)]
    i0, i1, i2 = _window_counts(t, w, at)
    n_b, n_a = i1 - i0, i2 - i1
    with np.errstate(invalid="ignore", divide="ignore"):
        d = (c[i2] - c[i1]) / n_a - (c[i1] - c[i0]) / n_b
    full = (n_a > 0) & (n_b > 0)
    if not partial:
        full &= (at - w >= t[0]) & (at + w <= t[-1])
    return np.where(full, d, np.nan)


def _smooth(y: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return y.copy()
    return pd.Series(y).rolling(n, center=True, min_periods=1).mean().to_numpy(float)


@dataclass(frozen=True)
class _Scan:
    k: int
    d: float  # D(t_k), N
    sigma_emp: float  # in-dwell spread of D, N
    sigma_white: float  # white-noise prediction of the spread of D, N
    count_factor: float  # >= 1: fewer samples than usual in the split's windows


def _scan_dwell(
    t: np.ndarray, y: np.ndarray, t_move_end: float, w: float, taus
) -> _Scan | None:
    n = t.size
    tp = t - t_move_end
    cols = [np.ones(n), (tp - tp.mean()) / max(np.ptp(tp), 1e-12)]
    for tau in taus:
        if tau < 0.5 * np.ptp(tp):  # longer ones are indistinguishable from linear
            cols.append(np.exp(-tp / tau))
    X = np.column_stack(cols)
    Q, R = np.linalg.qr(X)
    keep = np.abs(np.diag(R)) > 1e-8 * np.abs(R[0, 0])
    Q = Q[:, keep]
    yr = y - Q @ (Q.T @ y)
    S = np.cumsum(yr[::-1])[::-1]
    qk = np.cumsum(Q[::-1], axis=0)[::-1]
    m = np.arange(n, 0, -1, dtype=float)
    ss = m - np.einsum("ij,ij->i", qk, qk)
    # Candidate splits need a full window on each side.
    lo = int(np.searchsorted(t, t[0] + MIN_SIDE * w, side="left"))
    hi = int(np.searchsorted(t, t[-1] - MIN_SIDE * w, side="right"))
    if hi - lo < 1:
        return None
    k_all = np.arange(lo, hi)
    with np.errstate(invalid="ignore", divide="ignore"):
        T = np.where((S[k_all] < 0) & (ss[k_all] > 1e-9), S[k_all] ** 2 / ss[k_all], 0)
    if not np.any(T > 0):
        return None
    k = int(k_all[np.argmax(T)])
    # Numerator: the drop in the residual of the smooth model alone (a step fitted
    # jointly with steep decays near the dwell's start has an inflated variance).
    # Denominator: the spread of the same statistic over the dwell, on the residual
    # of the full model (the jump removed, so it cannot inflate the noise).
    at = 0.5 * (t[k - 1] + t[k])
    dk = float(_windowed_diff(t, yr, w, np.array([at]), partial=True)[0])
    H = (np.arange(n) >= k).astype(float)
    A = np.column_stack([Q, H])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    d_all = _windowed_diff(t, y - A @ coef, w, t)
    d_all = d_all[np.isfinite(d_all)]
    if d_all.size < 10:
        return None
    sigma_emp = 1.4826 * float(np.median(np.abs(d_all - np.median(d_all))))
    dy = np.diff(y)
    sigma = 1.4826 * float(np.median(np.abs(dy - np.median(dy)))) / np.sqrt(2)
    edges = np.searchsorted(t, t[0] + w * np.arange(int(np.ptp(t) // w) + 1))
    n_w = max(float(np.median(np.diff(edges))) if edges.size > 1 else 1.0, 1.0)
    # A gap in the sampling next to the split leaves fewer samples in its windows:
    # the white part of D's noise grows as sqrt(1/n_before + 1/n_after).
    i0, i1, i2 = _window_counts(t, w, np.array([at]))
    n_b, n_a = max(int(i1[0] - i0[0]), 1), max(int(i2[0] - i1[0]), 1)
    factor = max(1.0, float(np.sqrt((1.0 / n_b + 1.0 / n_a) / (2.0 / n_w))))
    return _Scan(
        k=k,
        d=dk,
        sigma_emp=sigma_emp,
        sigma_white=sigma * np.sqrt(2.0 / n_w),
        count_factor=factor,
    )


def _levels(t, y, t_k, pad, w):
    before = (t >= t_k - pad - w) & (t < t_k - pad)
    after = (t > t_k + pad) & (t <= t_k + pad + w)
    if before.sum() < 2 or after.sum() < 2:
        return None
    return float(y[before].mean()), float(y[after].mean())


def _locate(t, y, k, w, dt):
    """Half-way time, levels before/after and duration of the drop at split k.

    The force is smoothed over ``n_s`` samples, enough for its noise to be 5 % of
    the jump; the drop spans its 10 % and 90 % crossings; the half-way time is the
    crossing of ``(f_before + f_after) / 2`` (the mean of the first and last
    crossing inside the drop), with error ``sigma_s / slope``.
    """
    dy = np.diff(y)
    sigma = 1.4826 * float(np.median(np.abs(dy - np.median(dy)))) / np.sqrt(2.0)
    t_k = 0.5 * (t[k - 1] + t[k])
    lev = _levels(t, y, t_k, 0.0, w)
    if lev is None:
        # A gap in the sampling next to the drop: widen the windows.
        lev = _levels(t, y, t_k, 0.0, 3 * w)
    if lev is None:
        return None
    fb, fa = lev
    jump0 = abs(fa - fb)
    ns_max = max(3, int(0.5 * w / dt) | 1)
    ns = int(np.clip((sigma / max(0.05 * jump0, 1e-300)) ** 2, 3, ns_max)) | 1
    ys = _smooth(y, ns)
    noise = sigma / np.sqrt(ns)
    pad = 0.5 * ns * dt
    for _ in range(4):
        lev = _levels(t, y, t_k, pad, w)
        if lev is None:
            break
        fb, fa = lev
        jump = fa - fb
        near = (t >= t_k - w) & (t <= t_k + w)
        tn, yn = t[near], ys[near]
        # 10 % and 90 % crossings bracket the drop (jump < 0).
        pre = np.flatnonzero((yn > fb + 0.1 * jump) & (tn <= t_k))
        post = np.flatnonzero((yn < fb + 0.9 * jump) & (tn >= t_k))
        t10 = tn[pre[-1]] if pre.size else t_k
        t90 = tn[post[0]] if post.size else t_k
        new_pad = min(max(t_k - t10, t90 - t_k, 0.5 * ns * dt), w)
        converged = abs(new_pad - pad) < dt
        pad = new_pad
        if converged:
            break
    fb, fa = _levels(t, y, t_k, pad, w) or (fb, fa)
    half = 0.5 * (fb + fa)
    sel = np.flatnonzero((t >= t_k - pad - 2 * dt) & (t <= t_k + pad + 2 * dt))
    s = ys[sel] - half
    cross = np.flatnonzero(np.sign(s[:-1]) * np.sign(s[1:]) < 0)
    if cross.size:
        i = sel[cross]
        tc = t[i] + (t[i + 1] - t[i]) * (ys[i] - half) / (ys[i] - ys[i + 1])
        t_half = 0.5 * (float(tc[0]) + float(tc[-1]))
    else:
        t_half = t_k
    # Timing error: smoothed-force noise over the slope at half-way, the slope
    # taken as 80 % of the jump over the 10-90 % span.
    slope = 0.8 * abs(fa - fb) / max(2 * pad, dt)
    time_err = max(0.5 * dt, noise / max(slope, 1e-300))
    return {
        "time_s": t_half,
        "time_err_s": time_err,
        "force_before_N": fb,
        "force_after_N": fa,
        "force_jump_N": fa - fb,
        "duration_s": 2 * pad,
    }


def find_events(
    time_s: np.ndarray,
    force_N: np.ndarray,
    steps: pd.DataFrame,
    *,
    window_s: float = 1.0,
    guard_s: float = 0.2,
    false_alarm_rate: float = 0.01,
    relaxation_taus_s: tuple[float, ...] = RELAXATION_TAUS_S,
) -> EventSearch:
    """Find sulcification events (negative force jumps) in the dwells of ``steps``.

    Parameters
    ----------
    time_s, force_N
        the force log (s, N).
    steps
        the steps table of :func:`analysis.steps.find_steps`.
    window_s
        averaging window of the jump (s).
    guard_s
        time excluded after each move's end and before the next move's start (s).
    false_alarm_rate
        probability of one or more false events in the whole record (Bonferroni).

    Returns
    -------
    EventSearch
    """
    t_all = np.asarray(time_s, dtype=float)
    f_all = np.asarray(force_N, dtype=float)
    if not 0 < false_alarm_rate < 1:
        raise ValueError(f"false_alarm_rate = {false_alarm_rate!r}: expected (0, 1)")
    dt = float(np.median(np.diff(t_all)))
    segs = []
    for row in steps.itertuples(index=False):
        a = row.move_end_s + guard_s
        b = row.dwell_end_s - guard_s
        i0, i1 = np.searchsorted(t_all, [a, b], side="left")
        segs.append((row, int(i0), int(i1)))
    n_total = max(sum(max(i1 - i0, 1) for _, i0, i1 in segs), 1)
    z_star = float(norm.isf(false_alarm_rate / (2 * n_total)))

    scanned = []
    for row, i0, i1 in segs:
        t, y = t_all[i0:i1], f_all[i0:i1]
        scan = None
        if t.size >= 10 and t[-1] - t[0] > 2 * window_s:
            scan = _scan_dwell(t, y, row.move_end_s, window_s, relaxation_taus_s)
        scanned.append((row, i0, i1, scan))
    # A dwell holds only ~duration/window independent values of D, so its own
    # spread scatters by tens of per cent; the noise is a property of the sensor,
    # so the median over the record's dwells is pooled in (and the white-noise
    # prediction is a floor): sigma_D = max(own, pooled, white).
    emp = [s.sigma_emp for *_, s in scanned if s is not None]
    pooled = float(np.median(emp)) if emp else 0.0
    events, scans = [], []
    for row, i0, i1, scan in scanned:
        t, y = t_all[i0:i1], f_all[i0:i1]
        sigma_d = z = np.nan
        if scan is not None:
            sigma_d = max(scan.sigma_emp, pooled, scan.sigma_white)
            sigma_d *= scan.count_factor
            sigma_d = sigma_d if sigma_d > 0 else np.finfo(float).tiny
            z = -scan.d / sigma_d
        accepted = scan is not None and z > z_star
        scans.append(
            {
                "step": int(row.step),
                "cycle": int(row.cycle),
                "n_samples": int(t.size),
                "best_time_s": float(t[scan.k]) if scan else np.nan,
                "best_jump_N": scan.d if scan else np.nan,
                "noise_N": sigma_d,
                "noise_dwell_N": scan.sigma_emp if scan else np.nan,
                "noise_white_N": scan.sigma_white if scan else np.nan,
                "significance": z,
                "accepted": bool(accepted),
            }
        )
        if not accepted:
            continue
        loc = _locate(t, y, scan.k, window_s, dt)
        if loc is None:  # no samples to measure the levels: report the split
            t_k = 0.5 * (t[scan.k - 1] + t[scan.k])
            loc = {
                "time_s": t_k,
                "time_err_s": float(t[scan.k] - t[scan.k - 1]),
                "force_before_N": np.nan,
                "force_after_N": np.nan,
                "force_jump_N": scan.d,
                "duration_s": np.nan,
            }
        events.append(
            {
                "cycle": int(row.cycle),
                "step": int(row.step),
                "branch": row.branch,
                "gap_mm": float(row.gap_mm),
                "force_jump_err_N": sigma_d,
                "significance": z,
                **loc,
            }
        )
    ev = pd.DataFrame(events, columns=list(EVENT_COLUMNS))
    sc = pd.DataFrame(scans)
    return EventSearch(
        events=ev,
        scans=sc,
        threshold_sigma=z_star,
        false_alarm_rate=false_alarm_rate,
        message=(
            f"{len(ev)} event(s) in {len(sc)} dwells "
            f"(threshold {z_star:.2f} sigma, false-alarm rate {false_alarm_rate:g})"
        ),
        parameters={
            "window_s": window_s,
            "guard_s": guard_s,
            "false_alarm_rate": false_alarm_rate,
            "relaxation_taus_s": list(relaxation_taus_s),
        },
    )


def cycle_events(events: pd.DataFrame) -> dict[int, dict]:
    """The sulcification event of each cycle: its first event on the loading branch
    (else its first event)."""
    out: dict[int, dict] = {}
    for c, g in events.groupby("cycle"):
        g = g.sort_values("time_s")
        load = g[g["branch"] == "loading"]
        row = (load if len(load) else g).iloc[0]
        out[int(c)] = {k: row[k] for k in g.columns}
    return out
