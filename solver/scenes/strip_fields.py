"""Fields of one strip state for pictures: the deformed triangulation and the
strain-energy density per element.

The stored (neo-Hookean, plane-strain) energy density of an element is its mean over
the element's quadrature points,

    w_e = sum_q dx_q W(F_q) / sum_q dx_q,   W(F) = 1/2 (|F|^2 - 2)

(units mu0; reference area), F = I + grad u. Positions are x = X + u at the element
vertices (lengths in L_s). The strip is the half X1 >= 0 of a mirror-symmetric body;
:func:`state_picture` mirrors it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from solver import neohookean as nh


def element_energy_density(mp, z: np.ndarray) -> np.ndarray:
    """Mean stored energy density W(F) per element (units mu0), see the module
    docstring; ``mp`` a :class:`solver.mixed.MixedProblem`, ``z`` its full state."""
    q = mp.quadrature_fields(z)
    W = nh.stored_density(q["F"])
    return np.sum(q["dx"] * W, axis=1) / np.sum(q["dx"], axis=1)


def state_picture(prob, w: np.ndarray, mirror: bool = True) -> dict[str, Any]:
    """Deformed vertices ``x`` (n, 2), triangles ``tri`` (m, 3) into them and the
    element energy density ``energy_density`` (m,) of the strip state ``w``
    (a :class:`StripProblem` state: free dofs then multipliers). ``mirror``: append
    the mirror image X1 -> -X1 (the symmetric half is what is solved)."""
    mp = prob.mp
    z = prob.full_z(np.asarray(w, float))
    u, _ = mp.split(z)
    X = mp.node_X(2 * np.arange(mp.n_scalar))
    x = X + u
    tri = np.asarray(mp.ubasis.element_dofs[:3].T)  # P2/P1: vertex dofs first
    e = element_energy_density(mp, z)
    if mirror:
        n = x.shape[0]
        x = np.vstack([x, x * np.array([-1.0, 1.0])])
        tri = np.vstack([tri, tri[:, ::-1] + n])
        e = np.concatenate([e, e])
    return {"x": x, "tri": tri, "energy_density": e}
