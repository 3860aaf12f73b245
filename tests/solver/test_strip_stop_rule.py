"""The strip's stop rule: the wall-time cap never ends a run at its start point, so
every run (a resumed one too) adds at least one point and repeated re-runs of a
capped diagram finish, however long the set-up takes on a loaded machine."""

from __future__ import annotations

import time
from types import SimpleNamespace

from solver.scenes.strip.follow import _StopRule


def _point(lam: float, tlam: float = -1.0, label: str = "regular"):
    return SimpleNamespace(lam=lam, tlam=tlam, label=label)


def _rule(max_wall_s: float, started_s_ago: float) -> _StopRule:
    return _StopRule(
        overshoot=0.5,
        stop_at_fold=False,
        stop_past_unloading=None,
        max_wall_s=max_wall_s,
        t0=time.perf_counter() - started_s_ago,
    )


def test_the_start_point_is_never_stopped_by_the_cap():
    rule = _rule(max_wall_s=1.0, started_s_ago=100.0)  # set-up took 100 s
    assert rule(_point(0.9)) is None
    msg = rule(_point(0.89))
    assert msg is not None and msg.startswith("max_wall_s=1 reached")


def test_within_the_cap_nothing_stops():
    rule = _rule(max_wall_s=1e6, started_s_ago=0.0)
    assert all(rule(_point(0.9 - 0.01 * k)) is None for k in range(5))
