"""``process DIR`` with the camera stages of ``sulcus_lab.pipeline.stages``: the
bundled sample against its truth file (``tests/data/``) and its own invariants, the
stored results against each other, a folder without the optional records, a cycle whose
record shows no shadow, and the CLI's answer to a truncated record and a raster line
off the frame."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import cv2
import h5py
import numpy as np
import pandas as pd
import pytest
from synthetic_video import write_pngs, write_video

from analysis.errors import ExperimentError
from sulcus_lab.cli.app import main
from sulcus_lab.io.provenance import file_sha256
from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.pipeline.stage import Stage, StageOutput
from sulcus_lab.pipeline.stages import beads as beads_stages
from sulcus_lab.pipeline.stages import caustic as caustic_stages

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a"
TRUTH = ROOT / "tests" / "data" / "sample-a.truth.json"  # copy of the lab's truth
STEP_MM = 0.2  # protocol.step_mm of sample-a
# sample-a's [camera]: raster line [[20, 120], [300, 120]], axis [160, 120], 0.15 mm/px
X_MM = (np.arange(281) - 140) * 0.15


def truth() -> dict:
    """The truth file of sample-a (shipped with the tests)."""
    return json.loads(TRUTH.read_text())


def copy_sample(dest: Path) -> Path:
    folder = dest / "sample-a"
    shutil.copytree(SAMPLE, folder)
    return folder


def decode(path: Path) -> list[np.ndarray]:
    """Every frame of a video as OpenCV decodes it (independent of analysis.video)."""
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    return frames


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    """sample-a processed once; the Context is kept for stage-level tests."""
    folder = copy_sample(tmp_path_factory.mktemp("video"))
    said: list[str] = []
    kept = []

    def keep(ctx):
        kept.append(ctx)
        return StageOutput()

    result = process_folder(
        folder, progress=False, say=said.append, extra_stages=[Stage("keep", keep)]
    )
    return folder, result, said, kept[0]


# -------------------------------------------------------------- sample-a end to end
def test_sample_a_caustic_gaps_within_one_step(sample_run):
    _, result, _, _ = sample_run
    cycles = result.summary["cycles"]
    want = truth()["summary"]["cycles"]
    assert [c["index"] for c in cycles] == [c["index"] for c in want]
    for got, exp in zip(cycles, want, strict=True):
        g, e = got["caustic"], exp["caustic"]
        for key in ("formation_gap_mm", "vanishing_gap_mm"):
            assert abs(g[key] - e[key]) <= STEP_MM + 1e-9, (got["index"], key, g)


def test_sample_a_caustic_agrees_with_the_force_log(sample_run):
    """The sample's own invariants: the shadow forms within one step of the force
    log's sulcification jump (an independent record), and vanishes later, on
    unloading, at a larger gap."""
    _, result, _, _ = sample_run
    cycles = result.summary["cycles"]
    assert len(cycles) == 2
    for c in cycles:
        g = c["caustic"]
        assert abs(g["formation_gap_mm"] - c["sulcus_event"]["gap_mm"]) <= (
            STEP_MM + 1e-9
        ), c
        assert g["vanishing_gap_mm"] > g["formation_gap_mm"], c
        assert g["vanishing_step"] > g["formation_step"], c


def test_sample_a_per_frame_shadow_matches_the_truth_flags(sample_run):
    t = truth()
    folder, _, _, _ = sample_run
    with h5py.File(folder / "processed" / "results.h5") as fh:
        shows = fh["caustic/frames/shows_shadow"][()]
        gap = fh["caustic/frames/gap_mm"][()]
    want = pd.DataFrame(t["caustic_frames"])
    wrong = np.flatnonzero(shows != want["shadow"].to_numpy())
    assert wrong.size == 0, f"frames with the wrong shadow decision: {wrong.tolist()}"
    np.testing.assert_allclose(gap, want["gap_mm"].to_numpy(), atol=1e-9)


def test_sample_a_nucleation_and_scar_width(sample_run):
    _, result, _, _ = sample_run
    hs, beads = result.summary["highspeed"], result.summary["beads"]
    assert hs["status"] == 0 and hs["growth_speed_mm_s"] > 0
    # the sulcus nucleates in the high-speed record within a second of the force
    # log's first jump (the same event, two instruments)
    first = result.summary["cycles"][0]["sulcus_event"]["time_s"]
    assert abs(hs["nucleation_time_s"] - first) < 1.0, hs
    t = truth()
    assert abs(hs["nucleation_frame"] - t["highspeed"]["nucleation_frame"]) <= 2, hs
    z, w = np.asarray(t["beads"]["z_mm"]), np.asarray(t["beads"]["width_mm"])
    centre = float(w[np.argmin(np.abs(z))])
    err = beads["center_width_mm"] / centre - 1
    assert abs(err) <= 0.10, f"scar width at z = 0 off by {100 * err:+.1f} %"
    assert beads["max_width_mm"] == pytest.approx(t["beads"]["max_width_mm"], rel=0.1)


def test_sample_a_results_consistent_and_with_units(sample_run):
    folder, result, said, _ = sample_run
    out = folder / "processed"
    frames_csv = pd.read_csv(folder / "caustic_frames.csv")
    with h5py.File(out / "results.h5") as fh:
        no_units = []
        fh.visititems(
            lambda n, o: (
                no_units.append(n)
                if isinstance(o, h5py.Dataset) and "units" not in o.attrs
                else None
            )
        )
        assert not no_units
        c = fh["caustic"]
        x, prof = c["raster/x_mm"][()], c["raster/profiles"][()]
        np.testing.assert_allclose(x, X_MM, atol=1e-12)
        assert prof.shape == (len(frames_csv), x.size)
        assert c["raster/x_mm"].attrs["units"] == "mm"
        np.testing.assert_allclose(c["raster/time_s"][()], frames_csv["time_s"])
        # Each history row is the mean of the profiles of its step's frames.
        step_of = c["frames/step"][()]
        image, row_steps = c["history/image"][()], c["history/step"][()]
        assert image.shape == (len(fh["force/steps/step"]), x.size)
        for row, s in zip(image, row_steps, strict=True):
            sel = step_of == s
            if sel.any():
                np.testing.assert_allclose(row, prof[sel].mean(axis=0), rtol=1e-12)
            else:
                assert np.isnan(row).all()
        # Each frame's gap is its step's gap in the force analysis.
        steps = pd.DataFrame(
            {k: fh[f"force/steps/{k}"][()] for k in ("step", "gap_mm")}
        ).set_index("step")
        inside = step_of >= 0
        np.testing.assert_allclose(
            c["frames/gap_mm"][()][inside],
            steps.loc[step_of[inside], "gap_mm"].to_numpy(),
        )
        ev = c["events"]
        assert ev["formation_gap_mm"].attrs["units"] == "mm"
        np.testing.assert_allclose(
            ev["formation_gap_mm"][()],
            [cy["caustic"]["formation_gap_mm"] for cy in result.summary["cycles"]],
        )
        h = fh["highspeed"]
        area = h["frames/area_mm2"][()]
        assert h["frames/area_mm2"].attrs["units"] == "mm^2"
        k0 = int(h["nucleation_frame"][()])
        assert k0 == result.summary["highspeed"]["nucleation_frame"]
        assert area[k0] > 0 and area[k0 + 1] > 0
        assert len(h["outlines"]) == int((area > 0).sum())
        width = fh["beads/profile/width_mm"][()]
        assert fh["beads/profile/width_mm"].attrs["units"] == "mm"
        np.testing.assert_allclose(
            np.nanmax(width), result.summary["beads"]["max_width_mm"]
        )
        prov = json.loads(fh.attrs["provenance"])
    for name in ("caustic.avi", "caustic_frames.csv", "highspeed.avi", "beads.png"):
        assert prov["inputs"][str(folder / name)] == file_sha256(folder / name)
    assert prov["parameters"]["caustic"]["n_lines"] == caustic_stages.RASTER_LINES
    for name in ("raster_history.png", "shadow_outlines.png", "beads_scar.png"):
        assert (out / name).stat().st_size > 0
        assert name in result.summary["figures"]
    assert result.summary["skipped"] == {}
    assert not [m for m in said if ": skipped: " in m]
    assert [m.split(":")[0] for m in said if m.startswith(("caustic", "highs"))] == [
        "caustic",
        "highspeed",
    ]


# ------------------------------------------------------------ stage-level variations
def test_cycle_without_shadow_has_caustic_null(sample_run, tmp_path, caplog):
    """The record with every cycle-1 frame replaced by the unloaded frame 0."""
    folder, _, _, ctx = sample_run
    with h5py.File(folder / "processed" / "results.h5") as fh:
        cycle_of = fh["caustic/frames/cycle"][()]
    frames = decode(folder / "caustic.avi")
    assert len(frames) == cycle_of.size
    dark = [frames[0] if c == 1 else f for f, c in zip(frames, cycle_of, strict=True)]
    record = write_pngs(tmp_path / "caustic", dark)
    exp = ctx.experiment
    ctx2 = replace(
        ctx,
        experiment=replace(exp, camera=replace(exp.camera, file="caustic")),
        inventory=replace(ctx.inventory, caustic=record),
        out_dir=tmp_path,
    )
    with caplog.at_level("WARNING", logger="sulcus_lab"):
        out = caustic_stages.caustic_stage(ctx2)
    assert out.cycles[1] == {"caustic": None}
    assert out.cycles[0]["caustic"]["formation_gap_mm"] == pytest.approx(
        ctx.outputs["caustic"].cycles[0]["caustic"]["formation_gap_mm"]
    )
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warned) == 1
    assert warned[0].startswith("caustic: cycle 1: the force log shows a sulcus ")
    assert warned[0].endswith(" but the caustic record does not")


def test_caustic_needs_the_force_log(sample_run, tmp_path):
    _, _, _, ctx = sample_run
    out = caustic_stages.caustic_stage(
        replace(ctx, step_detection=None, out_dir=tmp_path)
    )
    assert out.skipped.startswith("the caustic record needs the plate steps")
    assert "no force log (force.csv.gz)" in out.skipped


def test_more_frames_than_listed_are_ignored_with_a_note(sample_run, tmp_path):
    folder, _, _, ctx = sample_run
    listed = pd.read_csv(folder / "caustic_frames.csv").iloc[:40]
    short = tmp_path / "frames.csv"
    listed.to_csv(short, index=False)
    exp = ctx.experiment
    ctx2 = replace(
        ctx,
        root=tmp_path,
        experiment=replace(exp, camera=replace(exp.camera, frames_file="frames.csv")),
        out_dir=tmp_path,
    )
    shutil.copy(folder / "caustic.avi", tmp_path / "caustic.avi")
    out = caustic_stages.caustic_stage(
        replace(
            ctx2, inventory=replace(ctx.inventory, caustic=tmp_path / "caustic.avi")
        )
    )
    assert (
        f"caustic: {tmp_path / 'caustic.avi'} decodes to 73 frames but frames.csv "
        "lists 40; the last 33 frame(s) are ignored" in out.warnings
    )
    assert out.h5["raster"]["profiles"].value.shape == (40, X_MM.size)


def test_bead_image_without_beads_names_the_file(sample_run, tmp_path):
    _, _, _, ctx = sample_run
    blank = tmp_path / "beads.png"
    cv2.imwrite(str(blank), np.full((100, 100), 20, np.uint8))
    with pytest.raises(ExperimentError, match=r"beads\.png: only 0 beads detected"):
        beads_stages.beads_stage(
            replace(
                ctx, inventory=replace(ctx.inventory, beads=blank), out_dir=tmp_path
            )
        )


# ------------------------------------------------------------- whole folders, CLI
def test_folder_without_highspeed_and_beads(tmp_path):
    folder = copy_sample(tmp_path)
    (folder / "highspeed.avi").unlink()
    (folder / "beads.png").unlink()
    toml = (folder / "experiment.toml").read_text()
    # No [highspeed] or [beads] section (a named but absent file is an error);
    # they are the last two sections of sample-a's file.
    assert toml.index("[highspeed]") < toml.index("[beads]")
    (folder / "experiment.toml").write_text(toml.split("[highspeed]")[0])
    said: list[str] = []
    res = process_folder(folder, progress=False, say=said.append)
    skipped = [m for m in said if ": skipped: " in m]
    assert skipped == [
        "highspeed: skipped: no high-speed record (highspeed.avi or highspeed.mp4)"
        f" in {folder}",
        f"beads: skipped: no beads image (beads.png) in {folder}",
    ]
    assert set(res.summary["skipped"]) == {"highspeed", "beads"}
    assert "highspeed" not in res.summary and "beads" not in res.summary
    assert all(c["caustic"] is not None for c in res.summary["cycles"])
    with h5py.File(folder / "processed" / "results.h5") as fh:
        assert {"force", "caustic"} <= set(fh) and not {"highspeed", "beads"} & set(fh)
    assert "raster_history.png" in res.summary["figures"]
    assert "beads_scar.png" not in res.summary["figures"]


def test_cli_truncated_caustic_record_exits_2(tmp_path, capsys):
    folder = copy_sample(tmp_path)
    frames = decode(folder / "caustic.avi")
    write_video(folder / "caustic.avi", frames[:30], fourcc="MJPG")
    assert len(decode(folder / "caustic.avi")) == 30
    assert main(["process", str(folder), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert (
        f"{folder / 'caustic.avi'}: decoded only 30 frames but caustic_frames.csv "
        "lists 73; the record is truncated or corrupt" in err
    ), err
    assert not (folder / "processed").exists()


def test_validate_decodes_every_frame_of_a_cut_record(tmp_path, capsys):
    """The file cut at 40 % of its bytes (a copy that stopped): the first frame still
    decodes, so only a full decode sees what process would reject."""
    folder = copy_sample(tmp_path)
    avi = folder / "caustic.avi"
    data = avi.read_bytes()
    avi.write_bytes(data[: int(0.4 * len(data))])
    n = len(decode(avi))
    assert 0 < n < 73
    assert main(["validate", str(folder)]) == 2
    err = capsys.readouterr().err
    assert (
        f"{avi}: decoded only {n} frames but caustic_frames.csv lists 73; the record"
        " is truncated or corrupt" in err
    ), err
    assert main(["validate", "--quick", str(folder)]) == 0
    assert f"{folder}: ok" in capsys.readouterr().out
    assert main(["process", str(folder), "--no-progress"]) == 2
    assert f"decoded only {n} frames" in capsys.readouterr().err


def test_cli_raster_line_outside_the_frame_exits_2(tmp_path, capsys):
    folder = copy_sample(tmp_path)
    toml = folder / "experiment.toml"
    text = toml.read_text()
    assert "raster_line_px = [[20, 120], [300, 120]]" in text
    toml.write_text(text.replace("[300, 120]]", "[400, 120]]"))
    assert main(["process", str(folder), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert (
        f"{toml}: [camera] raster_line_px[1] = [400, 120] lies outside the 320x240 "
        "frame of caustic.avi: expected 0 <= u <= 319 and 0 <= v <= 239" in err
    ), err
    assert not (folder / "processed").exists()


def test_a_bead_image_without_a_scar_is_a_result_not_an_error(tmp_path):
    import cv2

    from sulcus_lab.pipeline.process import process_folder

    folder = tmp_path / "sample"
    shutil.copytree(SAMPLE, folder)
    rng = np.random.default_rng(5)
    img = np.full((400, 300), 40, np.uint8)
    for u, v in rng.uniform([2, 2], [297, 397], size=(1500, 2)).astype(int):
        cv2.circle(img, (int(u), int(v)), 2, 220, -1)
    cv2.imwrite(str(folder / "beads.png"), img)
    res = process_folder(folder, progress=False, say=lambda m: None)
    beads = res.summary["beads"]
    assert beads["scar_found"] is False
    assert "no bead-depleted stripe found" in beads["message"]
