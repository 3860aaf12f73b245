"""The skinless strip (B = 0: no skin term), its mesh given by h_min instead of l_r,
as a user finds it (``sulcus-lab solve strip --B 0 [--h-min H]``), and its loading
fold on a coarse mesh: located (|t_Delta| within the search's stop tolerance) with
the stability index 0 -> 1 across it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.errors import SolverInputError
from solver.scenes import strip
from solver.scenes.strip import StripParams, strip_mesh
from solver.scenes.strip.params import SKINLESS_H_MIN
from sulcus_lab.cli.app import build_parser, main


def test_b_zero_is_the_skinless_strip_with_its_own_mesh_rule():
    p = StripParams.of(0.0)
    mesh = p.mesh()
    np.testing.assert_array_equal(mesh.p, strip_mesh(0.0, h_min=SKINLESS_H_MIN).p)
    finer = StripParams.of(0.0, h_min=SKINLESS_H_MIN / 4).mesh()
    assert finer.p.shape[1] > mesh.p.shape[1]
    prob = p.problem()
    z = np.random.default_rng(0).normal(size=prob.mp.n)
    assert prob.skin.energy(z) == 0.0 and not np.any(prob.skin.gradient(z))
    # h_min given: the l_r rule is not used (also for B > 0)
    a = StripParams.of(1e-12, h_min=4e-5).mesh()
    b = strip_mesh(1e-12, h_min=4e-5)
    np.testing.assert_array_equal(a.p, b.p)
    back = StripParams.from_dict(StripParams.of(0.0, h_min=2e-5).to_dict())
    assert back.h_min == 2e-5 and back.B == 0.0
    assert StripParams.from_dict(p.to_dict()).h_min is None


@pytest.mark.parametrize(
    "kw,match",
    [({"B": -1e-12}, "B: expected"), ({"B": 0.0, "h_min": 0.0}, "h_min"),
     ({"B": 0.0, "h_min": math.nan}, "h_min"), ({"B": 1e-9, "h_min": 1.0}, "h_min")],
    ids=["negative-B", "zero-h_min", "nan-h_min", "h_min-above-W"],
)  # fmt: skip
def test_bad_skinless_parameters_are_named(kw, match):
    with pytest.raises(SolverInputError, match=match):
        StripParams(**kw)
    with pytest.raises(SolverInputError, match="give h_min"):
        strip_mesh(0.0)


def test_the_cli_takes_b_zero_and_h_min(tmp_path, capsys):
    from sulcus_lab.cli.scenes import scene

    args = build_parser().parse_args(
        ["solve", "strip", "--B", "0", "--h-min", "2e-5", "--out", str(tmp_path)]
    )
    (run,) = scene("strip").params(args)
    assert run["B"] == [0.0] and run["h_min"] == 2e-5
    assert main(["solve", "strip", "--B=-1e-9", "--out", str(tmp_path)]) == 2
    assert "expected B in [0, 0.01)" in capsys.readouterr().err
    assert main(["solve", "strip", "--B", "0", "--h-min=-1",
                 "--out", str(tmp_path)]) == 2  # fmt: skip
    assert "--h-min" in capsys.readouterr().err


def test_the_skinless_fold_is_located_with_the_index_flip():
    """Coarse mesh (h_min = 1e-3 L_s, ~4k unknowns): the continuation stops at the
    located loading fold, whose t_Delta is within the search's tolerance and whose
    index goes 0 -> 1 (the points before it are stable, the one after not)."""
    br = strip.follow_strip(0.0, h_min=1e-3, h_max=0.5 / 9, stop_at_fold=True,
                           keep_restart=False)  # fmt: skip
    assert br.message == "loading fold reached", br.message
    (fold,) = [e for e in br.events if e["kind"] == "fold"]
    assert fold["located"] is True
    assert abs(fold["t_Delta"]) <= fold["t_Delta_tol"]
    assert fold["index_sides"] == [0, 1]
    i = fold["point_index"]
    assert all(p.index == 0 for p in br.points[: i - 1])
    an = strip.analyse_branch(br)
    assert an["loading_fold"]["Delta"] == br.points[i].delta
    # Delta is smallest at the fold among the points around it
    d = br.column("delta")
    assert d[i] <= d[: i + 1].min() + 1e-12
