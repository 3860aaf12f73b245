"""The scene registry of ``sulcus-lab solve`` (:mod:`sulcus_lab.cli.scenes`): an
unknown scene is refused in one line, every registered scene follows the scene
contract of :mod:`solver.scenes`, and the beam's results round-trip through their
own file format (:mod:`sulcus_lab.io.beam_branches`)."""

from __future__ import annotations

import importlib
import inspect
import json
import typing

import h5py
import numpy as np
import pytest

from sulcus_lab.cli.app import build_parser, main
from sulcus_lab.cli.scenes import SCENES, scene
from sulcus_lab.errors import PipelineInputError


def test_an_unknown_scene_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(PipelineInputError) as exc:
        scene("sphere")
    msg = str(exc.value)
    assert "\n" not in msg
    assert "'sphere'" in msg and all(name in msg for name in SCENES)
    assert main(["solve", "sphere", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "sphere" in err


def test_the_cli_offers_exactly_the_registered_scenes():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    action = next(a for a in sub.choices["solve"]._actions if a.dest == "scene")
    assert tuple(action.choices) == tuple(SCENES)


@pytest.mark.parametrize("name", [n for n, s in SCENES.items() if s.module])
def test_every_registered_scene_follows_the_contract(name):
    """``solve(**params, progress=None)`` whose result type has ``summary()`` and
    ``arrays()``, and ``params``/``run`` callables of the entry."""
    entry = SCENES[name]
    assert callable(entry.params) and callable(entry.run) and entry.help
    module = importlib.import_module(entry.module)
    sig = inspect.signature(module.solve)
    assert "progress" in sig.parameters
    assert sig.parameters["progress"].default is None
    result = typing.get_type_hints(module.solve)["return"]
    for method in ("summary", "arrays"):
        assert callable(getattr(result, method, None)), (name, method)


def test_the_scene_params_of_one_scene_are_not_another_scenes():
    """A scene's options go to its own entry: the beam gets aspect and one B, the
    halfspace no B (it used to fall into the strip branch's)."""
    args = build_parser().parse_args(
        ["solve", "beam", "--aspect", "6", "--B", "1e-5", "--quick", "--out", "x"]
    )
    (run,) = scene("beam").params(args)
    assert run == {"aspect": 6.0, "B": 1e-5, "quick": True}
    args = build_parser().parse_args(["solve", "halfspace", "--out", "x"])
    (run,) = scene("halfspace").params(args)
    assert "B" not in run


@pytest.fixture(scope="module")
def small_beam():
    """A short, coarse beam run (straight branch, switch and a few points)."""
    from solver.scenes import beam

    return beam.solve(4.0, 1e-4, nx=16, ny=4, max_steps=4)


def test_the_beam_follows_the_contract_in_its_own_fields(small_beam):
    d = small_beam
    json.dumps(d.summary(), default=float)
    arr = d.arrays()
    for kind in ("straight", "buckled"):
        cols = arr[kind]
        assert cols["sway"][1] == "H" and cols["end_force"][1] == "mu0 H"
        br = getattr(d, kind)
        assert np.array_equal(cols["strain"][0], br.col("delta") / d.aspect)
        assert np.array_equal(cols["index"][0], br.col("index").astype(np.int64))
    # the straight beam does not sway; the buckled one does
    assert np.all(arr["straight"]["sway"][0] == 0.0)
    assert np.any(arr["buckled"]["sway"][0] != 0.0)


def test_beam_branches_round_trip_and_an_old_file_is_refused(small_beam, tmp_path):
    from sulcus_lab.io.beam_branches import read_beam_branches, write_beam_branches

    d = small_beam
    path = tmp_path / "branches.h5"
    write_beam_branches(path, [d.straight, d.buckled], {"scene": "beam"})
    back = read_beam_branches(path)
    assert list(back) == ["straight", "buckled"]
    for kind, br in back.items():
        orig = getattr(d, kind)
        assert br.events == json.loads(json.dumps(orig.events, default=float))
        assert len(br.points) == len(orig.points)
        for a, b in zip(orig.points, br.points, strict=True):
            assert a.scalars() == b.scalars()
            assert np.array_equal(a.outline, b.outline)
            assert np.array_equal(a.surface_strain, b.surface_strain)
    with h5py.File(path, "a") as f:
        f.attrs["format"] = "sulcus-lab branches 1"
    with pytest.raises(PipelineInputError, match="re-run `sulcus-lab solve beam`"):
        read_beam_branches(path)
