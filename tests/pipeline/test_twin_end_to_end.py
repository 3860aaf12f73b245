"""End to end on digital twins (issue 7): ``process`` + the force fit recover the twin's
truth.

Randomized labs (``make_twin(randomize=True, quick=True)``: other cameras, codecs, bit
depths, channels, gammas, tilts, noise, force rates, dropped and garbled rows) are
written into ``tmp_path``, processed with
:func:`sulcus_lab.pipeline.process.process_folder` and compared against their
``truth.json``:

- per cycle the sulcus event: time within 1 s, and within 0.5 s where the force noise
  makes the jump a clear one (window-difference significance >= 10); gap within one
  step; no event where the truth has none;
- caustic formation and vanishing gaps within one step;
- high-speed nucleation frame within 2 frames;
- bead scar width at the centre within 10 %;
- ``fit_force`` of the processed compression branch with the truth's model curve:
  scale and offset within two standard errors (per twin, and as a coverage rate over
  20 force-only twins, where a correct error estimate holds ~94 % of the truths).

Every stage runs under :func:`guarded`: a stage that raises is recorded (and checked
by :func:`test_every_stage_completes`) and the others still run, so one failing
analysis does not hide the rest. An analysis bug found this way becomes a strict,
named ``xfail`` that says the bug, its file and line (the ones found so far are fixed:
caustic contrast and noise floor, local bead background and bead radius, high-speed
onset fit in ``analysis/caustic.py``, ``beads.py``, ``highspeed.py``).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from analysis.beads import detect_beads
from analysis.config import load_experiment
from analysis.errors import ExperimentError
from analysis.folder import inventory
from sulcus_lab.compare.forcefit import fit_force
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.hdf5 import read_h5
from sulcus_lab.measured.force import measured_force
from sulcus_lab.pipeline.process import prepare, process_folder
from sulcus_lab.pipeline.stage import Stage, StageOutput
from sulcus_lab.pipeline.stages import STAGES
from sulcus_lab.synth.beads import BeadImage, render_beads
from sulcus_lab.synth.twin import SynthParams, make_twin
from sulcus_lab.synth.video import CameraModel

#: Seeds of the randomized twins, fixed before any was run; together they cover FFV1
#: and MJPG, luminance and green channels, gamma 1.0 and 1.8, steps of 0.1 and
#: 0.2 mm, high-speed records at 25, 50 and 100 fps.
SEEDS = (3, 5, 2, 6)


def lab_id(seed: int) -> str:
    """Readable id of the lab ``make_twin(seed=seed, randomize=True, quick=True)``
    draws (it draws SynthParams.random first from default_rng(seed))."""
    p = SynthParams.random(np.random.default_rng(seed), quick=True)
    cam = p.camera
    rec = "png16" if cam.bit_depth == 16 else cam.codec.lower()
    return f"seed{seed}-{rec}-{cam.channel}-gamma{cam.gamma:g}-tilt{cam.tilt_deg:+.0f}"


def guarded(stage: Stage) -> Stage:
    """``stage`` with a raised input error turned into ``skipped = "FAILED: ..."``."""

    def run(ctx) -> StageOutput:
        try:
            return stage.run(ctx)
        except (ExperimentError, PipelineInputError) as exc:
            return StageOutput.skip(f"FAILED: {type(exc).__name__}: {exc}")

    return Stage(stage.name, run, stage.description)


def process(folder: Path):
    """process_folder with every stage guarded (same names replace the stages)."""
    stages = [guarded(s) for s in STAGES]
    said: list[str] = []
    res = process_folder(folder, progress=False, say=said.append, extra_stages=stages)
    return res, read_h5(res.out_dir / "results.h5")


@pytest.fixture(scope="module", params=SEEDS, ids=[lab_id(s) for s in SEEDS])
def twin(request, tmp_path_factory):
    seed = request.param
    folder = tmp_path_factory.mktemp(f"twin{seed}") / "exp"
    truth = make_twin(folder, seed=seed, randomize=True, quick=True)
    res, results = process(folder)
    return {
        "seed": seed,
        "folder": folder,
        "truth": truth,
        "summary": res.summary,
        "results": results,
    }


def _cycles(run: dict) -> list[tuple[dict, dict]]:
    got = {c["index"]: c for c in run["summary"]["cycles"]}
    want = run["truth"]["summary"]["cycles"]
    assert sorted(got) == [c["index"] for c in want]
    return [(w, got[w["index"]]) for w in want]


# ---------------------------------------------------------------- per twin
def test_every_stage_completes(twin):
    failed = {
        k: v for k, v in twin["summary"]["skipped"].items() if v.startswith("FAILED")
    }
    assert not failed


def test_sulcus_events_time_and_gap(twin):
    truth = twin["truth"]
    p = truth["params"]
    noise = truth["force_log"]["noise_N"]
    # standard error of a difference of two window means of the raw log
    se_jump = noise * np.sqrt(2 / (p["rate_hz"] * p["window_s"]))
    for want, got in _cycles(twin):
        w, g = want["sulcus_event"], got["sulcus_event"]
        assert (g is None) == (w is None), (want, got)
        if w is None:
            continue
        tol_s = 0.5 if abs(w["force_jump_N"]) >= 10 * se_jump else 1.0
        assert abs(g["time_s"] - w["time_s"]) <= tol_s, (tol_s, w, g)
        assert abs(g["gap_mm"] - w["gap_mm"]) <= p["step_mm"] + 1e-9, (w, g)
        assert np.sign(g["force_jump_N"]) == np.sign(w["force_jump_N"])


def test_caustic_formation_and_vanishing_within_one_step(twin):
    step = twin["truth"]["params"]["step_mm"]
    for want, got in _cycles(twin):
        w, g = want["caustic"], got["caustic"]
        assert (g is None) == (w is None), (want["index"], w, g)
        if w is None:
            continue
        for key in ("formation_gap_mm", "vanishing_gap_mm"):
            assert (g[key] is None) == (w[key] is None), (key, w, g)
            if w[key] is not None:
                assert abs(g[key] - w[key]) <= step + 1e-9, (key, w, g)


def test_highspeed_nucleation_within_two_frames(twin):
    want = twin["truth"]["highspeed"]["nucleation_frame"]
    got = twin["summary"]["highspeed"]["nucleation_frame"]
    assert got is not None
    assert abs(got - want) <= 2, f"nucleation frame {got}, truth {want}"


def test_bead_scar_width_at_the_centre_within_10_percent(twin):
    beads = twin["truth"]["beads"]
    z, w = np.asarray(beads["z_mm"]), np.asarray(beads["width_mm"])
    want = float(w[np.argmin(np.abs(z))])
    got = twin["summary"].get("beads", {}).get("center_width_mm")
    assert got is not None, twin["summary"]["skipped"].get("beads")
    err = got / want - 1
    assert abs(err) <= 0.10, f"scar width at z = 0 off by {100 * err:+.1f} %"


def _compression(results: dict) -> dict:
    """The processed compression branch (loading dwells before each cycle's event)."""
    gap, force, std = measured_force(results=results).compression_branch()
    return {"gap_mm": gap, "force_N": force, "std_N": std}


def _fit_z(results: dict, truth: dict) -> tuple[float, float, object]:
    fm = truth["force_model"]
    pts = _compression(results)
    r = fit_force(pts["gap_mm"], pts["force_N"], pts["std_N"], fm["gap_mm"], fm["f"])
    return (
        (r.scale - fm["scale_N"]) / r.scale_err,
        (r.offset_N - fm["offset_N"]) / r.offset_err_N,
        r,
    )


def test_force_fit_recovers_scale_and_offset_within_two_standard_errors(twin):
    z_scale, z_offset, r = _fit_z(twin["results"], twin["truth"])
    assert r.success, r.message
    assert abs(z_scale) <= 2, f"scale off by {z_scale:+.2f} standard errors"
    assert abs(z_offset) <= 2, f"offset off by {z_offset:+.2f} standard errors"


def test_fit_force_command_with_the_truths_model_curve(twin, tmp_path):
    # `sulcus-lab fit-force DIR --model curve.csv` (the measured force of
    # sulcus_lab.measured.force.measured_force, here the processed results.h5): the
    # same compression steps as the processed folder, and the truth within two
    # standard errors
    from sulcus_lab.cli.app import main

    fm = twin["truth"]["force_model"]
    curve = tmp_path / "curve.csv"
    curve.write_text(
        "gap_mm,force\n"
        + "".join(f"{g!r},{f!r}\n" for g, f in zip(fm["gap_mm"], fm["f"], strict=True))
    )
    out = tmp_path / "fit"
    argv = ["fit-force", str(twin["folder"]), "--model", str(curve)]
    assert main([*argv, "--out", str(out)]) == 0
    fit = json.loads((out / "force_fit.json").read_text())["force_fit"]
    pts = _compression(twin["results"])
    np.testing.assert_allclose(fit["gap_mm"], pts["gap_mm"], atol=1e-9)
    z_scale = (fit["scale"] - fm["scale_N"]) / fit["scale_err"]
    z_offset = (fit["offset_N"] - fm["offset_N"]) / fit["offset_err_N"]
    assert abs(z_scale) <= 2, f"scale off by {z_scale:+.2f} standard errors"
    assert abs(z_offset) <= 2, f"offset off by {z_offset:+.2f} standard errors"


# ---------------------------------------------------------------- other twins
def test_a_twin_that_never_reaches_the_fold_reports_no_event(tmp_path):
    # seed 3's lab (FFV1, luminance), stopped above the fold: the fold gap is
    # 12.9 mm + up to 0.2 mm per cycle (2 cycles), the plates stop at 13.4 mm
    base = SynthParams.random(np.random.default_rng(3), quick=True)
    p = dataclasses.replace(base, min_gap_mm=13.4, write_beads=False)
    truth = make_twin(tmp_path / "exp", params=p, seed=3)
    assert all(c["sulcus_event"] is None for c in truth["summary"]["cycles"])
    res, _ = process(tmp_path / "exp")
    cycles = res.summary["cycles"]
    assert len(cycles) == p.n_cycles
    assert [c["sulcus_event"] for c in cycles] == [None] * p.n_cycles
    assert [c["caustic"] for c in cycles] == [None] * p.n_cycles
    assert res.summary["skipped"]["highspeed"].startswith("no high-speed record")


def test_force_fit_coverage_over_force_only_twins(tmp_path):
    # The per-twin 2-sigma check above holds for a given seed with probability
    # ~0.94 (t with ~20 dof): the honest test of "within two standard errors" is the
    # coverage over many twins. 20 a-priori seeds, only the force log analysed (the
    # same steps, events and force-gap curve that process computes): >= 16 hits of
    # 20 fails with probability ~1 % when the errors are right.
    tiny = CameraModel(
        width_px=40,
        height_px=30,
        mm_per_px=0.3,
        axis_px=(20.0, 15.0),
        line_half_length_px=15.0,
    )
    hits = np.zeros(2, int)
    zs = []
    for seed in range(100, 120):
        p = SynthParams.random(np.random.default_rng(seed), quick=True)
        p = dataclasses.replace(
            p, camera=tiny, write_highspeed=False, write_beads=False, moving_frames=0
        )
        folder = tmp_path / f"s{seed}"
        truth = make_twin(folder, params=p, seed=seed)
        exp = load_experiment(folder)
        ctx = prepare(folder, exp, inventory(folder, exp), tmp_path, progress=False)
        curve, events = ctx.curve, ctx.events
        results = {
            "force": {
                "force_gap": {c: curve[c].to_numpy() for c in curve.columns},
                "events": {c: events[c].to_numpy() for c in ("cycle", "step")},
            }
        }
        z_scale, z_offset, _ = _fit_z(results, truth)
        zs.append((round(z_scale, 2), round(z_offset, 2)))
        hits += [abs(z_scale) <= 2, abs(z_offset) <= 2]
    assert np.all(hits >= 16), f"2-sigma hits of 20 (scale, offset): {hits}; z: {zs}"


def test_a_16_bit_png_folder_is_processed(tmp_path):
    p = SynthParams(
        dwell_s=10.0,
        first_rest_s=8.0,
        rate_hz=20.0,
        tau_s=1.0,
        n_cycles=1,
        write_beads=False,
        write_highspeed=False,
        camera=CameraModel(
            width_px=120,
            height_px=90,
            mm_per_px=0.15,
            axis_px=(60.0, 45.0),
            line_half_length_px=50.0,
            bit_depth=16,
            saturation_level=4095,
            codec="FFV1",
        ),
    )
    truth = make_twin(tmp_path / "exp", params=p, seed=1)
    assert (tmp_path / "exp" / "caustic").is_dir()
    res, _ = process(tmp_path / "exp")
    (want,) = truth["summary"]["cycles"]
    (got,) = res.summary["cycles"]
    for key in ("formation_gap_mm", "vanishing_gap_mm"):
        assert abs(got["caustic"][key] - want["caustic"][key]) <= p.step_mm + 1e-9


def test_bead_detection_finds_most_of_the_twins_beads():
    # The twin's default bead image (the bundled sample's scale: 0.025 mm/px, beads of
    # 2 px radius, 0.012 per px^2). Beads overlap at that density, so not all can be
    # told apart; half of them is a low bar (with its local background detect_beads
    # finds 69 %).
    img, truth = render_beads(BeadImage(), 26.0, np.random.default_rng(0))
    found = len(detect_beads(img.astype(float)))
    assert found >= 0.5 * truth["n_beads"], f"{found} of {truth['n_beads']} beads"
