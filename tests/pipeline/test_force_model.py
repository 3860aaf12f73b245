"""The Hermite force model (sulcus_lab.compare.force_model): fourth-order accuracy
between computed points (observed order from a ladder), one-sided slopes at corners, the
linear fallback for NaN slopes, and its use by ``fit_force`` / ``fit-force``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from toy_branches import _point

from solver.branch import Branch
from sulcus_lab.compare.diagram import branch_data, smooth_force_model
from sulcus_lab.compare.force_model import branch_force_model, force_model
from sulcus_lab.compare.forcefit import fit_force
from sulcus_lab.io.branches import write_branches

BUNDLED = Path(__file__).resolve().parents[2] / "sulcus_lab" / "data" / "sample-a"


def smooth_f(g):
    """A smooth force curve (any unit) on gaps of 10 … 20 mm."""
    return 0.02 * np.exp(-0.15 * (g - 10.0)) + 0.001 * np.sin(0.7 * g)


def smooth_slope(g):
    return -0.003 * np.exp(-0.15 * (g - 10.0)) + 0.0007 * np.cos(0.7 * g)


def max_error(n_nodes: int, method: str) -> tuple[float, float]:
    g = np.linspace(10.0, 20.0, n_nodes)
    slopes = smooth_slope(g) if method == "hermite" else None
    m = force_model(g, smooth_f(g), slopes)
    x = np.linspace(10.0, 20.0, 4001)
    return float(g[1] - g[0]), float(np.max(np.abs(m(x) - smooth_f(x))))


@pytest.mark.parametrize(
    ("method", "order"), [("hermite", 4.0), ("linear", 2.0)], ids=["hermite", "linear"]
)
def test_observed_order_from_a_ladder(method, order):
    """max|F_model - F| ~ h^p: p = 4 with the slopes, 2 without."""
    h, err = np.array([max_error(n, method) for n in (6, 11, 21, 41)]).T
    p = np.polyfit(np.log(h), np.log(err), 1)[0]
    assert abs(p - order) < 0.3, f"{method}: observed order {p:.2f}, expected {order}"


def test_nodes_reproduced_and_method_named():
    g = np.linspace(10.0, 20.0, 7)
    m = force_model(g, smooth_f(g), smooth_slope(g))
    np.testing.assert_allclose(m(g), smooth_f(g), rtol=1e-14)
    assert m.method == "hermite" and len(m.pieces) == 1


def test_nan_slopes_fall_back_to_linear_with_a_note():
    g = np.linspace(10.0, 20.0, 7)
    x = np.linspace(10.0, 20.0, 101)
    m = force_model(g, smooth_f(g), np.full(g.size, np.nan))
    np.testing.assert_allclose(m(x), np.interp(x, g, smooth_f(g)), rtol=1e-13)
    assert m.method == "linear" and "linear interpolation" in m.note
    # slopes known on part of the curve: Hermite there, linear where neither end
    s = smooth_slope(g)
    s[4:] = np.nan
    part = force_model(g, smooth_f(g), s)
    assert part.method == "mixed"
    assert (
        list(part.interval_method) == ["hermite"] * 3 + ["quadratic"] + ["linear"] * 2
    )
    lin = x >= g[4]
    np.testing.assert_allclose(part(x[lin]), np.interp(x[lin], g, smooth_f(g)))


def test_corner_slope_serves_the_following_piece_only():
    """A kink at a corner node: the two quadratic pieces are reproduced exactly,
    with the corner's stored (outgoing) slope used on the following side only."""
    corner = 15.0

    def f(g):
        return np.where(g > corner, 0.01 * (g - corner) ** 2, 0.03 * (corner - g))

    def fp(g):
        return np.where(g > corner, 0.02 * (g - corner), -0.03)

    g = np.linspace(20.0, 10.0, 11)  # continuation order: decreasing gap
    label = np.where(np.isclose(g, corner), "corner", "regular")
    # at the corner the solver stores the slope of the piece after it (smaller gap)
    slope = np.where(label == "corner", -0.03, fp(g))
    m = branch_force_model(g, f(g), slope, label, np.arange(g.size), 1.0)
    x = np.linspace(10.0, 20.0, 301)
    np.testing.assert_allclose(m(x), f(x), atol=1e-14)
    assert len(m.pieces) == 2


def test_fold_slope_is_never_used():
    g = np.array([13.0, 13.5, 14.0, 14.5])
    slope = smooth_slope(g)
    slope[0] = 8.3e3  # dF/dDelta at a fold: infinite in principle
    label = np.array(["fold", "regular", "regular", "regular"])
    m = branch_force_model(g, smooth_f(g), slope, label, [3, 2, 1, 0], 1.0)
    assert m.interval_method[0] == "quadratic"
    assert abs(m(np.array([13.25]))[0] - smooth_f(13.25)) < 1e-6


def diagram_with_slopes(path: Path, length_mm: float = 36.0, n: int = 9) -> None:
    """A stable smooth branch sampled coarsely (with dF/dDelta = L dF/dgap) and a
    stable sulcus branch below the fold, written as a real branches file."""
    g = np.linspace(17.5, 12.9, n)
    pts = [
        _point(gk / length_mm, smooth_f(gk), 0, 0, smooth_slope(gk) * length_mm)
        for gk in g
    ]
    pts += [
        _point(gk / length_mm, 0.6 * smooth_f(gk), 0, 3)
        for gk in np.linspace(12.5, 15.0, 6)
    ]
    write_branches(path, [Branch(B=1e-11, aspect_ratio=9.0, points=pts)])


def test_a_twin_made_from_a_diagram_recovers_its_scale(tmp_path):
    """Forces made from the exact curve between the diagram's coarse points: the
    Hermite model recovers the scale within 2 standard errors with chi2_red near 1;
    linear interpolation of the same points is biased by many standard errors."""
    from sulcus_lab.io.branches import read_branches

    diagram_with_slopes(tmp_path / "b.h5", n=6)
    bd = branch_data(read_branches(tmp_path / "b.h5")[0])
    model = smooth_force_model(bd, 36.0, "b.h5")
    assert model.method == "hermite"
    rng = np.random.default_rng(5)
    gap = np.linspace(13.0, 17.4, 23)
    scale, offset, std = 281.0, -0.3, 0.001
    force = scale * smooth_f(gap) + offset + rng.normal(0.0, std, gap.size)
    sd = np.full(gap.size, std)
    # absolute errors: the std are the true ones, so a biased model cannot hide
    # behind errors inflated by its own misfit
    kw = {"errors": "absolute"}
    her = fit_force(
        gap,
        force,
        sd,
        model.gap_mm,
        model.f,
        model_slope_per_mm=model.slope_given,
        **kw,
    )
    lin = fit_force(gap, force, sd, model.gap_mm, model.f, **kw)
    assert her.model_method == "hermite" and lin.model_method == "linear"
    assert abs(her.scale - scale) < 2 * her.scale_err, her.as_dict()
    assert abs(lin.scale - scale) > 4 * lin.scale_err, lin.as_dict()
    assert her.chi2_red < 2.0 < lin.chi2_red


def test_fit_force_command_uses_the_hermite_model(tmp_path):
    from sulcus_lab.cli.app import main

    exp = tmp_path / "sample-a"
    shutil.copytree(BUNDLED, exp)
    diagram_with_slopes(tmp_path / "branches.h5")
    assert main(["fit-force", str(exp), "--model", str(tmp_path / "branches.h5")]) == 0
    doc = json.loads((exp / "processed" / "compare" / "force_fit.json").read_text())
    assert doc["force_fit"]["model_method"] == "hermite"


def test_fold_square_root_zone_takes_no_slope():
    """Near a fold F - F_f = c sqrt(Delta - Delta_f): points closer to the fold than
    to their far neighbour give no slope, and the model then beats linear
    interpolation instead of overshooting."""
    fold = 12.0

    def f(g):
        return 0.5 - 0.1 * np.sqrt(g - fold) + 0.01 * g

    def fp(g):
        return -0.05 / np.sqrt(g - fold) + 0.01

    g = np.array([12.0005, 12.05, 12.3, 12.8, 13.5, 14.4])
    label = np.array(["regular"] * g.size)
    pid = np.arange(g.size)[::-1]  # continuation towards the fold
    m = branch_force_model(g, f(g), fp(g), label, pid, 1.0, fold_delta=fold)
    assert m.interval_method[0] != "hermite" and m.interval_method[-1] == "hermite"
    x = np.linspace(g[0], g[2], 200)
    lin = np.interp(x, g, f(g))
    assert np.max(np.abs(m(x) - f(x))) <= np.max(np.abs(lin - f(x)))
