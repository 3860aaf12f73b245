"""The bent strip between frictionless plates: Fig. 2 of the paper.

Right half of the slab, X1 in [0, 1/2], X2 in [0, W], W = 1/9 (lengths in L_s,
energies in mu0 L_s^2, forces in mu0 L_s, per unit depth). Energy of the half

    E = 1/2 int (|F|^2 - 2) dA + (B/2) int_Gamma |d^2x/dS^2|^2 dS   under J = 1

(S the REFERENCE arclength of the upper surface Gamma, so the skin is a constant
quadratic form in the nodal positions, :mod:`solver.skin`), with the pressure p the
multiplier of J - 1 (:class:`solver.mixed.MixedProblem`).

Constraints: symmetry u1 = 0 on X1 = 0 and u2 = 0 at X = (0, 0) (removes the vertical
rigid motion only: one dof), both eliminated; self-contact x1 >= 0 on Gamma (X1 > 0)
and plate contact x1 <= Delta/2 on the outer surface (X1 > 0), each with a multiplier
pi >= 0 and complementarity (:mod:`solver.contact`).

Continuation state w = [z_free, pi] (pi for EVERY inequality row, see
:mod:`solver.protocol`); residual

    r_z  = dL/dz + C^T pi (+ spring force),
    r_i  = rhs_i(Delta) - C_i z  (active),   pi_i  (inactive),

Jacobian [[H, C^T], [-C_A; I_I]] factorized by SuperLU.

Loading path into the horseshoe (documented, SI of this project):
1. Rivlin's exact pure bending of the strip to a half angle theta_end (neo-Hookean:
   the traction-free surfaces need lambda_i lambda_o = 1), centred so that X = (0, 0)
   stays at x = (0, 0); plates at Delta_0/2 = the largest x1 of the outer surface
   (touching the leg tips).
2. The end face X1 = 1/2 is tied to its bent position by springs of stiffness k
   (energy k/2 sum |x - x_Rivlin|^2 over its nodes), released geometrically to k = 0
   by Newton with the active set at each k (a dead-load end couple would over-bend).
3. Rough continuation in Delta (decreasing first) through the loading fold, the
   pendant branch and the unloading corner to the self-contacting branch.

Energies and plate force reported for the WHOLE (mirror-symmetric) slab, E = 2 E_half,
so that plate_force = sum of plate multipliers = -dE/dDelta.

Modules: :mod:`.rivlin` (the exact bent state), :mod:`.problem` (the FE problem),
:mod:`.mesh` (mesh rules), :mod:`.horseshoe` (loading path steps 1-2), :mod:`.follow`
(step 3, resume and join, the family driver), :mod:`.analysis` (folds, corners,
barrier samples), :mod:`.extrapolation` (B -> 0 limits), :mod:`.result` (summary).
"""

from __future__ import annotations

from .analysis import (
    analyse_branch,
    fold_and_unloading,
    resample_branch,
    sample_branches,
)
from .branch import StripBranch, StripRestart
from .extrapolation import extrapolate_B
from .follow import (
    follow_strip,
    join_branches,
    resume_strip,
    solve,
)
from .horseshoe import bend_into_horseshoe
from .mesh import (
    QUICK_MESH,
    W_DEFAULT,
    quick_mesh,
    strip_mesh,
)
from .params import StripParams
from .problem import StripProblem
from .result import (
    BIOT_STRAIN,
    FIT_B_MAX,
    T_POINT_STRAIN,
    StripResult,
)
from .rivlin import rivlin_fields, rivlin_radii

__all__ = [
    "BIOT_STRAIN",
    "FIT_B_MAX",
    "QUICK_MESH",
    "StripBranch",
    "StripParams",
    "StripProblem",
    "StripRestart",
    "StripResult",
    "T_POINT_STRAIN",
    "W_DEFAULT",
    "analyse_branch",
    "bend_into_horseshoe",
    "extrapolate_B",
    "fold_and_unloading",
    "join_branches",
    "quick_mesh",
    "resample_branch",
    "resume_strip",
    "rivlin_fields",
    "rivlin_radii",
    "sample_branches",
    "solve",
    "strip_mesh",
    "follow_strip",
]
