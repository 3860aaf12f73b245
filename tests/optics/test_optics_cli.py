"""``sulcus-lab trace`` end to end (CSV and HDF5 geometry) and its bad-input exits."""

from __future__ import annotations

import json

import numpy as np
import pytest

from optics.horseshoe import full_section
from optics.shapes import horseshoe_half
from sulcus_lab.cli.app import main
from sulcus_lab.io.hdf5 import read_h5


def write_csv(path, header, rows):
    with open(path, "w") as fh:
        fh.write(header + "\n")
        for r in rows:
            fh.write(",".join(f"{v:.17g}" for v in r) + "\n")


@pytest.fixture
def inputs(tmp_path):
    prof = tmp_path / "laser_profile.csv"
    x = np.linspace(-1.6, 1.6, 65)
    write_csv(prof, "x_mm,intensity", np.column_stack([x, 10 * np.exp(-2 * x**2)]))
    geom = tmp_path / "geometry.csv"
    sec = full_section(horseshoe_half(notch_halfwidth=0.8, notch_depth=0.5))
    write_csv(geom, "x_mm,y_mm", sec.polygon)
    return tmp_path, prof, geom


def test_single_geometry_writes_raster_summary_h5_and_figure(inputs):
    tmp, prof, geom = inputs
    out = tmp / "out"
    rc = main(
        [
            "trace",
            "--geometry",
            str(geom),
            "--profile",
            str(prof),
            "--screen-distance-mm",
            "150",
            "--n",
            "1.41",
            "--out",
            str(out),
            "--n-rays",
            "600",
        ]
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    for k in (
        "launched",
        "transmitted",
        "reflected",
        "trapped",
        "escaped",
        "rays_traced",
        "wall_time_s",
    ):
        assert k in summary
    np.testing.assert_allclose(
        summary["transmitted"]
        + summary["reflected"]
        + summary["trapped"]
        + summary["escaped"]
        + summary["absorbed"]
        + summary["pruned"]
        + summary["leaked"],
        summary["launched"],
        rtol=1e-13,
    )
    data = np.loadtxt(out / "raster.csv", delimiter=",", skiprows=1)
    dx = np.diff(data[:, 0])
    np.testing.assert_allclose(dx, dx[0], rtol=1e-6)
    # the default raster spans every hit: its integral is the transmitted power
    np.testing.assert_allclose(
        np.sum(data[:, 1]) * dx[0], summary["transmitted"], rtol=1e-9
    )
    h5 = read_h5(out / "rasters.h5")
    assert h5["irradiance"].shape == (1, len(data))
    assert (out / "rays.png").stat().st_size > 1000


def _branches_file(path, outlines):
    """A branches file (the solver's format) whose states have these outlines."""
    from solver.branch import Branch, StatePoint
    from sulcus_lab.io.branches import write_branches

    pts = [
        StatePoint(
            delta=0.4 - 0.01 * k,
            h=0.1,
            energy=0.0,
            energy_bulk=0.0,
            energy_skin=0.0,
            plate_force=0.01,
            index=0,
            n_active_self=0,
            n_active_plate=1,
            strain_x0=0.4,
            max_strain_free=0.4,
            label="regular",
            surface_X1=np.zeros(2),
            surface_strain=np.zeros(2),
            outline=o,
        )
        for k, o in enumerate(outlines)
    ]
    write_branches(path, [Branch(B=1e-7, aspect_ratio=9.0, points=pts)])


def test_branches_h5_gives_a_history(inputs):
    tmp, prof, _ = inputs
    f = tmp / "branches.h5"
    _branches_file(
        f,
        [
            horseshoe_half(notch_halfwidth=0.8, notch_depth=d) / 36.0
            for d in (0.1, 0.3, 0.5)
        ],
    )
    out = tmp / "hist"
    rc = main(
        [
            "trace",
            "--geometry",
            str(f),
            "--profile",
            str(prof),
            "--screen-distance-mm",
            "150",
            "--out",
            str(out),
            "--length-mm",
            "36",
            "--n-rays",
            "300",
            "--x-range",
            "-30",
            "30",
            "--pixels",
            "120",
        ]
    )
    assert rc == 0
    h5 = read_h5(out / "rasters.h5")
    assert h5["irradiance"].shape == (3, 120)
    assert h5["ledger"]["launched"].shape == (3,)
    assert (out / "raster_history.png").exists()
    assert not (out / "raster.csv").exists()


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--screen-distance-mm", "-5"], "'-5': expected a distance (mm) > 0"),
        (["--n", "-1.4"], "refractive index"),
        (["--geometry-bad"], "x_mm,y_mm"),
        (["--profile-negative"], "intensity must be >= 0"),
        (["--h5-no-length"], "--length-mm"),
    ],
    ids=["screen", "index", "geometry-header", "profile", "h5-length"],
)
def test_bad_input_exits_2_with_a_message(inputs, capsys, args, match):
    tmp, prof, geom = inputs
    base = {
        "--geometry": str(geom),
        "--profile": str(prof),
        "--screen-distance-mm": "150",
        "--n": "1.41",
    }
    if args[0] == "--geometry-bad":
        bad = tmp / "bad.csv"
        bad.write_text("x,y\n0,0\n1,0\n0,1\n")
        base["--geometry"] = str(bad)
    elif args[0] == "--profile-negative":
        bad = tmp / "neg.csv"
        bad.write_text("x_mm,intensity\n0,1\n1,-2\n")
        base["--profile"] = str(bad)
    elif args[0] == "--h5-no-length":
        f = tmp / "b.h5"
        _branches_file(f, [horseshoe_half() / 36.0])
        base["--geometry"] = str(f)
    else:
        base[args[0]] = args[1]
    argv = ["trace", "--out", str(tmp / "o")]
    for k, v in base.items():
        argv += [k, v]
    assert main(argv) == 2
    assert match in capsys.readouterr().err
