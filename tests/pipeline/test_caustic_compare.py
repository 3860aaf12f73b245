"""Caustic comparison: NCC, resampling, shadow events, and the Fig. 4 figure."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sulcus_lab.compare.caustics import (
    compare_caustics,
    ncc_per_step,
    resample,
    shadow_events,
)
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.synth.caustic import CausticModel

MODEL = CausticModel()
X = np.linspace(-4.0, 4.0, 161)


def _history(ws, x=X, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    rows = [MODEL.irradiance(x, w) for w in ws]
    h = np.array(rows) / MODEL.peak_smooth()
    return h + noise * rng.standard_normal(h.shape) + 0.07


def _protocol():
    gaps = np.r_[np.arange(15.8, 12.19, -0.2), np.arange(12.4, 15.81, 0.2)]
    gaps = np.round(gaps, 6)
    n_down = 19
    state = np.zeros(gaps.size, bool)
    state[15:33] = True  # formation at step 15 (12.8 mm), vanishing at 33 (15.2 mm)
    ws = np.where(
        state,
        [MODEL.shadow_half_width(g, 12.9, 15.1) for g in gaps],
        0.0,
    )
    return gaps, ws, n_down


def test_ncc_of_affine_copies_and_of_constants():
    rng = np.random.default_rng(1)
    a = rng.random((4, 50))
    np.testing.assert_allclose(ncc_per_step(a, 3.0 * a + 2.0), 1.0, rtol=1e-12)
    np.testing.assert_allclose(ncc_per_step(a, -a), -1.0, rtol=1e-12)
    b = a.copy()
    b[2] = 5.0
    assert np.isnan(ncc_per_step(a, b)[2])


def test_resampling_error_converges_at_second_order():
    f = np.sin
    x_dst = np.linspace(-1.0, 1.0, 37)
    hs, errs = [], []
    for n in (11, 21, 41, 81, 161):
        x_src = np.linspace(-1.2, 1.2, n)
        out = resample(x_src, f(x_src)[None, :], x_dst)[0]
        hs.append(x_src[1] - x_src[0])
        errs.append(np.abs(out - f(x_dst)).max())
    rate = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 1.8 < rate < 2.2, f"observed rate {rate:.2f}, expected 2"
    out = resample(np.linspace(0, 1, 5), np.ones((1, 5)), np.array([-0.1, 0.5, 1.1]))
    assert np.isnan(out[0, 0]) and np.isnan(out[0, 2]) and out[0, 1] == 1.0


@pytest.mark.parametrize("noise", [0.0, 0.02], ids=["clean", "noisy"])
def test_shadow_detector_on_the_analytic_caustic(noise):
    h = _history([0.0, 0.6, 1.2, 2.0], noise=noise, seed=3)
    flags, _ = shadow_events(X, h, np.arange(4.0))
    assert flags.tolist() == [False, True, True, True]


def test_events_per_cycle_are_the_known_steps():
    gaps, ws, _ = _protocol()
    h = _history(ws, noise=0.01)
    two = np.vstack([h, h])
    cycles = np.r_[np.zeros(gaps.size, int), np.ones(gaps.size, int)]
    flags, events = shadow_events(X, two, np.r_[gaps, gaps], cycles)
    np.testing.assert_array_equal(flags, np.r_[ws > 0, ws > 0])
    for ci, ev in enumerate(events):
        assert ev.cycle == ci
        assert ev.formation_step == 15 + ci * gaps.size
        assert ev.vanishing_step == 33 + ci * gaps.size
        assert ev.formation_gap_mm == pytest.approx(12.8)
        assert ev.vanishing_gap_mm == pytest.approx(15.2)


def test_compare_measured_with_a_shifted_simulation_on_another_grid():
    gaps, ws, _ = _protocol()
    measured = _history(ws, noise=0.01, seed=5)
    # simulation: finer grid, other scale, and its sulcus forms one step later and
    # vanishes one step earlier
    x_sim = np.linspace(-5.0, 5.0, 801)
    ws_sim = ws.copy()
    ws_sim[15] = 0.0
    ws_sim[32] = 0.0
    simulated = 40.0 * _history(ws_sim, x=x_sim)
    res = compare_caustics(measured, X, simulated, x_sim, gaps)
    assert res.status == 0, res.message
    # measured minus simulated: 12.8 - 12.6 mm
    np.testing.assert_allclose(res.formation_gap_diff_mm, [0.2], atol=1e-9)
    # measured minus simulated: 15.2 - 15.0 mm
    np.testing.assert_allclose(res.vanishing_gap_diff_mm, [0.2], atol=1e-9)
    same = np.ones(gaps.size, bool)
    same[[15, 32]] = False
    assert np.all(res.ncc[same] > 0.97), res.ncc[same].min()
    assert np.all(res.ncc[~same] < res.ncc[same].min())
    d = res.as_dict()
    assert d["measured_events"][0]["formation_step"] == 15
    assert d["simulated_events"][0]["formation_step"] == 16


def test_compare_reports_missing_events_and_refuses_bad_shapes():
    gaps, ws, _ = _protocol()
    m = _history(ws)
    s = _history(np.zeros_like(ws))
    res = compare_caustics(m, X, s, X, gaps)
    assert res.status == 1 and "no simulated formation" in res.message
    assert res.formation_gap_diff_mm == [None]
    with pytest.raises(PipelineInputError, match="steps"):
        compare_caustics(m, X, s[:-1], X, gaps)
    with pytest.raises(PipelineInputError, match="overlap"):
        compare_caustics(m, X, s, X + 100.0, gaps)


def test_events_read_from_a_twin_video_match_its_truth(tmp_path):
    """End to end: sample the twin's caustic record along its raster line."""
    import cv2

    from sulcus_lab.synth.twin import SynthParams, make_twin
    from sulcus_lab.synth.video import CameraModel

    cam = CameraModel(
        width_px=160,
        height_px=100,
        mm_per_px=0.1,
        axis_px=(80.0, 50.0),
        line_half_length_px=70.0,
    )
    p = dataclasses.replace(
        SynthParams(dwell_s=10.0, first_rest_s=8.0, rate_hz=10.0, tau_s=1.0),
        camera=cam,
        n_cycles=1,
        write_beads=False,
        write_highspeed=False,
    )
    truth = make_twin(tmp_path / "exp", params=p, seed=2)
    cap = cv2.VideoCapture(str(tmp_path / "exp" / "caustic.avi"))
    rows = []
    while True:
        ok, fr = cap.read()
        if not ok:
            break
        rows.append(fr[48:53, 10:151, 1].astype(float).mean(axis=0))
    x = (np.arange(10, 151) - 80) * 0.1
    gaps = [f["gap_mm"] for f in truth["caustic_frames"]]
    flags, events = shadow_events(x, np.array(rows), gaps)
    np.testing.assert_array_equal(flags, [f["shadow"] for f in truth["caustic_frames"]])
    c = truth["summary"]["cycles"][0]["caustic"]
    assert events[0].formation_gap_mm == c["formation_gap_mm"]
    assert events[0].vanishing_gap_mm == c["vanishing_gap_mm"]


def test_comparison_figure_is_written(tmp_path):
    from sulcus_lab.compare.caustics import fig4_from_arrays
    from sulcus_lab.figures.compare import plot_fig4

    gaps, ws, _ = _protocol()
    h = _history(ws)
    res = compare_caustics(h, X, h, X, gaps)
    ev = res.measured_events[0]
    fig4 = fig4_from_arrays(
        h,
        X,
        res.simulated_resampled,
        res.x_mm,
        gaps,
        measured_events=(ev.formation_step, ev.vanishing_step),
        simulated_events=(ev.formation_step, ev.vanishing_step),
        ncc=res.ncc,
    )
    paths = plot_fig4(tmp_path / "fig4", fig4, pdf=True)
    assert [q.suffix for q in paths] == [".png", ".pdf"]
    assert all(q.stat().st_size > 1000 for q in paths)


def _sample_line(frames, meta, channel=1, half_width=2):
    """Raster along the (possibly tilted) line, averaged over 2 * half_width + 1
    parallel lines, 0.5 px steps; x from the point nearest axis_px."""
    import cv2

    (u0, v0), (u1, v1) = meta["raster_line_px"]
    au, av = meta["axis_px"]
    length = np.hypot(u1 - u0, v1 - v0)
    e = np.array([u1 - u0, v1 - v0]) / length
    n = np.array([-e[1], e[0]])
    s = np.arange(0, length + 1e-9, 0.5)
    rows = []
    for img in frames:
        g = img[:, :, channel].astype(np.float32)
        acc = np.zeros(s.size)
        for off in range(-half_width, half_width + 1):
            uu = (u0 + s * e[0] + off * n[0]).astype(np.float32)[None, :]
            vv = (v0 + s * e[1] + off * n[1]).astype(np.float32)[None, :]
            acc += cv2.remap(g, uu, vv, cv2.INTER_LINEAR)[0]
        rows.append(acc / (2 * half_width + 1))
    x = (s - np.dot([au - u0, av - v0], e)) * meta["mm_per_px"]
    return x, np.array(rows)


@pytest.mark.parametrize("seed", [0, 3], ids=["lab0", "lab3"])
def test_shadow_flags_of_randomized_labs_match_their_truth(tmp_path, seed):
    import tomllib

    import cv2

    from sulcus_lab.synth.twin import SynthParams, make_twin

    p = SynthParams.random(np.random.default_rng(seed), quick=True)
    p = dataclasses.replace(p, n_cycles=1, write_beads=False, write_highspeed=False)
    truth = make_twin(tmp_path / "exp", params=p, seed=seed)
    meta = tomllib.loads((tmp_path / "exp" / "experiment.toml").read_text())["camera"]
    path = tmp_path / "exp" / meta["file"]
    if path.is_dir():
        frames = [
            cv2.imread(str(q), cv2.IMREAD_UNCHANGED) for q in sorted(path.iterdir())
        ]
    else:
        cap = cv2.VideoCapture(str(path))
        frames = []
        while (fr := cap.read())[0]:
            frames.append(fr[1])
    x, rows = _sample_line(frames, meta)
    gaps = [f["gap_mm"] for f in truth["caustic_frames"]]
    flags, events = shadow_events(x, rows, gaps)
    np.testing.assert_array_equal(flags, [f["shadow"] for f in truth["caustic_frames"]])
    c = truth["summary"]["cycles"][0]["caustic"]
    assert (events[0].formation_gap_mm, events[0].vanishing_gap_mm) == (
        c["formation_gap_mm"],
        c["vanishing_gap_mm"],
    )


# ------------------------------------------------------------------ Fig. 4 record
def test_mapped_events_follow_the_mapping_per_cycle():
    from sulcus_lab.compare.caustics import mapped_events

    gap = np.r_[np.linspace(15, 12, 7), np.linspace(12.5, 15, 6)]
    gap = np.r_[gap, gap]
    cycle = np.repeat([0, 1], gap.size // 2)
    ev = mapped_events([5, 18], [10, 23], gap, cycle)
    assert [(e.cycle, e.formation_step, e.vanishing_step) for e in ev] == [
        (0, 5, 10),
        (1, 18, 23),
    ]
    assert ev[1].formation_gap_mm == gap[18] and ev[1].vanishing_gap_mm == gap[23]
    # a cycle whose sulcus never vanishes, and one that never forms
    ev = mapped_events([5], [], gap, cycle)
    assert ev[0].vanishing_step is None and ev[1].formation_step is None


def test_ncc_by_phase_splits_at_the_measured_events():
    from sulcus_lab.compare.caustics import CausticEvents, ncc_by_phase, step_phases

    cycle = np.repeat([0, 1], 6)
    events = [
        CausticEvents(0, 2, 4, 12.8, 15.2),
        CausticEvents(1, 8, None, 12.8, None),
    ]
    phase = step_phases(events, cycle)
    assert (
        list(phase)
        == ["before"] * 2
        + ["during"] * 2
        + ["after"] * 2
        + ["before"] * 2
        + ["during"] * 4
    )
    ncc = np.array([1.0, 0.8, 0.0, np.nan, 0.6, 0.4, 0.9, 0.9, 0.1, 0.1, 0.1, 0.3])
    m = ncc_by_phase(ncc, phase)
    assert m["before_sulcus"] == pytest.approx(0.9)
    assert m["during_sulcus"] == pytest.approx(0.12)
    assert m["after_sulcus"] == pytest.approx(0.5)


def test_shadow_extent_and_out_of_field_on_a_wide_screen():
    """The analytic caustic on a wide screen: the flank separation grows with the
    shadow; cropped to a narrow field, the same steps are flagged beyond it."""
    from sulcus_lab.compare.caustics import shadow_history

    x = np.linspace(-12.0, 12.0, 481)
    gaps, ws, _ = _protocol()
    sh = shadow_history(x, _history(ws, x), gaps)
    sep = sh.flank_separation_mm
    assert np.all(np.isfinite(sep[sh.shows]))
    assert np.isnan(sep[~sh.shows]).all()
    wide = sh.shows & (sep > 2.0)
    assert wide.any()
    flagged = sh.beyond(-1.0, 1.0)
    np.testing.assert_array_equal(flagged[wide], True)
    assert not sh.beyond(-12.0, 12.0).any()


def test_sheet_normalized_puts_both_histories_on_one_scale():
    from sulcus_lab.compare.caustics import sheet_normalized

    gaps, ws, _ = _protocol()
    h = _history(ws)
    a, pa = sheet_normalized(h)
    b, pb = sheet_normalized(40.0 * h)
    np.testing.assert_allclose(a, b, rtol=1e-12)
    assert pb == pytest.approx(40.0 * pa) and np.nanmax(a[0]) == 1.0
    with pytest.raises(PipelineInputError, match="first step"):
        sheet_normalized(np.zeros((3, 5)))


def test_simulated_events_replaced_by_the_mapping():
    """A simulated shadow wider than the field: the in-field detector misses it, the
    mapping's events replace it and the gap differences follow."""
    from sulcus_lab.compare.caustics import CausticEvents, with_simulated_events

    gaps, ws, _ = _protocol()
    m = _history(ws)
    s = _history(np.zeros_like(ws))  # no shadow in the simulated field
    res = compare_caustics(m, X, s, X, gaps)
    assert res.status == 1 and res.simulated_events[0].formation_step is None
    mapped = [CausticEvents(0, 16, 33, float(gaps[16]), float(gaps[33]))]
    out = with_simulated_events(res, mapped, "the mapping")
    assert out.status == 0 and "the mapping" in out.message
    assert out.formation_gap_diff_mm == [pytest.approx(gaps[15] - gaps[16])]
    assert out.vanishing_gap_diff_mm == [0.0]
    d = out.as_dict()
    assert d["simulated_events_source"] == "the mapping"
    assert d["simulated_events_in_field_detector"][0]["formation_step"] is None
    with pytest.raises(PipelineInputError, match="do not match the measured cycles"):
        with_simulated_events(res, [*mapped, mapped[0]], "x")
