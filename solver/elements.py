"""The mixed displacement-pressure element pairs the solver offers.

Each pair is a scalar displacement element (used for both components x1, x2) and a
scalar pressure element from scikit-fem, a default quadrature order and whether the
consistent augmentation (kappa/2) int (J - 1)^2 is switched on.

=============  ============================  =================  =====  ========
name           displacement                  pressure           order  augmented
=============  ============================  =================  =====  ========
p2p1           P2 (Taylor-Hood)              P1 continuous      4      no
p2p1-aug       P2                            P1 continuous      4      yes
p2b-p1dg       P2 + cubic bubble             P1 discontinuous   5      no
p2b-p1dg-aug   P2 + cubic bubble             P1 discontinuous   5      yes
p1p0           P1                            P0                 2      no
=============  ============================  =================  =====  ========

``p1p0`` is kept to demonstrate volumetric locking (it is not inf-sup stable).

Choice of the default, ``p2p1-aug`` with kappa = 10 (benchmarks/solver_core.py, Biot
block, first zero of the constrained Hessian, lam_B = 0.5436890):

* plain ``p2p1`` has a spurious mesh-scale zero at lam = 0.73, 0.83, 0.86 (nx = 2, 4,
  8: earlier on finer meshes); ``p2p1-aug`` with kappa = 1 still at 0.59-0.70;
* ``p2p1-aug`` kappa = 10: the first zero is the Biot mode, errors -1.2e-2, -1.4e-3,
  -1.6e-4, -2.9e-5 (nx = 2, 4, 8, 16); kappa = 100 is spurious-free but 4x less
  accurate;
* ``p2b-p1dg`` is as accurate per refinement on the thin top rows of the Biot mesh,
  but has a spurious zero at lam = 0.656 on square elements (nx = 8), and costs
  more per unknown (many discontinuous pressure dofs); ``p2b-p1dg-aug`` is
  spurious-free and slightly less accurate than ``p2p1-aug`` per second.
"""

from __future__ import annotations

from dataclasses import dataclass

import skfem

from .errors import SolverInputError


@dataclass(frozen=True)
class ElementPair:
    """A displacement/pressure pair (see the module table)."""

    name: str
    displacement: type
    pressure: type
    intorder: int
    augmented: bool
    description: str


PAIRS: dict[str, ElementPair] = {
    p.name: p
    for p in (
        ElementPair(
            "p2p1", skfem.ElementTriP2, skfem.ElementTriP1, 4, False, "Taylor-Hood"
        ),
        ElementPair(
            "p2p1-aug",
            skfem.ElementTriP2,
            skfem.ElementTriP1,
            4,
            True,
            "Taylor-Hood + consistent (kappa/2)(J-1)^2",
        ),
        ElementPair(
            "p2b-p1dg",
            skfem.ElementTriP2B,
            skfem.ElementTriP1DG,
            5,
            False,
            "P2 + cubic bubble / discontinuous P1",
        ),
        ElementPair(
            "p2b-p1dg-aug",
            skfem.ElementTriP2B,
            skfem.ElementTriP1DG,
            5,
            True,
            "P2 + cubic bubble / discontinuous P1 + (kappa/2)(J-1)^2",
        ),
        ElementPair("p1p0", skfem.ElementTriP1, skfem.ElementTriP0, 2, False, "P1/P0"),
    )
}


def get_pair(name: str) -> ElementPair:
    """The pair called ``name``; raise SolverInputError naming the known ones."""
    try:
        return PAIRS[name]
    except KeyError:
        raise SolverInputError(
            f"element: unknown element pair {name!r}; expected one of {sorted(PAIRS)}"
        ) from None
