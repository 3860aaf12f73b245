"""The digital twin: a valid folder per EXPERIMENT_FORMAT.md, reproducible per seed,
with a truth that agrees with what is written."""

from __future__ import annotations

import dataclasses
import gzip
import io
import json
import tomllib
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from sulcus_lab.compare.forcefit import fit_force
from sulcus_lab.measured.force import measured_force, measured_loading_curve
from sulcus_lab.synth.sim import default_sim
from sulcus_lab.synth.twin import SynthParams, make_twin
from sulcus_lab.synth.video import CameraModel

# keys of EXPERIMENT_FORMAT.md v1: required (True) or optional (False)
FORMAT_KEYS = {
    None: {"name": True, "clock": True},
    "sample": {
        "length_mm": True,
        "width_mm": True,
        "thickness_mm": True,
        "material": False,
        "refractive_index": True,
        "shear_modulus_kPa": False,
    },
    "protocol": {"step_mm": True, "dwell_s": True},
    "force": {"file": True, "window_s": False},
    "laser": {"profile_file": True, "wavelength_nm": False, "center_mm": False},
    "camera": {
        "file": True,
        "frames_file": False,
        "fps": False,
        "start_time_s": False,
        "channel": False,
        "gamma": False,
        "saturation_level": False,
        "mm_per_px": True,
        "raster_line_px": True,
        "axis_px": True,
        "screen_distance_mm": True,
    },
    "highspeed": {
        "file": True,
        "fps": True,
        "start_time_s": True,
        "mm_per_px": True,
        "channel": False,
    },
    "beads": {"file": True, "mm_per_px": True, "scar_direction": False},
}


def _read_frames(path: Path) -> list[np.ndarray]:
    if path.is_dir():
        return [
            cv2.imread(str(p), cv2.IMREAD_UNCHANGED) for p in sorted(path.glob("*.png"))
        ]
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, fr = cap.read()
        if not ok:
            break
        out.append(fr)
    cap.release()
    return out


def _force_table(exp: Path, meta: dict) -> pd.DataFrame:
    raw = (exp / meta["force"]["file"]).read_bytes()
    if meta["force"]["file"].endswith(".gz"):
        raw = gzip.decompress(raw)
    df = pd.read_csv(io.BytesIO(raw), dtype=str)
    assert list(df.columns) == ["time_s", "force_N", "gap_mm"]
    return df.apply(pd.to_numeric, errors="coerce")


def validate_folder(exp: Path) -> dict:
    """Check every rule of the format the twin can break; return the parsed toml."""
    meta = tomllib.loads((exp / "experiment.toml").read_text())
    assert meta["clock"] == "s"
    for section, keys in FORMAT_KEYS.items():
        table = meta if section is None else meta.get(section)
        if table is None:
            continue
        present = {k for k, v in table.items() if not isinstance(v, dict)}
        unknown = present - set(keys)
        assert not unknown, f"unknown keys in [{section}]: {unknown}"
        missing = {k for k, req in keys.items() if req} - present
        assert not missing, f"missing keys in [{section}]: {missing}"
    assert set(meta) - {"name", "clock"} <= set(FORMAT_KEYS) - {None}
    for key in ("length_mm", "width_mm", "thickness_mm"):
        assert meta["sample"][key] > 0
    # force log
    df = _force_table(exp, meta)
    good = df.dropna()
    assert np.all(np.diff(good["time_s"].to_numpy()) > 0)
    # caustic record and frame table
    frames = _read_frames(exp / meta["camera"]["file"])
    table = pd.read_csv(exp / meta["camera"]["frames_file"])
    assert list(table.columns) == ["frame", "time_s"]
    np.testing.assert_array_equal(table["frame"], np.arange(len(table)))
    assert len(frames) >= len(table)
    h, w = frames[0].shape[:2]
    for u, v in meta["camera"]["raster_line_px"]:
        assert 0 <= u <= w - 1 and 0 <= v <= h - 1
    sat = meta["camera"].get("saturation_level")
    if sat is not None:
        assert max(int(f.max()) for f in frames) <= sat
    prof = pd.read_csv(exp / meta["laser"]["profile_file"])
    assert list(prof.columns) == ["x_mm", "intensity"]
    assert np.all(prof["intensity"] > 0)
    if "highspeed" in meta:
        assert len(_read_frames(exp / meta["highspeed"]["file"])) > 0
    if "beads" in meta:
        assert (
            cv2.imread(str(exp / meta["beads"]["file"]), cv2.IMREAD_UNCHANGED)
            is not None
        )
    return meta


def tiny_params(**changes) -> SynthParams:
    """A small, fast lab: short dwells, 20 Hz, small cameras."""
    p = SynthParams(
        dwell_s=10.0,
        first_rest_s=8.0,
        rate_hz=20.0,
        tau_s=1.0,
        camera=CameraModel(
            width_px=120,
            height_px=90,
            mm_per_px=0.3,
            axis_px=(60.0, 45.0),
            line_half_length_px=50.0,
        ),
        highspeed=CameraModel(
            width_px=80,
            height_px=90,
            mm_per_px=0.4,
            axis_px=(40.0, 45.0),
            line_half_length_px=35.0,
        ),
    )
    beads = dataclasses.replace(p.beads, width_px=160, height_px=1100)
    return dataclasses.replace(p, beads=beads, **changes)


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    out = tmp_path_factory.mktemp("twin") / "exp"
    truth = make_twin(out, params=tiny_params(), seed=7)
    return out, truth


def test_folder_is_valid_and_truth_sits_beside_it(twin):
    exp, truth = twin
    meta = validate_folder(exp)
    on_disk = json.loads(exp.with_name("exp.truth.json").read_text())
    assert on_disk["format"] == "sample-truth/1"
    assert set(on_disk) >= {
        "case",
        "summary",
        "format",
        "force_model",
        "caustic_frames",
        "highspeed",
        "beads",
        "note",
    }
    assert meta["force"]["file"] == "force.csv.gz"
    assert len(on_disk["caustic_frames"]) == len(
        pd.read_csv(exp / "caustic_frames.csv")
    )


@pytest.mark.parametrize(
    "camera",
    [
        pytest.param(
            dict(bit_depth=16, saturation_level=4095, codec="FFV1", tilt_deg=6.0),
            id="png16-tilted",
        ),
        pytest.param(dict(codec="FFV1", channel="green", gamma=2.2), id="ffv1-green"),
    ],
)
def test_other_cameras_write_valid_folders(tmp_path, camera):
    p = tiny_params(write_beads=False, write_highspeed=False, n_cycles=1)
    p = dataclasses.replace(p, camera=dataclasses.replace(p.camera, **camera))
    make_twin(tmp_path / "exp", params=p, seed=1)
    meta = validate_folder(tmp_path / "exp")
    frames = _read_frames(tmp_path / "exp" / meta["camera"]["file"])
    want = np.uint16 if camera.get("bit_depth") == 16 else np.uint8
    assert frames[0].dtype == want


def test_randomized_labs_differ_and_are_valid(tmp_path):
    a = make_twin(tmp_path / "a", seed=11, randomize=True, quick=True)
    validate_folder(tmp_path / "a")
    b = SynthParams.random(np.random.default_rng(12), quick=True)
    assert a["params"]["camera"] != json.loads(
        json.dumps(dataclasses.asdict(b)["camera"], default=str)
    )


def test_same_seed_same_folder_other_seed_other_folder(tmp_path):
    p = tiny_params(write_beads=False, n_cycles=1)
    t1 = make_twin(tmp_path / "one", params=p, seed=3)
    t2 = make_twin(tmp_path / "two", params=p, seed=3)
    t3 = make_twin(tmp_path / "three", params=p, seed=4)
    for name in ("force.csv.gz", "caustic_frames.csv", "laser_profile.csv"):
        assert (tmp_path / "one" / name).read_bytes() == (
            tmp_path / "two" / name
        ).read_bytes(), name
    assert json.dumps(t1) == json.dumps(t2).replace('"two"', '"one"')
    assert (tmp_path / "one" / "force.csv.gz").read_bytes() != (
        tmp_path / "three" / "force.csv.gz"
    ).read_bytes()
    assert t1["summary"] != t3["summary"]


def test_truth_frames_agree_with_events_and_gaps(twin):
    _, truth = twin
    frames = truth["caustic_frames"]
    dwells = truth["dwells"]
    assert [f["gap_mm"] for f in frames] == [d["gap_mm"] for d in dwells]
    for f, d in zip(frames, dwells, strict=True):
        assert d["t_start_s"] < f["time_s"] < d["t_end_s"]
    sim = default_sim()
    for c in truth["summary"]["cycles"]:
        ev, ca = c["sulcus_event"], c["caustic"]
        fr = [f for f in frames if f["cycle"] == c["index"]]
        shadow = [f["gap_mm"] for f in fr if f["shadow"]]
        # the shadow is seen from the formation frame on, until the vanishing frame
        first = next(i for i, f in enumerate(fr) if f["shadow"])
        last = max(i for i, f in enumerate(fr) if f["shadow"])
        assert all(f["shadow"] for f in fr[first : last + 1])
        assert ca["formation_gap_mm"] == fr[first]["gap_mm"] == ev["gap_mm"]
        assert ca["vanishing_gap_mm"] == fr[last + 1]["gap_mm"]
        # formation is the first loading step below the cycle's fold gap; vanishing
        # the first unloading step above the vanishing gap
        fold_c = sim.fold_gap_mm + c["index"] * 0.15
        loading = [
            d["gap_mm"] for d in dwells if d["cycle"] == c["index"] and d["loading"]
        ]
        assert ev["gap_mm"] == max(g for g in loading if g < fold_c)
        assert ca["vanishing_gap_mm"] > sim.vanishing_gap_mm > max(shadow[-3:])
        assert ev["force_jump_N"] < 0


def test_force_log_matches_the_equilibrium_model(twin):
    exp, truth = twin
    meta = tomllib.loads((exp / "experiment.toml").read_text())
    df = _force_table(exp, meta).dropna()
    fm = truth["force_model"]
    sigma = truth["force_log"]["noise_N"]
    t, f = df["time_s"].to_numpy(), df["force_N"].to_numpy()
    events = {
        c["sulcus_event"]["gap_mm"]: c["index"] for c in truth["summary"]["cycles"]
    }
    for d in truth["dwells"]:
        if not d["loading"]:
            continue
        m = (t >= d["t_end_s"] - 1.0) & (t <= d["t_end_s"])
        smooth = fm["scale_N"] * np.interp(d["gap_mm"], fm["gap_mm"], fm["f"])
        sulcus = fm["scale_N"] * np.interp(d["gap_mm"], fm["gap_mm"], fm["f_sulcus"])
        mean = f[m].mean()
        tol = 5 * sigma / np.sqrt(m.sum()) + 5e-5  # 5e-5 N: the 0.1 mN rounding
        expected = [smooth + fm["offset_N"], sulcus + fm["offset_N"]]
        assert min(abs(mean - e) for e in expected) < tol, (d, mean, expected)
    # the written jump agrees with the noisy log within its noise
    for c in truth["summary"]["cycles"]:
        ev = c["sulcus_event"]
        w = meta["force"]["window_s"]
        after = (t > ev["time_s"]) & (t <= ev["time_s"] + w)
        before = (t >= ev["time_s"] - w) & (t < ev["time_s"])
        jump = f[after].mean() - f[before].mean()
        np.testing.assert_allclose(
            jump, ev["force_jump_N"], atol=6 * sigma / np.sqrt(after.sum())
        )
    assert events  # one event per cycle


def test_measured_loading_curve_is_the_pre_sulcus_loading_steps(twin):
    exp, truth = twin
    gap, force, std = measured_loading_curve(exp)
    expected = []
    for c in truth["summary"]["cycles"]:
        ev_gap = c["sulcus_event"]["gap_mm"]
        for d in truth["dwells"]:
            if d["cycle"] == c["index"] and d["loading"]:
                if d["gap_mm"] <= ev_gap + 1e-9:
                    break
                expected.append(d["gap_mm"])
    np.testing.assert_allclose(gap, expected)
    events = measured_force(exp).events
    np.testing.assert_allclose(
        events["gap_mm"].to_numpy(),
        [c["sulcus_event"]["gap_mm"] for c in truth["summary"]["cycles"]],
    )


def test_force_fit_recovers_scale_and_offset_over_seeds(tmp_path):
    # 10 a-priori seeds; with correct errors each 2-sigma interval holds the truth
    # with probability P(|t_dof| < 2) ~ 0.94, so >= 8 of 10 fail to hold only ~2 %.
    p = tiny_params(write_beads=False, write_highspeed=False, n_cycles=1)
    p = dataclasses.replace(
        p,
        camera=dataclasses.replace(
            p.camera,
            width_px=40,
            height_px=30,
            axis_px=(20.0, 15.0),
            line_half_length_px=15.0,
        ),
    )
    hits = np.zeros(2, int)
    for seed in range(10):
        truth = make_twin(tmp_path / f"s{seed}", params=p, seed=seed)
        fm = truth["force_model"]
        gap, force, std = measured_loading_curve(tmp_path / f"s{seed}")
        r = fit_force(gap, force, std, fm["gap_mm"], fm["f"])
        hits += [
            abs(r.scale - fm["scale_N"]) < 2 * r.scale_err,
            abs(r.offset_N - fm["offset_N"]) < 2 * r.offset_err_N,
        ]
    assert np.all(hits >= 8), f"2-sigma hits of 10 (scale, offset): {hits}"


def test_highspeed_shows_the_almond_from_the_nucleation_frame(twin):
    exp, truth = twin
    hs = truth["highspeed"]
    frames = [f[:, :, 0].astype(float) for f in _read_frames(exp / "highspeed.avi")]
    # mean of the central column band (x ~ 0), where the almond opens
    w = frames[0].shape[1]
    centre = [fr[:, w // 2 - 1 : w // 2 + 2].mean() for fr in frames]
    ref = np.mean(centre[: hs["nucleation_frame"]])
    dip = ref - np.array(centre)
    k_span = hs["span_frame"]
    assert np.all(dip[: hs["nucleation_frame"]] < 0.5 * dip[k_span])
    assert np.all(np.diff(dip[hs["nucleation_frame"] : k_span + 1]) > -1.0)
    assert dip[k_span] > 10
    assert hs["almond_length_mm"][k_span] == pytest.approx(0.9 * 26.0)


def test_bead_scar_width_matches_the_truth(twin):
    exp, truth = twin
    b = truth["beads"]
    img = cv2.imread(str(exp / "beads.png"), cv2.IMREAD_GRAYSCALE).astype(float)
    mpp, r_px = b["mm_per_px"], 2.0
    zs, ws = np.array(b["z_mm"]), np.array(b["width_mm"])
    u0 = int(round(b["u_centre_px"]))
    errors = []
    for z_mm in np.arange(-10.0, 10.01, 1.0):
        v = int(round(b["v_centre_px"] + z_mm / mpp))
        rows = slice(v - 20, v + 20)
        # bead-free columns: no bright pixel in the block of rows (threshold halfway
        # between background and a bead's peak)
        dark = img[rows].max(axis=0) < 120
        if not dark[u0]:
            errors.append(np.inf)
            continue
        left = u0 - np.argmin(dark[u0::-1])
        right = u0 + np.argmin(dark[u0:])
        # the truth is the band between bead centres: the bare band is one bead
        # diameter narrower
        measured = (right - left - 1) * mpp + 2 * r_px * mpp
        zz = np.linspace(z_mm - 20 * mpp, z_mm + 20 * mpp, 41)
        errors.append(measured - np.interp(zz, zs, ws).mean())
    errors = np.abs(np.array(errors)) / mpp
    # bead edges are blurred spots: a few pixels per block, ~2 px typically
    assert np.median(errors) <= 2.5, f"median error {np.median(errors):.2f} px"
    assert errors.max() <= 2 * r_px + 3, f"errors (px): {np.round(errors, 1)}"


def test_synth_command_from_a_branches_file(tmp_path):
    from toy_branches import write_toy_branches

    from sulcus_lab.cli.app import main

    g = np.round(np.arange(11.0, 17.0 + 1e-9, 0.05), 6)
    f = 0.0129781 - 0.00192187 * (g - 14) + 0.00015317 * (g - 14) ** 2
    gq = g[g < 15.1]
    write_toy_branches(
        tmp_path / "branches.h5",
        g,
        f,
        (g < 12.9).astype(int),
        gq,
        np.interp(gq, g, f) - 1.7e-4 * (15.1 - gq),
    )
    out = tmp_path / "twin"
    argv = ["synth", "--sim", str(tmp_path / "branches.h5"), "--out", str(out)]
    assert main([*argv, "--quick", "--seed", "2", "--cycles", "1"]) == 0
    validate_folder(out)
    truth = json.loads((tmp_path / "twin.truth.json").read_text())
    fm = truth["force_model"]
    np.testing.assert_allclose(fm["fold_gap_mm"], 12.9, rtol=1e-12)
    np.testing.assert_allclose(fm["vanishing_gap_mm"], 15.05, rtol=1e-12)
    ev = truth["summary"]["cycles"][0]
    assert ev["sulcus_event"]["gap_mm"] == pytest.approx(12.8)
    assert ev["caustic"]["vanishing_gap_mm"] == pytest.approx(15.2)
    assert main(["synth", "--sim", str(tmp_path / "nope.h5"), "--out", str(out)]) == 2


def test_traced_rasters_are_rendered_when_given(tmp_path):
    from sulcus_lab.compare.caustics import shadow_events
    from sulcus_lab.synth.sim import SimCurves

    base = default_sim()
    x = np.linspace(-6, 6, 241)
    smooth = np.exp(-0.5 * (x / 1.0) ** 2)
    # a traced sulcus raster: a box shadow of half-width 1 mm with edge peaks
    sulcus = np.where(np.abs(x) < 1.0, 0.02, smooth) + 1.5 * np.exp(
        -0.5 * ((np.abs(x) - 1.2) / 0.15) ** 2
    )
    rasters = {
        "x_mm": x,
        "gap_mm": np.array([14.0, 14.0]),
        "branch": np.array(["smooth", "sulcus"]),
        "irradiance": np.vstack([smooth, sulcus]),
    }
    sim = SimCurves(
        base.gap_mm,
        base.f,
        base.f_sulcus,
        base.fold_gap_mm,
        base.vanishing_gap_mm,
        rasters=rasters,
    )
    cam = CameraModel(
        width_px=160,
        height_px=100,
        mm_per_px=0.1,
        axis_px=(80.0, 50.0),
        line_half_length_px=70.0,
    )
    p = tiny_params(camera=cam, n_cycles=1, write_beads=False, write_highspeed=False)
    truth = make_twin(tmp_path / "exp", sim=sim, params=p, seed=5)
    rows = [
        fr[48:53, 10:151, 1].astype(float).mean(axis=0)
        for fr in _read_frames(tmp_path / "exp" / "caustic.avi")
    ]
    xs = (np.arange(10, 151) - 80) * 0.1
    gaps = [f["gap_mm"] for f in truth["caustic_frames"]]
    flags, _ = shadow_events(xs, np.array(rows), gaps)
    np.testing.assert_array_equal(flags, [f["shadow"] for f in truth["caustic_frames"]])
    # the smooth frames are the traced Gaussian: its width, not the analytic model's
    k = 0
    prof = rows[k] - np.percentile(rows[k], 5)
    width = np.sum(prof > 0.5 * prof.max()) * 0.1
    np.testing.assert_allclose(width, 2.355 * 1.0, atol=0.25)


def test_frames_during_moves_are_flagged_and_leave_the_summary_alone(tmp_path):
    p = tiny_params(n_cycles=1, write_beads=False, write_highspeed=False)
    plain = make_twin(tmp_path / "plain", params=p, seed=9)
    extra = make_twin(
        tmp_path / "extra", params=dataclasses.replace(p, moving_frames=6), seed=9
    )
    validate_folder(tmp_path / "extra")
    frames = extra["caustic_frames"]
    assert len(frames) == len(plain["caustic_frames"]) + 6
    times = [f["time_s"] for f in frames]
    assert times == sorted(times)
    dwell_gaps = {d["gap_mm"] for d in extra["dwells"]}
    for f in frames:
        inside = [
            d for d in extra["dwells"] if d["t_start_s"] <= f["time_s"] <= d["t_end_s"]
        ]
        assert bool(inside) != f["moving"]
        if f["moving"]:
            assert f["gap_mm"] not in dwell_gaps
    assert extra["summary"] == plain["summary"]


def test_synth_command_writes_many_twins_in_parallel(tmp_path):
    from sulcus_lab.cli.app import main

    argv = ["synth", "--out", str(tmp_path / "many"), "--quick", "--cycles", "1"]
    assert main([*argv, "--count", "2", "--jobs", "2", "--seed", "40"]) == 0
    seeds = []
    for i in range(2):
        validate_folder(tmp_path / "many" / f"twin_{i:03d}")
        seeds.append(
            json.loads((tmp_path / "many" / f"twin_{i:03d}.truth.json").read_text())[
                "seed"
            ]
        )
    assert seeds == [40, 41]


def test_a_protocol_that_stops_before_the_fold_has_no_event(tmp_path):
    p = tiny_params(min_gap_mm=13.4, n_cycles=2, write_beads=False)
    truth = make_twin(tmp_path / "exp", params=p, seed=8)
    meta = validate_folder(tmp_path / "exp")
    assert "highspeed" not in meta and truth["highspeed"] is None
    assert [c["sulcus_event"] for c in truth["summary"]["cycles"]] == [None, None]
    assert [c["caustic"] for c in truth["summary"]["cycles"]] == [None, None]
    assert not any(f["shadow"] for f in truth["caustic_frames"])
    gap, _, _ = measured_loading_curve(tmp_path / "exp")
    loading = [d["gap_mm"] for d in truth["dwells"] if d["loading"]]
    np.testing.assert_allclose(gap, loading)


def test_refuses_a_protocol_that_never_unloads_past_the_vanishing_gap(tmp_path):
    from sulcus_lab.errors import PipelineInputError

    with pytest.raises(PipelineInputError, match="start_gap_mm"):
        make_twin(tmp_path / "exp", params=tiny_params(start_gap_mm=15.0), seed=0)
    assert not (tmp_path / "exp").exists()


def test_a_json_force_model_reads_back_as_the_curves_it_was_written_from(tmp_path):
    """sim_from_json on a truth-style force_model: the same grid and curves, the
    stored gaps, or (without vanishing_gap_mm) the first grid gap where f_sulcus
    has rejoined f; a missing key or fold is one line naming the file."""
    from sulcus_lab.errors import PipelineInputError
    from sulcus_lab.synth.sim import sim_from_json

    sim = default_sim()
    fs = np.where(sim.gap_mm < sim.vanishing_gap_mm, sim.f_sulcus, sim.f)
    fm = {"gap_mm": sim.gap_mm.tolist(), "f": sim.f.tolist(), "f_sulcus": fs.tolist()}
    path = tmp_path / "t.json"
    gaps = {"fold_gap_mm": 12.9, "vanishing_gap_mm": 15.1}
    path.write_text(json.dumps({"force_model": {**fm, **gaps}}))
    got = sim_from_json(path)
    np.testing.assert_array_equal(got.gap_mm, sim.gap_mm)
    np.testing.assert_array_equal(got.f_sulcus, fs)
    assert (got.fold_gap_mm, got.vanishing_gap_mm) == (12.9, 15.1)
    assert sim_from_json(path, fold=12.5, vanish=15.0).fold_gap_mm == 12.5

    path.write_text(json.dumps({"force_model": {**fm, "fold_gap_mm": 12.9}}))
    # default_sim's f_sulcus meets f at 15.1 mm, a gap of its grid
    assert sim_from_json(path).vanishing_gap_mm == 15.1

    path.write_text(json.dumps(fm))  # no fold anywhere
    with pytest.raises(PipelineInputError, match="fold_gap_mm"):
        sim_from_json(path)
    path.write_text(json.dumps({"gap_mm": [1.0, 2.0], "f": [0.0, 1.0]}))
    with pytest.raises(PipelineInputError, match="'f_sulcus'"):
        sim_from_json(path)
