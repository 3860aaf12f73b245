"""Fresnel power coefficients at a planar interface between indices n1 and n2.

With cos θi the incidence cosine and cos θt = sqrt(1 - (n1/n2)² sin² θi):

    r_s = (n1 cos θi - n2 cos θt) / (n1 cos θi + n2 cos θt),   R_s = r_s²
    r_p = (n2 cos θi - n1 cos θt) / (n2 cos θi + n1 cos θt),   R_p = r_p²
    t_s = 2 n1 cos θi / (n1 cos θi + n2 cos θt),  T_s = (n2 cos θt)/(n1 cos θi) t_s²
    t_p = 2 n1 cos θi / (n2 cos θi + n1 cos θt),  T_p = (n2 cos θt)/(n1 cos θi) t_p²

(s: electric field normal to the plane of incidence, here along the bending axis z).
Past the critical angle R = 1, T = 0. Unpolarised light averages s and p.
"""

from __future__ import annotations

import numpy as np

from optics.errors import OpticsInputError

POLARISATIONS = ("s", "p", "unpolarized")


def check_polarisation(fresnel: str | None) -> str | None:
    """Validate a ``fresnel`` option: None (off), "s", "p" or "unpolarized"."""
    if fresnel is None:
        return None
    if fresnel == "unpolarised":
        return "unpolarized"
    if fresnel not in POLARISATIONS:
        raise OpticsInputError(
            f"fresnel = {fresnel!r} is not one of None, 's', 'p', 'unpolarized'"
        )
    return fresnel


def amplitude_coefficients(
    n1: np.ndarray, n2: np.ndarray, cos_i: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(r_s, r_p, t_s, t_p, cos_t) below the critical angle (see module docstring)."""
    n1, n2, cos_i = np.broadcast_arrays(
        np.asarray(n1, float), np.asarray(n2, float), np.asarray(cos_i, float)
    )
    sin2_t = (n1 / n2) ** 2 * (1.0 - cos_i**2)
    cos_t = np.sqrt(np.clip(1.0 - sin2_t, 0.0, None))
    a = n1 * cos_i
    b = n2 * cos_t
    c = n2 * cos_i
    e = n1 * cos_t
    return (a - b) / (a + b), (c - e) / (c + e), 2 * a / (a + b), 2 * a / (c + e), cos_t


def reflectance(
    n1: np.ndarray, n2: np.ndarray, cos_i: np.ndarray, polarisation: str
) -> np.ndarray:
    """Power reflectance R (1 past the critical angle); T = 1 - R."""
    n1, n2, cos_i = np.broadcast_arrays(
        np.asarray(n1, float), np.asarray(n2, float), np.asarray(cos_i, float)
    )
    tir = (n1 / n2) ** 2 * (1.0 - cos_i**2) >= 1.0
    rs, rp, _, _, _ = amplitude_coefficients(n1, n2, cos_i)
    if polarisation == "s":
        R = rs**2
    elif polarisation == "p":
        R = rp**2
    else:
        R = 0.5 * (rs**2 + rp**2)
    return np.where(tir, 1.0, R)


def transmittance_pair(
    n1: np.ndarray, n2: np.ndarray, cos_i: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(T_s, T_p) from the amplitude coefficients (energy flux ratio)."""
    rs, rp, ts, tp, cos_t = amplitude_coefficients(n1, n2, cos_i)
    ratio = (np.asarray(n2) * cos_t) / (np.asarray(n1) * np.asarray(cos_i))
    return ratio * ts**2, ratio * tp**2


def thin_gap_reflectance(
    n_body: np.ndarray, n_gap: np.ndarray, cos_i: np.ndarray, polarisation: str
) -> np.ndarray:
    """Reflectance of a thin gap of index ``n_gap`` in a body of index ``n_body``
    summed incoherently over multiple reflections: with one-face reflectance R,
    R_gap = 2R / (1 + R) (T_gap = (1 - R)/(1 + R)); 1 past the critical angle."""
    if polarisation == "unpolarized":
        return 0.5 * (
            thin_gap_reflectance(n_body, n_gap, cos_i, "s")
            + thin_gap_reflectance(n_body, n_gap, cos_i, "p")
        )
    R = reflectance(n_body, n_gap, cos_i, polarisation)
    return np.where(R >= 1.0, 1.0, 2 * R / (1 + R))
