"""Force–gap curves: the equilibrated force at the end of each dwell against its gap.

For each step the last ``n_windows`` windows of ``window_s`` before the dwell's end
(less a guard before the next move; at most the second half of the dwell, and
never before a sulcification event of that dwell plus one window) are averaged.
With window means ``m_j``, window standard deviations ``s_j`` and ``J`` windows:

    force_N     = (1/J) sum m_j                   equilibrated force (N)
    force_std_N = sqrt((1/J) sum s_j^2)           noise in a window: the error bar
                                                  of the paper's force figures (N)
    force_sem_N = std(m_j) / sqrt(J)              uncertainty of force_N (N)
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.windows import window_stats

CURVE_COLUMNS = (
    "step",
    "cycle",
    "branch",
    "gap_mm",
    "force_N",
    "force_std_N",
    "force_sem_N",
    "n_windows",
    "t_start_s",
    "t_end_s",
)


def force_gap_curve(
    time_s: np.ndarray,
    force_N: np.ndarray,
    steps: pd.DataFrame,
    *,
    window_s: float = 1.0,
    n_windows: int = 10,
    guard_s: float = 0.2,
    events: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """Equilibrated force of every dwell (one row per step, CURVE_COLUMNS).

    Dwells too short for one full window give NaN force and ``n_windows = 0``.
    """
    t = np.asarray(time_s, dtype=float)
    f = np.asarray(force_N, dtype=float)
    ev_time = {}
    if events is not None and len(events):
        for e in events.itertuples(index=False):
            ev_time[int(e.step)] = float(e.time_s) + 0.5 * float(e.duration_s)
    rows = []
    for s in steps.itertuples(index=False):
        t_end = s.dwell_end_s - guard_s
        t_dwell0 = s.move_end_s + guard_s
        t_start = max(
            t_end - n_windows * window_s,
            0.5 * (t_dwell0 + t_end),
            ev_time.get(int(s.step), -np.inf) + window_s,
        )
        # Align windows to the dwell's end: whole windows only.
        j = int(np.floor((t_end - t_start) / window_s + 1e-9))
        out = {
            "step": int(s.step),
            "cycle": int(s.cycle),
            "branch": s.branch,
            "gap_mm": float(s.gap_mm),
            "force_N": np.nan,
            "force_std_N": np.nan,
            "force_sem_N": np.nan,
            "n_windows": 0,
            "t_start_s": np.nan,
            "t_end_s": float(t_end),
        }
        if j >= 1:
            t0 = t_end - j * window_s
            i0, i1 = np.searchsorted(t, [t0, t_end])
            w = window_stats(t[i0:i1], f[i0:i1], window_s, t0=t0, t_end=t_end)
            w = w[w["count"] > 1]
            if len(w):
                m = w["mean"].to_numpy()
                out.update(
                    force_N=float(m.mean()),
                    force_std_N=float(np.sqrt(np.mean(w["std"].to_numpy() ** 2))),
                    force_sem_N=(
                        float(np.std(m, ddof=1) / np.sqrt(m.size))
                        if m.size > 1
                        else np.nan
                    ),
                    n_windows=int(m.size),
                    t_start_s=float(t0),
                )
        rows.append(out)
    return pd.DataFrame(rows, columns=list(CURVE_COLUMNS))


def loading_drops(curve: pd.DataFrame, *, n_sigma: float = 10.0) -> pd.DataFrame:
    """Steps of a loading branch where the equilibrated force falls against the
    trend: a sulcification that no dwell shows (during a plate move, or too close
    to one for the change-point test).

    On a loading branch the compressive force rises step by step. For each
    loading step j with increment ``d_j = F_j - F_{j-1}`` the expected increment
    is the median of the (up to four) neighbouring increments; the step is listed
    when ``median - d_j`` exceeds both ``n_sigma`` standard errors of the
    difference and half the expected increment.

    Returns
    -------
    DataFrame with columns ``cycle``, ``step``, ``gap_mm``, ``drop_N`` (expected
    minus measured increment, N).
    """
    rows = []
    for c, cyc in curve.groupby("cycle"):
        ld = cyc[cyc["branch"] == "loading"].sort_values("step")
        f = ld["force_N"].to_numpy(float)
        sem = np.nan_to_num(ld["force_sem_N"].to_numpy(float))
        if f.size < 4:
            continue
        d = np.diff(f)
        for j in range(d.size):
            nb = np.r_[d[max(0, j - 2) : j], d[j + 1 : j + 3]]
            nb = nb[np.isfinite(nb)]
            if nb.size < 2 or not np.isfinite(d[j]):
                continue
            expected = float(np.median(nb))
            drop = expected - float(d[j])
            err = float(np.hypot(sem[j], sem[j + 1]))
            if expected > 0 and drop > max(n_sigma * err, 0.5 * expected):
                rows.append(
                    {
                        "cycle": int(c),
                        "step": int(ld["step"].iloc[j + 1]),
                        "gap_mm": float(ld["gap_mm"].iloc[j + 1]),
                        "drop_N": drop,
                    }
                )
    return pd.DataFrame(rows, columns=["cycle", "step", "gap_mm", "drop_N"])
