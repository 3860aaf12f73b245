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
