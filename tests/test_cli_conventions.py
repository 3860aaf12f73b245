"""The lab conventions of every ``sulcus-lab`` subcommand (issue 15, item 6): help
with examples and defaults, the same option names, ``-q``/``-v`` logging and a
``processed/log.txt``, no progress bars off a terminal, one-line input errors with
exit status 2, ``processed/compare/`` kept by ``process``, a NeXus-style
``results.h5`` and :func:`sulcus_lab.open_results`."""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

import sulcus_lab
from sulcus_lab.cli.app import COMMANDS, EXAMPLES, build_parser, main
from sulcus_lab.progress import bars_wanted

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a"
BRANCHES = ROOT / "sulcus_lab" / "data" / "strip-demo" / "branches.h5"
NAMES = [name for name, _, _ in COMMANDS]
STAMP = r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}\+00:00"


def subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return dict(sub.choices)


# ---------------------------------------------------------------- --help
@pytest.mark.parametrize("name", NAMES)
def test_help_exits_0_with_an_example_and_help_for_every_option(name, capsys):
    with pytest.raises(SystemExit) as exc:
        main([name, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    examples = text.split("examples:\n", 1)[1]
    assert f"sulcus-lab {name}" in examples or f"sulcus-lab -q {name}" in examples
    assert EXAMPLES[name]
    parser = subparsers()[name]
    for action in parser._actions:
        assert action.help, f"{name}: {action.option_strings or action.dest} no help"
        if action.help is argparse.SUPPRESS:
            continue  # a hidden deprecated alias
        shown = action.default not in (None, False, argparse.SUPPRESS)
        if shown and action.option_strings and action.nargs != 0:
            # a real default is said in the help text
            line = parser.formatter_class(name)._get_help_string(action)
            assert "default" in line, (name, action.option_strings)


@pytest.mark.parametrize("name", NAMES)
def test_option_names_follow_the_house_spelling(name):
    parser = subparsers()[name]
    options = {s for a in parser._actions for s in a.option_strings}
    assert {"-q", "--quiet", "-v", "--verbose"} <= options
    visible = {
        s
        for a in parser._actions
        if a.help is not argparse.SUPPRESS
        for s in a.option_strings
    }
    assert "--out-dir" not in visible
    if "--jobs" in options:
        assert "-j" in options
    for a in parser._actions:
        if "-j" in a.option_strings:
            assert a.option_strings == ["-j", "--jobs"]


def test_the_old_out_dir_spelling_still_works_and_warns(tmp_path, caplog):
    parser = subparsers()["fit-force"]
    with caplog.at_level("WARNING", logger="sulcus_lab"):
        args = parser.parse_args(["d", "--model", "m.csv", "--out-dir", str(tmp_path)])
    assert args.out == tmp_path
    assert "--out-dir is deprecated: use --out" in caplog.text


def test_no_progress_bars_off_a_terminal(capsys):
    # pytest captures stderr: it is not a terminal
    assert not bars_wanted(True)
    assert not bars_wanted(False)


# ---------------------------------------------------------------- process + logs
@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    """A copy of sample-a processed by the CLI."""
    folder = tmp_path_factory.mktemp("conv") / "sample-a"
    shutil.copytree(SAMPLE, folder)
    assert main(["-q", "process", str(folder)]) == 0
    return folder


def test_process_logs_stage_lines_and_writes_log_txt(processed, capsys):
    assert main(["process", str(processed), "-v"]) == 0
    captured = capsys.readouterr()
    assert "\r" not in captured.err  # no bar drawn into a redirected stderr
    err = captured.err.splitlines()
    assert any(line.startswith("force: ") for line in err)
    assert any(re.fullmatch(r"caustic: \d+\.\d\d s", line) for line in err)  # -v
    assert "wrote " in captured.out  # results on stdout, diagnostics on stderr
    log = (processed / "processed" / "log.txt").read_text().splitlines()
    info = [line for line in log if " INFO " in line]
    for line in log:
        assert re.match(STAMP + r" (INFO|DEBUG) ", line), line
    logged = [line.split(" INFO ", 1)[1] for line in info]
    assert logged == [line for line in err if line in logged]
    assert {"force", "caustic", "highspeed", "beads"} <= {
        m.split(":")[0] for m in logged
    }


def test_quiet_hides_the_stage_lines_but_not_the_results(tmp_path, capsys):
    folder = tmp_path / "sample-a"
    shutil.copytree(SAMPLE, folder)
    assert main(["-q", "process", str(folder)]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert "cycle 0: " in captured.out
    assert " INFO force: " in (folder / "processed" / "log.txt").read_text()


def test_skipped_analyses_are_logged(tmp_path, capsys):
    folder = tmp_path / "sample-a"
    shutil.copytree(SAMPLE, folder)
    (folder / "beads.png").unlink()
    # a file named in experiment.toml but absent is an error: drop the section too
    toml = folder / "experiment.toml"
    text = toml.read_text()
    start = text.index("[beads]")
    end = text.find("\n[", start + 1)
    toml.write_text(text[:start] + (text[end + 1 :] if end >= 0 else ""))
    assert main(["process", str(folder)]) == 0
    line = f"beads: skipped: no beads image (beads.png) in {folder}"
    assert line in capsys.readouterr().err.splitlines()
    assert line in (folder / "processed" / "log.txt").read_text()


# ---------------------------------------------------------------- input errors
def _one_line_error(capsys, argv: list[str], *expected: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for text in expected:
        assert text in err, (text, err)


@pytest.fixture
def bad_files(tmp_path):
    curve = tmp_path / "curve.csv"
    curve.write_text("gap_mm,force\n15,1\n14,2\n13,3\n")
    fake = tmp_path / "fake.h5"
    fake.write_text("not an HDF5 file\n")
    folder = tmp_path / "a-folder.h5"
    folder.mkdir()
    return curve, fake, folder


def test_compare_with_a_csv_as_simulation(processed, bad_files, capsys):
    curve, _, _ = bad_files
    _one_line_error(
        capsys,
        ["compare", str(processed), "--sim", str(curve)],
        f"{curve}: cannot be read as HDF5 (file signature not found)",
        "expected a branches .h5 file of `sulcus-lab solve strip`",
    )


def test_fit_force_with_a_fake_h5_model(processed, bad_files, capsys):
    _, fake, folder = bad_files
    _one_line_error(
        capsys, ["fit-force", str(processed), "--model", str(fake)], str(fake), "HDF5"
    )
    _one_line_error(
        capsys,
        ["compare", str(processed), "--sim", str(folder)],
        f"{folder}: is a folder; expected a branches .h5 file",
    )


def test_missing_and_unreadable_inputs(processed, bad_files, tmp_path, capsys):
    curve, fake, folder = bad_files
    _one_line_error(
        capsys,
        ["compare", str(processed), "--sim", str(tmp_path / "nothing.h5")],
        "nothing.h5",
        "does not exist",
    )
    _one_line_error(
        capsys,
        ["fit-force", str(processed), "--model", str(curve)]
        + ["--unloading-model", str(fake)],
        str(fake),
        "expected 'gap_mm,force'",
    )
    _one_line_error(
        capsys,
        ["trace", "--geometry", str(fake), "--length-mm", "36"]
        + ["--profile", str(SAMPLE / "laser_profile.csv")]
        + ["--screen-distance-mm", "150", "--out", str(tmp_path / "t")],
        str(fake),
    )
    # an OS error at the boundary: one line naming the file
    blocker = tmp_path / "file"
    blocker.write_text("")
    _one_line_error(
        capsys,
        ["solve", "biot", "--quick", "--out", str(blocker / "out")],
        str(blocker / "out"),
    )


# ---------------------------------------------------------------- compare/ kept
def test_compare_outputs_survive_a_rerun_of_process(processed, capsys):
    out = processed / "processed" / "compare"
    argv = ["fit-force", str(processed), "--model", str(BRANCHES)]
    assert main(argv) == 0
    before = (out / "force_fit.json").read_bytes()
    assert main(["process", str(processed)]) == 0
    capsys.readouterr()
    assert (out / "force_fit.json").read_bytes() == before
    assert (out / "force_fit.png").is_file()
    assert (processed / "processed" / "results.h5").is_file()


# ---------------------------------------------------------------- NeXus results.h5
def test_results_h5_is_nexus_style(processed):
    path = processed / "processed" / "results.h5"
    with h5py.File(path) as fh:
        assert fh.attrs["NX_class"] == "NXroot"
        assert fh.attrs["creator"] == f"sulcus-lab {sulcus_lab.__version__}"
        for entry in ("force", "caustic", "highspeed", "beads"):
            assert fh[entry].attrs["NX_class"] == "NXentry"
            default = fh[entry].attrs["default"]
            assert fh[f"{entry}/{default}"].attrs["NX_class"] == "NXdata"
        groups: list[str] = []
        fh.visititems(
            lambda n, o: groups.append(n) if isinstance(o, h5py.Group) else None
        )
        assert all("NX_class" in fh[g].attrs for g in groups)
        hist = fh["caustic/history"]
        assert hist.attrs["signal"] == "image"
        assert [
            a.decode() if isinstance(a, bytes) else a for a in hist.attrs["axes"]
        ] == [
            "gap_mm",
            "x_mm",
        ]
        image = hist["image"]
        assert image.dims[0][0] == hist["gap_mm"]
        assert image.dims[1][0] == hist["x_mm"]
        assert image.compression == "gzip"
        assert image.attrs["long_name"] == "image"
        assert hist["gap_mm"].attrs["long_name"] == "gap (mm)"
        assert fh["force/force_gap/force_std_N"].attrs["long_name"] == "force std (N)"
        prov = fh["provenance"]
        assert prov.attrs["NX_class"] == "NXprocess"
        note = prov["experiment_toml"]
        assert note.attrs["NX_class"] == "NXnote"
        toml = note["data"][()].decode()
        assert toml == (processed / "experiment.toml").read_text()
        assert prov["version"][()].decode() == sulcus_lab.__version__
        assert prov["command_line"][()].decode().startswith("sulcus-lab process ")
        commit = prov["git_commit"][()].decode()
        assert commit == "unknown" or re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", commit)
        record = json.loads(fh.attrs["provenance"])
        assert record["command_line"] == prov["command_line"][()].decode()


# ---------------------------------------------------------------- open_results
def test_open_results_on_the_sample(processed):
    r = sulcus_lab.open_results(processed)
    assert r.folder == processed / "processed"
    assert sulcus_lab.open_results(processed / "processed").summary == r.summary
    cycles = r.summary["cycles"]
    assert list(r.events["cycle"]) == [c["index"] for c in cycles]
    np.testing.assert_allclose(
        r.events["time_s"], [c["sulcus_event"]["time_s"] for c in cycles]
    )
    assert {"step", "cycle", "gap_mm", "branch"} <= set(r.steps.columns)
    assert set(r.steps["branch"]) <= {"loading", "unloading"}
    assert {"t_mid_s", "force_N", "force_std_N"} <= set(r.windows.columns)
    h = r.caustic_history
    assert h.index.names == ["cycle", "step", "gap_mm"] and h.columns.name == "x_mm"
    assert h.shape == (len(r.steps), len(h.columns))
    # sample-a's raster line: 281 pixels of 0.15 mm about the sheet axis
    np.testing.assert_allclose(h.columns, (np.arange(281) - 140) * 0.15, atol=1e-12)
    np.testing.assert_allclose(
        r.caustic_events["formation_gap_mm"],
        [c["caustic"]["formation_gap_mm"] for c in cycles],
    )
    assert r.caustic_frames["shows_shadow"].dtype == bool
    assert isinstance(r.highspeed_frames, pd.DataFrame)
    assert np.nanmax(r.beads_profile["width_mm"]) == pytest.approx(
        r.summary["beads"]["max_width_mm"]
    )
    assert r.experiment_toml == (processed / "experiment.toml").read_text()
    assert r.provenance["parameters"]["force"]["window_s"] == 1.0


def test_open_results_without_processing_says_what_to_run(tmp_path):
    from sulcus_lab.errors import PipelineInputError

    with pytest.raises(PipelineInputError, match="run `sulcus-lab process"):
        sulcus_lab.open_results(tmp_path)
