"""Fixed-width averaging windows of a sampled signal.

Window ``k`` holds the samples with ``t0 + k w <= t < t0 + (k + 1) w``, where ``t0``
is the record's first time (not the clock's day) and ``w = window_s``. Per window:
mean ``m = (1/n) sum f_i``, sample standard deviation
``s = sqrt(sum (f_i - m)^2 / (n - 1))`` (NaN for ``n = 1``) and the count ``n``.
Empty windows (a gap in the sampling) are dropped, never reported as zero.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.errors import ExperimentError


def window_stats(
    time_s: np.ndarray,
    values: np.ndarray,
    window_s: float,
    *,
    t0: float | None = None,
    t_end: float | None = None,
) -> pd.DataFrame:
    """Mean, std and count of ``values`` in windows of ``window_s`` seconds.

    Parameters
    ----------
    time_s, values
        samples (s, any unit); ``time_s`` increasing.
    window_s
        window width (s), positive.
    t0
        start of window 0 (default: ``time_s[0]``). Samples before ``t0`` (or at or
        after ``t_end``) are ignored.

    Returns
    -------
    DataFrame with columns ``t_start_s``, ``t_mid_s``, ``mean``, ``std``, ``count``
    (one row per non-empty window, in time order; ``window`` is its index k).
    """
    if not (np.isfinite(window_s) and window_s > 0):
        raise ExperimentError(f"window_s = {window_s!r}: expected a positive number")
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(values, dtype=float)
    if t.shape != v.shape:
        raise ValueError(f"time_s shape {t.shape} differs from values {v.shape}")
    cols = ["window", "t_start_s", "t_mid_s", "mean", "std", "count"]
    if t.size == 0:
        return pd.DataFrame({c: np.array([], dtype=float) for c in cols})
    start = float(t[0]) if t0 is None else float(t0)
    keep = t >= start
    if t_end is not None:
        keep &= t < t_end
    t, v = t[keep], v[keep]
    if t.size == 0:
        return pd.DataFrame({c: np.array([], dtype=float) for c in cols})
    k = np.floor((t - start) / window_s).astype(np.int64)
    n_win = int(k[-1]) + 1
    n = np.bincount(k, minlength=n_win)
    # Shifted sums (about each window's first sample) keep the variance exact
    # for large offsets such as forces of a few N with mN noise.
    first = np.zeros(n_win)
    idx_first = np.flatnonzero(np.r_[True, np.diff(k) != 0])
    first[k[idx_first]] = v[idx_first]
    d = v - first[k]
    s1 = np.bincount(k, weights=d, minlength=n_win)
    s2 = np.bincount(k, weights=d * d, minlength=n_win)
    nz = n > 0
    kk = np.flatnonzero(nz)
    nn = n[nz].astype(float)
    mean_d = s1[nz] / nn
    with np.errstate(invalid="ignore", divide="ignore"):
        var = (s2[nz] - nn * mean_d**2) / (nn - 1)
    var = np.where(nn > 1, np.maximum(var, 0.0), np.nan)
    return pd.DataFrame(
        {
            "window": kk,
            "t_start_s": start + kk * window_s,
            "t_mid_s": start + (kk + 0.5) * window_s,
            "mean": first[nz] + mean_d,
            "std": np.sqrt(var),
            "count": n[nz],
        }
    )
