"""Branch <-> HDF5 round trip: every field, units, provenance, restart data."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from solver.branch import Branch, StatePoint
from solver.scenes.strip import StripBranch, StripParams, StripRestart
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.branches import (
    SCALARS,
    read_branches,
    read_provenance,
    write_branches,
)


def _point(rng: np.random.Generator, k: int, m: int, label: str) -> StatePoint:
    return StatePoint(
        delta=float(rng.uniform(0.1, 0.4)),
        h=float(rng.uniform()),
        energy=float(rng.uniform()),
        energy_bulk=float(rng.uniform()),
        energy_skin=float(rng.uniform()),
        plate_force=float(rng.uniform()),
        index=int(rng.integers(0, 3)),
        n_active_self=int(rng.integers(0, 9)),
        n_active_plate=int(rng.integers(0, 9)),
        strain_x0=float(rng.uniform()),
        max_strain_free=float(rng.uniform()),
        label=label,
        surface_X1=np.sort(rng.uniform(size=k)),
        surface_strain=rng.uniform(size=k),
        outline=rng.uniform(size=(m, 2)),
    )


def _branches() -> list[Branch]:
    rng = np.random.default_rng(7)
    labels = ["start", "regular", "fold", "corner", "end"]
    pts = [_point(rng, 5 + i, 10 + 3 * i, labels[i]) for i in range(5)]
    restart = StripRestart(
        StripParams(B=1e-9, h_min_factor=3.0, h_max=0.05, linear_solver="superlu"),
        w=rng.normal(size=(5, 7)),
        delta=rng.uniform(size=5),
        tangent_w=rng.normal(size=(5, 7)).astype(np.float32),
        tangent_delta=rng.normal(size=5),
        active=rng.uniform(size=(5, 4)) > 0.5,
    )
    b1 = StripBranch(
        B=1e-9,
        aspect_ratio=9.0,
        points=pts,
        status="complete",
        message="reached Delta=0.3",
        wall_time_s=12.5,
        n_unknowns=5031,
        restart=restart,
        events=[{"kind": "fold", "Delta": 0.34, "point_index": 2}],
    )
    b2 = Branch(
        B=1e-7,
        aspect_ratio=9.0,
        points=[],
        status="failed",
        message="step failed below ds_min at Delta=0.31",
    )
    return [b1, b2]


def test_round_trip_keeps_every_field(tmp_path):
    path = tmp_path / "branches.h5"
    branches = _branches()
    write_branches(path, branches, provenance={"parameters": {"B": [1e-9, 1e-7]}})
    back = read_branches(path)
    assert len(back) == 2
    for a, b in zip(branches, back, strict=True):
        for f in (
            "B",
            "aspect_ratio",
            "status",
            "message",
            "wall_time_s",
            "n_unknowns",
        ):
            assert getattr(a, f) == getattr(b, f), f
        assert len(a.points) == len(b.points)
        for p, q in zip(a.points, b.points, strict=True):
            for name in SCALARS:  # NaN (e.g. a slope not computed) equals NaN
                np.testing.assert_equal(getattr(p, name), getattr(q, name), name)
            assert p.label == q.label
            np.testing.assert_array_equal(p.surface_X1, q.surface_X1)
            np.testing.assert_array_equal(p.surface_strain, q.surface_strain)
            np.testing.assert_array_equal(p.outline, q.outline)
    r, r0 = back[0].restart, branches[0].restart
    for key in ("w", "delta", "tangent_w", "tangent_delta", "active"):
        np.testing.assert_array_equal(getattr(r, key), getattr(r0, key), key)
        assert getattr(r, key).dtype == getattr(r0, key).dtype, key
    assert r.params == r0.params
    assert back[1].restart is None and back[1].events == [] and not back[1].samples
    assert back[0].events == [{"kind": "fold", "Delta": 0.34, "point_index": 2}]
    assert read_provenance(path)["parameters"] == {"B": [1e-9, 1e-7]}


def test_an_older_file_resumes_from_its_restart_record_alone():
    """The bundled demo diagram was written before the restart record carried h_max,
    ds, ds_max, overshoot and linear_solver: they read as the defaults, and the
    stored mesh rule rebuilds a problem of the stored size, so a point resumed from
    the file alone is the stored one (same Delta, energy and index)."""
    from sulcus_lab.pipeline.demo import BUNDLED_BRANCHES, data_path

    (b,) = read_branches(data_path(BUNDLED_BRANCHES))
    p = b.restart.params
    assert (p.B, p.h_min_factor, p.alpha, p.element) == (1e-7, 3.0, 0.3, "p2p1-aug")
    defaults = StripParams(B=1e-7)
    for key in ("h_max", "ds", "ds_max", "overshoot", "linear_solver"):
        assert getattr(p, key) == getattr(defaults, key), key
    assert b.restart.n_unknowns == b.n_unknowns
    from solver.scenes import strip

    k = 40
    again = strip.resume_strip(b, k, max_steps=1)
    assert again.n_unknowns == b.n_unknowns
    assert again.points[0].delta == b.points[k].delta
    np.testing.assert_allclose(again.points[0].energy, b.points[k].energy, rtol=1e-9)
    assert again.points[0].index == b.points[k].index


def test_a_restart_record_of_another_layout_is_named(tmp_path):
    path = tmp_path / "branches.h5"
    write_branches(path, _branches())
    with h5py.File(path, "a") as fh:
        del fh["branch_000/restart/tangent_w"]
    with pytest.raises(PipelineInputError, match="branch_000/restart.*tangent_w"):
        read_branches(path)


def test_every_dataset_has_units(tmp_path):
    path = tmp_path / "branches.h5"
    write_branches(path, _branches())
    missing = []
    with h5py.File(path) as fh:
        fh.visititems(
            lambda name, obj: (
                missing.append(name)
                if isinstance(obj, h5py.Dataset) and "units" not in obj.attrs
                else None
            )
        )
        assert fh["branch_000/delta"].attrs["units"] == "L_s"
        assert fh["branch_000/energy"].attrs["units"] == "mu0 L_s^2"
        assert fh["branch_000/outline/xy"].attrs["units"] == "L_s"
    assert missing == []


def test_reading_a_foreign_file_names_the_problem(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as fh:
        fh["x"] = 1
    with pytest.raises(PipelineInputError, match="format"):
        read_branches(path)
    with pytest.raises(PipelineInputError, match="does not exist"):
        read_branches(tmp_path / "missing.h5")


def test_figures_are_drawn_from_a_solve_folder(tmp_path, saved_figures, png_size):
    import json

    from sulcus_lab.figures.strip import figures

    branches = _branches()
    write_branches(tmp_path / "branches.h5", branches)
    summary = {
        "B": [1e-9, 1e-7],
        "loading_fold_strain": [0.47, 0.51],
        "unloading_strain_X0_smooth": [0.37, 0.40],
        "unloading_max_strain_free": [0.36, 0.61],
        "biot_limit": {"limit": 0.456},
        "t_point_limit": {"limit": None},
        "energy_barrier": [
            {"B": 1e-9, "fractions": [0.0, 1.0], "dE": [0.0, 1e-6]},
            {"B": 1e-7, "fractions": [0.0, 1.0], "dE": [0.0, 5e-6]},
        ],
    }
    (tmp_path / "summary.json").write_text(json.dumps({"summary": summary}))
    out = figures(tmp_path)
    assert [p.name for p in out] == [
        "fig2a_h_delta.png",
        "fig2b_strains.png",
        "fig2c_barrier.png",
        "strip_force.png",
    ]
    # one 6 x 4.5 in figure at 150 dpi per file, each with its axes labelled
    assert [p.name for _, p in saved_figures] == [p.name for p in out]
    for p in out:
        assert png_size(p) == (900, 675), p.name
    labels = {
        p.name: (fig.axes[0].get_xlabel(), fig.axes[0].get_ylabel())
        for fig, p in saved_figures
    }
    assert labels["fig2a_h_delta.png"][1] == "minimum height h (L_s)"
    assert labels["fig2b_strains.png"] == (
        "skin stiffness B (mu0 L_s^3)",
        "compressive strain 1 − λx",
    )
    assert labels["fig2c_barrier.png"][0] == "skin stiffness B (mu0 L_s^3)"
    assert labels["strip_force.png"] == (
        "plate separation Δ (L_s)",
        "plate force (mu0 L_s)",
    )
    # Fig. 2a draws every branch's points: its lines hold all the deltas
    ax = saved_figures[0][0].axes[0]
    drawn = np.concatenate([ln.get_xdata() for ln in ax.get_lines()])
    for b in branches:
        assert np.isin([p.delta for p in b.points], drawn).all()
    # Fig. 2b: the recorded fold strains at their B
    ax = saved_figures[1][0].axes[0]
    points = {
        (float(x), float(y))
        for ln in ax.get_lines()
        for x, y in zip(ln.get_xdata(), ln.get_ydata(), strict=True)
    }
    assert {(1e-9, 0.47), (1e-7, 0.51)} <= points
    with pytest.raises(PipelineInputError, match="solve strip"):
        figures(tmp_path / "nothing")
