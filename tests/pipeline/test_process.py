"""``process DIR`` end to end: the bundled sample against its truth file, synthetic
folders, the stage protocol, atomic outputs, and the CLI's answer to bad input."""

from __future__ import annotations

import hashlib
import json
import shutil
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from synthetic_force import Spec, make_log, write_csv

from sulcus_lab.cli.app import main
from sulcus_lab.io.provenance import file_sha256
from sulcus_lab.pipeline.process import process_folder
from sulcus_lab.pipeline.stage import Stage, StageOutput

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a"
TRUTH = ROOT / "tests" / "data" / "sample-a.truth.json"  # copy of the lab's truth


TOML = """\
name = "synthetic"
clock = "s"

[sample]
length_mm = 36.0
width_mm = 26.0
thickness_mm = 4.0
refractive_index = 1.41

[protocol]
step_mm = 0.2
dwell_s = 16.0

[force]
file = "force.csv"
"""
SPEC = Spec(
    seed=7,
    n_down=4,
    dwell_s=16.0,
    rest_s=8.0,
    critical_gap_mm=(15.2, None),
    vanish_gap_mm=15.6,
)


def digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and "processed" not in p.parts
    }


def synthetic_folder(tmp_path: Path, spec: Spec = SPEC, toml: str = TOML):
    folder = tmp_path / "exp"
    folder.mkdir()
    (folder / "experiment.toml").write_text(toml)
    syn = make_log(spec)
    write_csv(folder / "force.csv", syn)
    return folder, syn


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sample") / "sample-a"
    shutil.copytree(SAMPLE, folder)
    before = digest(folder)
    said: list[str] = []
    result = process_folder(folder, progress=False, say=said.append)
    return folder, before, result, said


def test_sample_a_events_match_the_truth_file(sample_run):
    _, _, result, _ = sample_run
    truth = json.loads(TRUTH.read_text())["summary"]["cycles"]
    got = result.summary["cycles"]
    assert [c["index"] for c in got] == [c["index"] for c in truth]
    for g, t in zip(got, truth, strict=True):
        assert g["min_gap_mm"] == pytest.approx(t["min_gap_mm"], abs=0.01)
        ge, te = g["sulcus_event"], t["sulcus_event"]
        assert abs(ge["time_s"] - te["time_s"]) < 1.0
        assert abs(ge["gap_mm"] - te["gap_mm"]) <= 0.2 + 1e-9
        assert ge["force_jump_N"] == pytest.approx(te["force_jump_N"], rel=0.1)
        for key in ("formation_gap_mm", "vanishing_gap_mm"):
            assert abs(g["caustic"][key] - t["caustic"][key]) <= 0.2 + 1e-9, key


def test_sample_a_outputs(sample_run):
    folder, before, result, said = sample_run
    out = folder / "processed"
    assert result.out_dir == out
    assert digest(folder) == before  # the folder itself is untouched
    summary = json.loads((out / "summary.json").read_text())
    assert summary["format"] == "sulcus-lab-summary/1"
    assert summary["cycles"] == result.summary["cycles"]
    for name in ("force_gap.png", "force_events.png"):
        assert (out / name).stat().st_size > 0
    with h5py.File(out / "results.h5") as fh:
        missing = []
        fh.visititems(
            lambda n, o: (
                missing.append(n)
                if isinstance(o, h5py.Dataset) and "units" not in o.attrs
                else None
            )
        )
        assert not missing
        assert fh["force/events/time_s"].attrs["units"] == "s"
        assert fh["force/force_gap/force_N"].attrs["units"] == "N"
        prov = json.loads(fh.attrs["provenance"])
    for p in ("experiment.toml", "force.csv.gz"):
        assert prov["inputs"][str(folder / p)] == file_sha256(folder / p)
    assert prov["parameters"]["force"]["window_s"] == 1.0
    # One line per skipped analysis, saying which and why.
    skipped = [m for m in said if ": skipped: " in m]
    assert skipped == []  # sample-a has every record


def test_synthetic_folder_with_a_cycle_without_event(tmp_path):
    folder, syn = synthetic_folder(tmp_path)
    res = process_folder(folder, progress=False, say=lambda m: None)
    c0, c1 = res.summary["cycles"]
    assert c1["sulcus_event"] is None and c1["caustic"] is None
    assert c0["sulcus_event"]["step"] == syn.events[0]["step"]
    assert abs(c0["sulcus_event"]["time_s"] - syn.events[0]["time_s"]) < 0.5
    assert c0["min_gap_mm"] == pytest.approx(SPEC.gap0_mm - 4 * 0.2)


def test_measured_force_reads_the_processed_tables_only_when_made_from_the_folder(
    tmp_path, monkeypatch
):
    # one reader of the measured force (compare, fit-force): the in-memory analysis
    # of an unprocessed folder and the tables `process` stored are the same to the
    # last bit; an edited folder is analysed again, not read from its results.h5
    import pandas as pd

    from sulcus_lab.measured import force as measured

    folder, syn = synthetic_folder(tmp_path)
    runs = []
    analyse = measured._processed_tables
    monkeypatch.setattr(
        measured, "_processed_tables", lambda root: runs.append(root) or analyse(root)
    )
    before = measured.measured_force(folder)
    assert len(runs) == 1
    assert before.events["step"].tolist() == [syn.events[0]["step"]]
    process_folder(folder, progress=False, say=lambda m: None)
    stored = measured.measured_force(folder)
    assert len(runs) == 1  # read from processed/results.h5
    pd.testing.assert_frame_equal(stored.curve, before.curve, check_exact=True)
    pd.testing.assert_frame_equal(stored.events, before.events, check_exact=True)
    toml = folder / "experiment.toml"
    toml.write_text(toml.read_text() + "# edited after processing\n")
    measured.measured_force(folder)
    assert len(runs) == 2


def test_skipped_force_analysis_without_a_log(tmp_path):
    # no log and no [force] section: the analysis is skipped (a named but absent
    # log is an error, see test_named_but_absent_force_log_*)
    folder, _ = synthetic_folder(tmp_path, toml=TOML.split("[force]")[0])
    (folder / "force.csv").unlink()
    said: list[str] = []
    res = process_folder(folder, progress=False, say=said.append)
    assert res.summary["cycles"] == []
    skipped = "force: skipped: no force log (force.csv or force.csv.gz)"
    assert any(m.startswith(skipped) for m in said)


def test_extra_stage_plugs_in_and_replaces_a_builtin(tmp_path):
    folder, _ = synthetic_folder(tmp_path)

    def caustic(ctx):
        assert ctx.steps is not None and ctx.events is not None and ctx.log
        return StageOutput(
            h5={"n_steps": np.array(len(ctx.steps))},
            cycles={0: {"caustic": {"formation_gap_mm": 15.2}}},
        )

    res = process_folder(
        folder,
        progress=False,
        say=lambda m: None,
        extra_stages=[Stage("caustic", caustic)],
    )
    assert res.summary["cycles"][0]["caustic"] == {"formation_gap_mm": 15.2}
    assert "caustic" not in res.summary["skipped"]
    with h5py.File(folder / "processed" / "results.h5") as fh:
        assert int(fh["caustic/n_steps"][()]) == len(
            res.stages and fh["force/steps/step"]
        )


def test_interrupted_run_keeps_the_last_good_output(tmp_path):
    folder, _ = synthetic_folder(tmp_path)
    process_folder(folder, progress=False, say=lambda m: None)
    good = (folder / "processed" / "summary.json").read_bytes()

    def boom(ctx):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        process_folder(
            folder, progress=False, say=lambda m: None, extra_stages=[Stage("x", boom)]
        )
    assert (folder / "processed" / "summary.json").read_bytes() == good
    assert sorted(p.name for p in folder.iterdir()) == [
        "experiment.toml",
        "force.csv",
        "processed",
    ]


@pytest.mark.parametrize(
    ("breakage", "expected"),
    [
        ("no-toml", "missing: every experiment folder needs an experiment.toml"),
        ("typo", "unknown key [protocol] step_um = 0.2"),
        ("time", "does not increase"),
        ("columns", "missing column(s) gap_mm"),
    ],
    ids=["no-toml", "typo", "time", "columns"],
)
def test_cli_bad_input_exits_2_with_one_message(tmp_path, capsys, breakage, expected):
    folder, syn = synthetic_folder(tmp_path, replace(SPEC, n_cycles=1))
    if breakage == "no-toml":
        (folder / "experiment.toml").unlink()
    elif breakage == "typo":
        (folder / "experiment.toml").write_text(TOML.replace("step_mm", "step_um"))
    elif breakage == "time":
        write_csv(folder / "force.csv", syn, bad_lines={10: "0.05,1.0,15.8"})
    else:
        (folder / "force.csv").write_text("time_s,force_N,gap\n0,1,2\n")
    assert main(["process", str(folder), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err
    assert err.startswith("sulcus-lab process: error: ")
    assert not (folder / "processed").exists()


def test_cli_time_error_names_the_line(tmp_path, capsys):
    folder, syn = synthetic_folder(tmp_path, replace(SPEC, n_cycles=1))
    write_csv(folder / "force.csv", syn, bad_lines={10: "0.05,1.0,15.8"})
    assert main(["process", str(folder), "--no-progress"]) == 2
    assert "line 12: time_s = 0.05 does not increase" in capsys.readouterr().err


def test_cli_validate_reports_every_problem(tmp_path, capsys):
    folder, syn = synthetic_folder(tmp_path, replace(SPEC, n_cycles=1))
    (folder / "experiment.toml").write_text(
        TOML.replace("step_mm", "step_um").replace("width_mm = 26.0", "width_mm = 0")
    )
    write_csv(folder / "force.csv", syn, bad_lines={3: "x,y,z", 10: "0.05,1,15.8"})
    (folder / "laser_profile.csv").write_text("x_mm,intensity\n0,1\n")
    assert main(["validate", str(folder)]) == 2
    err = capsys.readouterr().err
    for text in (
        "unknown key [protocol] step_um",
        "missing required key [protocol] step_mm",
        "[sample] width_mm = 0: expected a positive number",
        "line 12: time_s = 0.05 does not increase",
        "missing section [laser]: required because laser_profile.csv is in the folder",
        "laser_profile.csv: 1 row(s); expected at least 3",
    ):
        assert text in err, (text, err)
    assert "6 problem(s) found" in err


def test_cli_validate_and_process_a_good_folder(tmp_path, capsys):
    folder, _ = synthetic_folder(tmp_path, replace(SPEC, n_cycles=1))
    assert main(["validate", str(folder)]) == 0
    assert ": ok (force, toml)" in capsys.readouterr().out
    assert main(["process", str(folder), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "cycle 0: min gap 15 mm; sulcus at t = " in out
    assert (folder / "processed" / "summary.json").is_file()


def test_read_only_folder_is_refused_with_a_hint(tmp_path, capsys):
    folder, _ = synthetic_folder(tmp_path, replace(SPEC, n_cycles=1))
    folder.chmod(0o555)
    try:
        assert main(["process", str(folder), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert "cannot write the output folder (the folder is marked read-only)" in err
        assert "pass --out" in err
        assert (
            main(
                [
                    "process",
                    str(folder),
                    "--no-progress",
                    "--out",
                    str(tmp_path / "out"),
                ]
            )
            == 0
        )
        assert (tmp_path / "out" / "summary.json").is_file()
        assert not (folder / "processed").exists()
    finally:
        folder.chmod(0o755)


def test_validate_notes_a_protocol_that_disagrees_with_the_record(tmp_path, capsys):
    folder, _ = synthetic_folder(tmp_path, replace(SPEC, n_cycles=1))
    (folder / "experiment.toml").write_text(
        TOML.replace("step_mm = 0.2", "step_mm = 0.5").replace(
            "dwell_s = 16.0", "dwell_s = 60.0"
        )
    )
    assert main(["validate", str(folder)]) == 0  # notes do not fail a folder
    out = capsys.readouterr().out
    assert "note: " in out and "the median plate step is 0.2 mm, [protocol] " in out
    assert "step_mm = 0.5" in out and "[protocol] dwell_s = 60" in out


def test_folder_without_any_event(tmp_path):
    folder, _ = synthetic_folder(tmp_path, replace(SPEC, critical_gap_mm=(None, None)))
    res = process_folder(folder, progress=False, say=lambda m: None)
    assert [c["sulcus_event"] for c in res.summary["cycles"]] == [None, None]
    assert res.summary["figures"] == ["force_gap.png"]  # no event figure to draw
    with h5py.File(folder / "processed" / "results.h5") as fh:
        assert fh["force/events/time_s"].shape == (0,)
        assert fh["force/events/time_s"].attrs["units"] == "s"


@pytest.mark.parametrize(
    ("offset_s", "found"),
    [(-0.45, False), (0.8, True), (3.0, True)],
    ids=["during-move", "0.8s-after", "3s-after"],
)
def test_event_near_or_during_a_move(tmp_path, offset_s, found):
    """A jump 0.8 s after a move is still found; one during the move cannot be,
    and is pointed at by the loading curve's drop instead."""
    spec = replace(SPEC, event_offset_s=offset_s)
    folder, syn = synthetic_folder(tmp_path, spec)
    said: list[str] = []
    res = process_folder(folder, progress=False, say=said.append)
    c0 = res.summary["cycles"][0]
    truth = syn.events[0]
    assert c0["loading_curve_drop"]["step"] == truth["step"]
    assert c0["loading_curve_drop"]["drop_N"] == pytest.approx(-SPEC.jump_N, rel=0.1)
    if found:
        assert abs(c0["sulcus_event"]["time_s"] - truth["time_s"]) < 0.5
    else:
        assert c0["sulcus_event"] is None
        # a warning (it changes what "no event" means): in the summary, not said
        note = [m for m in res.warnings if "cycle 0: no drop inside a dwell" in m]
        assert len(note) == 1 and f"at step {truth['step']} (gap 15.2 mm)" in note[0]
        assert res.summary["warnings"] == res.warnings
        assert not [m for m in said if "no drop inside a dwell" in m]


def _gz_beside_a_named_csv(tmp_path):
    folder, syn = synthetic_folder(tmp_path, replace(SPEC, n_cycles=1))
    (folder / "force.csv").unlink()
    write_csv(folder / "force.csv.gz", syn)  # the TOML still says force.csv
    return folder


def test_named_but_absent_force_log_fails_validate_with_the_gz(tmp_path, capsys):
    folder = _gz_beside_a_named_csv(tmp_path)
    assert main(["validate", str(folder)]) == 2
    err = capsys.readouterr().err
    want = (
        f'{folder / "experiment.toml"}: [force] file = "force.csv": no such file in'
        f" {folder}; the folder has force.csv.gz: rename the file or set file = "
        '"force.csv.gz"'
    )
    assert want in err, err
    assert f"{folder}: 1 problem(s) found" in err


def test_named_but_absent_force_log_fails_process_not_skips(tmp_path, capsys):
    folder = _gz_beside_a_named_csv(tmp_path)
    assert main(["process", str(folder), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert '[force] file = "force.csv": no such file' in err, err
    assert "the folder has force.csv.gz" in err and "Traceback" not in err
    assert not (folder / "processed").exists()


def test_batch_prints_skipped_analyses_and_exits_nonzero(tmp_path, capsys):
    """A folder whose caustic, high-speed and beads analyses are skipped (no such
    inputs) beside a complete one: each skip is printed under its folder."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, _ = synthetic_folder(tmp_path / "a")
    b, _ = synthetic_folder(tmp_path / "b")
    assert main(["process", str(a), str(b), "--no-progress"]) == 1
    out = capsys.readouterr().out
    blocks = out.split("== ")
    for folder in (a, b):
        block = next(k for k in blocks if k.startswith(str(folder)))
        assert "caustic: skipped: no caustic record" in block, block
        assert "beads: skipped: no beads image" in block
        assert f"wrote {folder / 'processed'}" in block
    assert f"2 of 2 folders had skipped analyses: {a}, {b}" in out


def test_many_folders_in_parallel_and_one_bad_one(tmp_path, capsys):
    from sulcus_lab.cli.app import main

    (tmp_path / "a").mkdir()
    good, _ = synthetic_folder(tmp_path / "a")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "experiment.toml").write_text('name = "x"\nclock = "minutes"\n')
    assert main(["process", str(good), str(bad), "--jobs", "2", "--no-progress"]) == 2
    out = capsys.readouterr().out
    assert f"wrote {good / 'processed'}" in out
    assert "1 of 2 folders failed" in out and "clock" in out
    assert (good / "processed" / "summary.json").exists()
    assert not (bad / "processed").exists()
