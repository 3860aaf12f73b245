"""`bench --quick` must not overwrite the recorded full benchmark results; the
benchmarks' record writer (``benchmarks/_record.py``) records how a result was made and
writes it atomically; every benchmark script writes through it."""

from __future__ import annotations

import importlib.util
import json
import os
import platform
import re
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from sulcus_lab.jobs import bench


def test_quick_outputs_go_aside_and_recorded_files_come_back(tmp_path):
    results = tmp_path / "results"
    quick = results / "quick"
    results.mkdir()
    quick.mkdir()
    (results / "a.json").write_text("recorded")
    (results / "b.png").write_bytes(b"recorded chart")
    snapshot = {p: p.read_bytes() for p in results.glob("*") if p.is_file()}
    # what a quick run does: rewrite one file, add another, leave one alone
    (results / "a.json").write_text("quick")
    (results / "c.json").write_text("new quick")
    bench.keep_recorded(Path(results), snapshot, quick)
    assert (results / "a.json").read_text() == "recorded"
    assert (results / "b.png").read_bytes() == b"recorded chart"
    assert not (results / "c.json").exists()
    assert (quick / "a.json").read_text() == "quick"
    assert (quick / "c.json").read_text() == "new quick"
    assert not (quick / "b.png").exists()


# --- the benchmarks' record writer (benchmarks/_record.py) ----------------------------

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
#: the doc generator: it writes docs/results.md from the records (its own --check),
# not a record of its own
NOT_YET = {
    "make_results_doc.py",
    "make_claims_doc.py",  # a doc generator like make_results_doc, not a benchmark
}


def _load(name: str) -> ModuleType:
    """``benchmarks/<name>.py`` as a module (benchmarks/ is not a package; its scripts
    import ``_record`` as a sibling, so that is loaded first under its own name)."""
    if name != "_record" and "_record" not in sys.modules:
        _load("_record")
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


record = _load("_record")


def test_a_record_says_how_and_where_it_was_made(tmp_path):
    run = record.Run.start(BENCH / "example.py", ["--quick", "--out", "a b"])
    path = run.write_json(tmp_path / "r" / "example.json", {"answer": np.float64(2.5)})
    rec = json.loads(path.read_text())
    assert rec["answer"] == 2.5
    assert rec["command"] == "python benchmarks/example.py --quick --out 'a b'"
    assert rec["argv"] == [str(BENCH / "example.py"), "--quick", "--out", "a b"]
    assert rec["cwd"] == os.getcwd()
    m = rec["machine"]
    assert m["cores"] == os.cpu_count()
    assert m["memory_GB"] > 0.1
    if (
        Path("/proc/cpuinfo").is_file()
        and "model name" in Path("/proc/cpuinfo").read_text()
    ):
        assert m["cpu_model"]
    assert rec["versions"]["python"] == platform.python_version()
    assert rec["versions"]["numpy"] == np.__version__
    for key in ("load_average_start", "load_average_end"):
        assert len(rec[key]) == 3 and all(x >= 0 for x in rec[key])
    commit = rec["git_commit"]
    assert commit is None or re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", commit)
    assert rec["wall_s_total"] >= 0
    assert sorted(p.name for p in path.parent.iterdir()) == ["example.json"]


def test_the_command_of_a_process_is_its_argv(monkeypatch):
    monkeypatch.setattr(sys, "argv", [str(BENCH / "x.py"), "--jobs", "2"])
    run = record.Run.start(BENCH / "x.py", None)
    assert run.command == "python benchmarks/x.py --jobs 2"
    assert run.argv == [str(BENCH / "x.py"), "--jobs", "2"]


def test_a_failed_write_leaves_the_previous_record(tmp_path):
    path = tmp_path / "r.json"
    path.write_text('{"old": 1}')
    with pytest.raises(TypeError):  # float(object())
        record.write_json(path, {"bad": object()})
    with pytest.raises(AttributeError):
        record.write_json(path, {"bad": object()}, default=lambda o: o.missing)
    assert json.loads(path.read_text()) == {"old": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_save_figure_writes_the_png_in_place_and_closes_it(tmp_path, png_size):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1], [1, 0])
    path = record.save_figure(fig, tmp_path / "c.png", dpi=100)
    assert png_size(path) == (200, 150)
    assert not plt.fignum_exists(fig.number)
    assert [p.name for p in tmp_path.iterdir()] == ["c.png"]


def _code(path: Path) -> str:
    """A script's text without its docstrings and comments (what it executes)."""
    import ast

    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            if isinstance(body[0].value, ast.Constant) and isinstance(
                body[0].value.value, str
            ):
                body[0].value.value = ""
    return ast.unparse(tree)


@pytest.mark.parametrize(
    "script",
    sorted(p.name for p in BENCH.glob("*.py") if p.name != "_record.py"),
)
def test_every_benchmark_writes_through_record_and_edits_no_path(script):
    code = _code(BENCH / script)
    assert "sys.path" not in code
    # these read the truth the tests ship (tests/data/sample-*.truth.json)
    if script not in ("sample_a_record.py", "sample_b_record.py"):
        assert not re.search(r"""["'/]tests["'/]""", code)  # nothing from tests/
    assert "/work/" not in code
    if script not in NOT_YET:
        assert "from _record import" in code
        assert "Run.start(__file__, argv)" in code
        assert ".savefig(" not in code  # figures via save_figure (atomic)
        assert "write_json(" in code  # the record, atomically, with its provenance


# --- strip_family's records from a solve folder (the solve itself is not run) -------


def _fake_solve_folder(folder: Path, figures=None) -> Path:
    folder.mkdir(parents=True)
    summary = {
        "B": [1e-7, 1e-8],
        "wall_time_per_B_s": [3.0, 4.5],
        "unknowns": [100, 120],
        "status": ["complete", "complete"],
        "loading_fold_strain": [0.5, 0.48],
    }
    prov = {"command_line": f"sulcus-lab solve strip --out {folder}"}
    (folder / "summary.json").write_text(
        json.dumps({"summary": summary, "provenance": prov})
    )
    (folder / "catalog.json").write_text(json.dumps({"diagrams": 2}))
    strip_family = _load("strip_family")
    for name in strip_family.FIGURES if figures is None else figures:
        (folder / name).write_bytes(b"png of " + name.encode())
    return folder


def test_strip_family_records_and_figures_from_a_solve_folder(tmp_path):
    sf = _load("strip_family")
    sim = _fake_solve_folder(tmp_path / "tmp" / "family")
    solve = sf.solve_command("/x/sulcus-lab", ("1e-07", "1e-08"), 2, True, sim)
    assert solve[1:4] == ["solve", "strip", "--B"] and solve[-1] == "--quick"
    rec = sf.family_record(sim, solve, 9.0, 2, [1.0, 1.0, 1.0])
    assert rec["solve_command"] == (
        "sulcus-lab solve strip --B 1e-07 --B 1e-08 --jobs 2 --no-restart "
        "--no-progress --out TMP --quick"
    )
    assert rec["per_B_wall_s"] == {"1e-07": 3.0, "1e-08": 4.5} or rec[
        "per_B_wall_s"
    ] == {1e-07: 3.0, 1e-08: 4.5}
    assert rec["sum_of_per_B_wall_s"] == 7.5
    assert rec["catalog"] == {"diagrams": 2}
    summary = sf.summary_record(sim, rec["solve_command"])
    assert summary["summary"]["loading_fold_strain"] == [0.5, 0.48]
    assert summary["solve_provenance"]["command_line"].startswith("sulcus-lab solve")
    out = tmp_path / "results"
    copies = sf.copy_figures(sim, out, "_quick")
    assert sorted(p.name for p in out.iterdir()) == [
        "strip_fig2a_h_delta_quick.png",
        "strip_fig2b_strains_quick.png",
        "strip_fig2c_barrier_quick.png",
        "strip_strip_force_quick.png",
    ]
    assert copies[0].read_bytes() == b"png of fig2a_h_delta.png"


def test_strip_family_refuses_a_folder_without_its_figures(tmp_path):
    sf = _load("strip_family")
    sim = _fake_solve_folder(tmp_path / "family", figures=("fig2a_h_delta.png",))
    with pytest.raises(FileNotFoundError, match="fig2b_strains.png"):
        sf.copy_figures(sim, tmp_path / "results", "")
    assert not (tmp_path / "results").exists() or not any(
        (tmp_path / "results").iterdir()
    )


def test_solver_speed_normalizes_the_ratio_by_the_machine_speed_around_each_case():
    ss = _load("solver_speed")
    base = {"wall_s": 300.0, "machine_speed_ms": [40.0, 60.0]}  # slow machine: 50 ms
    new = {"wall_s": 30.0, "machine_speed_ms": [25.0, 25.0]}  # fast machine: 25 ms
    # measured 10x; the baseline ran on a machine twice as slow: 5x at equal speed
    assert ss._speed_normalized(base, new) == pytest.approx(5.0)
    assert ss._speed_normalized(base, {"wall_s": 30.0}) is None
    rec = _load("_record")
    assert rec.machine_speed_ms(reps=1, n=20) > 0.0
