"""Force fit: exact answers, refusals, and the coverage of the reported errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from sulcus_lab.compare.forcefit import (
    fit_force,
    model_curve_from_branch_arrays,
    read_model_curve_csv,
)
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.measured.force import measured_loading_curve

MODEL_GAP = np.linspace(11.0, 17.0, 121)
# a smooth, curved model: a linear fit in gap alone could not imitate it
MODEL_F = 0.03 - 0.004 * (MODEL_GAP - 11.0) + 0.00025 * (MODEL_GAP - 11.0) ** 2


def _data(rng, n=20, scale=281.0, offset=0.04, sigma=0.006):
    gap = np.sort(rng.uniform(12.0, 16.0, n))
    std = sigma * rng.uniform(0.8, 1.25, n)
    y = scale * np.interp(gap, MODEL_GAP, MODEL_F) + offset
    return gap, y + std * rng.standard_normal(n), std


def test_noiseless_data_give_the_exact_parameters():
    gap = np.linspace(12.2, 15.8, 19)
    y = 281.0 * np.interp(gap, MODEL_GAP, MODEL_F) + 0.04
    res = fit_force(gap, y, np.full(gap.size, 0.006), MODEL_GAP, MODEL_F)
    np.testing.assert_allclose([res.scale, res.offset_N], [281.0, 0.04], rtol=1e-10)
    np.testing.assert_allclose(res.residuals_N, 0.0, atol=1e-11)
    assert res.status == 0 and res.n_points == 19


def test_matches_the_normal_equations_of_weighted_least_squares():
    rng = np.random.default_rng(3)
    gap, y, std = _data(rng)
    res = fit_force(gap, y, std, MODEL_GAP, MODEL_F, errors="absolute")
    fm = np.interp(gap, MODEL_GAP, MODEL_F)
    a = np.column_stack([fm, np.ones_like(fm)])
    w = np.diag(1.0 / std**2)
    cov = np.linalg.inv(a.T @ w @ a)
    p = cov @ a.T @ w @ y
    np.testing.assert_allclose([res.scale, res.offset_N], p, rtol=1e-9)
    np.testing.assert_allclose(
        [res.scale_err, res.offset_err_N], np.sqrt(np.diag(cov)), rtol=1e-9
    )
    chi2 = np.sum(((y - a @ p) / std) ** 2) / (gap.size - 2)
    np.testing.assert_allclose(res.chi2_red, chi2, rtol=1e-9)
    scaled = fit_force(gap, y, std, MODEL_GAP, MODEL_F, errors="scaled")
    np.testing.assert_allclose(
        scaled.scale_err, res.scale_err * np.sqrt(chi2), rtol=1e-9
    )


N_DATASETS = 3000


def _coverage(errors: str, true_sigma_factor: float, n: int) -> tuple[float, float]:
    rng = np.random.default_rng(20261213)
    hits = np.zeros(2)
    for _ in range(N_DATASETS):
        gap = np.sort(rng.uniform(12.0, 16.0, n))
        std = 0.006 * rng.uniform(0.8, 1.25, n)
        y = (
            281.0 * np.interp(gap, MODEL_GAP, MODEL_F)
            + 0.04
            + true_sigma_factor * std * rng.standard_normal(n)
        )
        r = fit_force(gap, y, std, MODEL_GAP, MODEL_F, errors=errors)
        hits += [
            abs(r.scale - 281.0) <= 2 * r.scale_err,
            abs(r.offset_N - 0.04) <= 2 * r.offset_err_N,
        ]
    return tuple(hits / N_DATASETS)


@pytest.mark.parametrize(
    ("errors", "factor", "n"),
    [
        pytest.param("absolute", 1.0, 12, id="absolute-correct-std"),
        pytest.param("scaled", 1.0, 12, id="scaled-correct-std"),
        pytest.param("scaled", 0.1, 12, id="scaled-std-10x-too-large"),
        pytest.param("scaled", 3.0, 25, id="scaled-std-3x-too-small"),
    ],
)
def test_two_sigma_intervals_cover_the_truth_at_the_stated_rate(errors, factor, n):
    # Expected coverage of +-2 reported errors: Gaussian for known std, Student t with
    # n - 2 degrees of freedom when the covariance is scaled by chi2_red.
    expected = (
        2 * stats.norm.cdf(2) - 1
        if errors == "absolute"
        else 2 * stats.t.cdf(2, n - 2) - 1
    )
    tol = 4 * np.sqrt(expected * (1 - expected) / N_DATASETS)
    cov_scale, cov_offset = _coverage(errors, factor, n)
    np.testing.assert_allclose(
        [cov_scale, cov_offset],
        expected,
        atol=tol,
        err_msg=f"coverage of 2-sigma intervals ({errors}, std x{1 / factor:g})",
    )


def test_absolute_errors_undercover_when_the_std_are_too_small():
    # the reason "scaled" is the default: window std need not be the points' errors
    cov_scale, _ = _coverage("absolute", 3.0, 25)
    assert cov_scale < 0.7, f"coverage {cov_scale:.3f}"


def test_two_points_are_an_exact_fit_with_status_1():
    res = fit_force(
        [12.0, 15.0],
        [4.0, 3.0],
        [0.01, 0.01],
        MODEL_GAP,
        MODEL_F,
    )
    assert res.status == 1 and np.isnan(res.chi2_red)
    np.testing.assert_allclose(res.residuals_N, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("gap", "force", "std", "match"),
    [
        pytest.param([13.0], [3.0], [0.01], "fewer than the 2", id="one-point"),
        pytest.param([], [], [], "fewer than the 2", id="no-point"),
        pytest.param(
            [13.0, 14.0, 15.0], [3, 3, 3], [0.01, 0.0, 0.01], r"std_N\[1\]", id="zero"
        ),
        pytest.param(
            [13.0, 14.0, 15.0], [3, 3, 3], [0.01, 0.01, -1], r"std_N\[2\]", id="neg"
        ),
        pytest.param(
            [10.0, 14.0, 15.0], [3, 3, 3], [0.01] * 3, "outside the model", id="below"
        ),
        pytest.param(
            [13.0, 14.0, 17.5], [3, 3, 3], [0.01] * 3, "outside the model", id="above"
        ),
        pytest.param([13.0, 14.0], [3, 3, 3], [0.01] * 3, "equal lengths", id="len"),
        pytest.param([13.0, np.nan], [3, 3], [0.01] * 2, "non-finite", id="nan-gap"),
    ],
)
def test_refuses_bad_input(gap, force, std, match):
    with pytest.raises(PipelineInputError, match=match):
        fit_force(gap, force, std, MODEL_GAP, MODEL_F)


def test_refuses_a_model_constant_over_the_data():
    with pytest.raises(PipelineInputError, match="constant"):
        fit_force(
            [13.0, 14.0, 15.0],
            [3, 3.1, 3.2],
            [0.01] * 3,
            MODEL_GAP,
            np.ones_like(MODEL_GAP),
        )


def test_model_curve_csv_round_trip_and_errors(tmp_path):
    p = tmp_path / "curve.csv"
    order = np.random.default_rng(0).permutation(MODEL_GAP.size)
    lines = [f"{float(MODEL_GAP[i])!r},{float(MODEL_F[i])!r}" for i in order]
    p.write_text("gap_mm,force\n" + "\n".join(lines) + "\n")
    g, f = read_model_curve_csv(p)
    np.testing.assert_array_equal(g, MODEL_GAP)
    np.testing.assert_array_equal(f, MODEL_F)
    bad = tmp_path / "bad.csv"
    bad.write_text("gap,force\n1,2\n3,4\n")
    with pytest.raises(PipelineInputError, match="expected 'gap_mm,force'"):
        read_model_curve_csv(bad)
    bad.write_text("gap_mm,force\n1,2\n3,x\n")
    with pytest.raises(PipelineInputError, match="line 3"):
        read_model_curve_csv(bad)
    bad.write_text("gap_mm,force\n1,2\n1,4\n")
    with pytest.raises(PipelineInputError, match="more than once"):
        read_model_curve_csv(bad)


def test_branch_arrays_give_gap_in_mm_and_keep_stable_points():
    delta = np.array([0.45, 0.40, 0.35, 0.36])
    f = np.array([0.01, 0.012, 0.015, 0.02])
    g, fm = model_curve_from_branch_arrays(delta, f, 36.0, index=[0, 0, 0, 1])
    np.testing.assert_allclose(g, [12.6, 14.4, 16.2])
    np.testing.assert_allclose(fm, [0.015, 0.012, 0.01])


BUNDLED = Path(__file__).resolve().parents[2] / "sulcus_lab" / "data" / "sample-a"


def test_measured_loading_curve_of_the_bundled_sample_stops_at_sulcification():
    gap, force, std = measured_loading_curve(BUNDLED)
    # two cycles from 15.8 mm in 0.2 mm steps; the sulcus forms during the 12.8 mm
    # dwell of cycle 0 and the 13.0 mm dwell of cycle 1 (the folder's truth file)
    c0 = np.round(np.arange(15.8, 12.9, -0.2), 6)
    c1 = np.round(np.arange(15.6, 13.1, -0.2), 6)
    np.testing.assert_allclose(gap, np.r_[c0, c1], atol=1e-9)
    assert np.all(std > 0) and np.all(np.diff(force[: c0.size]) > 0)


def test_fit_force_command_writes_json_beside_other_outputs(tmp_path):
    from sulcus_lab.cli.app import main

    exp = tmp_path / "sample-a"
    shutil.copytree(BUNDLED, exp)
    (exp / "processed").mkdir()
    (exp / "processed" / "other.txt").write_text("keep me")
    curve = tmp_path / "curve.csv"
    rows = [f"{g},{f}\n" for g, f in zip(MODEL_GAP, MODEL_F, strict=True)]
    curve.write_text("gap_mm,force\n" + "".join(rows))
    assert main(["fit-force", str(exp), "--model", str(curve)]) == 0
    doc = json.loads((exp / "processed" / "compare" / "force_fit.json").read_text())
    fields = {"scale", "scale_err", "offset_N", "offset_err_N", "chi2_red", "n_points"}
    assert fields <= set(doc["force_fit"])
    assert doc["force_fit"]["n_points"] == 28
    assert (exp / "processed" / "compare" / "force_fit.png").stat().st_size > 0
    assert (exp / "processed" / "other.txt").read_text() == "keep me"
    assert main(["fit-force", str(exp), "--model", str(tmp_path / "nope.csv")]) == 2


def _branches_h5(path, length_mm=36.0):
    """A labelled two-branch file: the smooth branch is the test model curve."""
    from toy_branches import write_toy_branches

    gq = MODEL_GAP[MODEL_GAP < 15.1]
    write_toy_branches(
        path,
        MODEL_GAP,
        MODEL_F,
        (MODEL_GAP < 12.9).astype(int),  # unstable past the fold
        gq,
        np.interp(gq, MODEL_GAP, MODEL_F) - 2e-4,
        length_mm=length_mm,
    )


def test_fit_force_command_reads_a_branches_file(tmp_path):
    from sulcus_lab.cli.app import main

    exp = tmp_path / "sample-a"
    shutil.copytree(BUNDLED, exp)
    _branches_h5(tmp_path / "branches.h5")
    assert main(["fit-force", str(exp), "--model", str(tmp_path / "branches.h5")]) == 0
    doc = json.loads((exp / "processed" / "compare" / "force_fit.json").read_text())
    # the stable smooth branch starts at 12.9 mm, the measured points at 13.0 mm
    assert doc["force_fit"]["n_points"] == 28


def test_model_from_h5_keeps_stable_smooth_and_sulcus_branches(tmp_path):
    from sulcus_lab.compare.diagram import model_from_h5

    _branches_h5(tmp_path / "b.h5")
    g, f, gs, fs = model_from_h5(tmp_path / "b.h5", 36.0)
    np.testing.assert_allclose(g, MODEL_GAP[MODEL_GAP >= 12.9 - 1e-9], rtol=1e-12)
    np.testing.assert_allclose(f, MODEL_F[MODEL_GAP >= 12.9 - 1e-9], rtol=1e-12)
    assert gs.max() < 15.1 and np.all(fs < np.interp(gs, g, f, left=np.inf))
