"""``sulcus-lab solve dynamics`` and ``sulcus-lab compare DIR --dynamics traj.h5``
end to end: the trajectory file (units, provenance, what it must hold), the
figures, the high-speed comparison on the bundled sample, and one-line input errors.

The loading flow starts from the bundled B = 1e-7 diagram (``--branches``, no
S-curve to trace) with a loose step control (``--rate-tol 0.5``) and stops early
(``--v-stop 1e-4``): the checks here are of the pipeline; the dynamics' accuracy,
the unloading flow and the endpoints are tested in ``tests/solver/test_dynamics.py``.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from sulcus_lab.cli import main
from sulcus_lab.compare.dynamics import fit_time_scale
from sulcus_lab.io.trajectory import FORMAT, read_trajectory

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "sulcus_lab" / "data" / "strip-demo" / "branches.h5"
SAMPLE = ROOT / "sulcus_lab" / "data" / "sample-a"


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("dyn") / "out"
    argv = ["-q", "solve", "dynamics", "--branches", str(DEMO), "--start", "loading",
            "--rate-tol", "0.5", "--v-stop", "1e-4", "--n-states", "12",
            "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    return out


def test_solve_dynamics_writes_the_trajectory_with_units_and_provenance(solved):
    traj = solved / "traj.h5"
    with h5py.File(traj, "r") as fh:
        assert fh.attrs["format"] == FORMAT
        assert fh.attrs["time_unit"] == "eta L_s^2/mu0"
        prov = json.loads(fh.attrs["provenance"])
        assert "solve dynamics" in prov["command_line"]
        assert str(DEMO) in prov["inputs"]
        assert "unloading" not in fh  # --start loading
        for kind in ("loading",):
            g = fh[kind]
            assert g["steps/t"].attrs["units"] == "eta L_s^2/mu0"
            assert g["steps/energy"].attrs["units"] == "mu0 L_s^2"
            assert g["size/depth"].attrs["units"] == "L_s"
            E = g["steps/energy"][()]
            assert np.all(np.diff(E) <= 1e-11 * max(abs(E[0]), 1.0))
            assert g["states/w"].shape[0] == g["states/t"].shape[0] >= 2
            assert g["states/outline"].shape[2] == 2
            n_steps = g["steps/t"].shape[0] - 1
            assert g["growth/Lambda"].shape == (n_steps,)
            assert g["growth/Lambda"].attrs["units"] == "L_s^2 / (eta L_s^2/mu0)"
            assert g["growth/beta_Lambda"].shape == (n_steps,)
            assert g["size/l"][0] == 0.0  # l from the flow's own start
    data = read_trajectory(traj)
    an = data["loading"]["analysis"]
    assert an["energy_inequality_ok"] and an["status"] == "equilibrium"
    assert an["endpoint"]["reference"] == "continuation"


def test_solve_dynamics_summary_and_figures(solved, png_size):
    s = json.loads((solved / "summary.json").read_text())["summary"]
    assert s["B"] == 1e-7
    # stopped at |v| < 1e-4: near, not at, the continuation's sulcus state
    assert s["loading"]["endpoint"]["same_active_set"] == 1.0
    assert s["loading"]["endpoint"]["energy_rel"] < 1e-4
    assert not (solved / "shrink.png").exists()
    # the verdict and beta_Lambda's window, not one fitted beta: at B = 1e-7 the
    # equilibrium sulcus is a few l_r, the window 15 l_r ... 0.1 l_f is empty
    lo = s["loading"]
    assert lo["l_f_over_l_r"] < 150
    assert lo["window"]["window_decades"] == 0.0 and lo["window"]["n"] == 0
    assert lo["verdict"].startswith("undecided")
    assert set(lo["beta_Lambda"]) == {"median", "min", "max", "p10", "p90"}
    assert lo["contact_switching"]["n_switch_steps"] >= 1
    for name in ("growth.png", "collapse.png"):
        w, h = png_size(solved / name)
        assert w > 300 and h > 200


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dyncmp") / "sample-a"
    shutil.copytree(SAMPLE, folder)
    assert main(["-q", "process", str(folder)]) == 0
    return folder


def test_compare_dynamics_fits_the_time_scale(solved, processed, capsys):
    argv = ["compare", str(processed), "--dynamics", str(solved / "traj.h5"),
            "--n-rays", "256", "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    head = json.loads(capsys.readouterr().out.split("\nwrote ")[0])
    out = processed / "processed" / "compare"
    rec = json.loads((out / "dynamics_comparison.json").read_text())["summary"]
    f = rec["time_scale_fit"]
    assert f["ok"] and f["tau_s"] > 0 and f["tau_stderr_s"] > 0
    assert head["tau_s"] == f["tau_s"]
    assert f["rms_residual_mm"] >= 0 and f["n"] >= 3
    assert rec["plateau_widths"]["measured_width_mm"] > 0
    assert (out / "dynamics_comparison.png").exists()


def test_fit_time_scale_recovers_a_known_scale():
    tm = np.linspace(0.0, 1.0, 30)
    t_model = np.linspace(0.0, 0.1, 200)
    w_model = 1.0 - np.exp(-t_model / 0.01)
    tau = 4.0  # s per model time unit: model time = t / tau
    w_meas = 1.0 - np.exp(-(tm / tau) / 0.01)
    f = fit_time_scale(tm, w_meas, t_model, w_model)
    assert f["ok"] and f["tau_s"] == pytest.approx(tau, rel=1e-3)
    assert f["rms_residual_mm"] < 1e-3


def _one_line(capsys, argv, *expected):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    for text in expected:
        assert text in err, (text, err)


def test_bad_inputs_are_one_line_errors(tmp_path, capsys):
    out = str(tmp_path / "o")
    _one_line(capsys, ["solve", "dynamics", "--B", "1e-7", "--B", "1e-8", "--out",
                       out], "takes one B")  # fmt: skip
    _one_line(capsys, ["solve", "dynamics", "--rate-tol", "2", "--out", out],
              "--rate-tol: '2': expected a number in (0, 1)")  # fmt: skip
    _one_line(capsys, ["solve", "dynamics", "--jobs", "2", "--out", out],
              "--jobs is not used by the dynamics scene")  # fmt: skip
    _one_line(capsys, ["compare", str(tmp_path), "--dynamics", str(DEMO)],
              str(DEMO), "expected 'sulcus-lab-dynamics/1'")  # fmt: skip
    _one_line(capsys, ["compare", str(tmp_path)], "give --sim")
