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
