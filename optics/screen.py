"""Irradiance on the screen line: pair deposition (default) and hit histograms.

Pair deposition: two adjacent rays that followed the same path land at ``x_a`` and
``x_b``; the power ``P`` launched between them is spread uniformly over the screen
interval, density ``P / |x_b - x_a|``. The power falling in camera pixel
``[e_j, e_{j+1}]`` is the exact overlap
``P |[x_a, x_b] ∩ [e_j, e_{j+1}]| / |x_b - x_a|``
(partial end pixels directly, interior pixels through a cumulative sum), so the only
error is the linearisation of the ray map between the two rays: O(N⁻²) for N rays on a
smooth map. A histogram puts each ray's whole power in the pixel it hits: O(N⁻¹).

Irradiance = pixel power / pixel width, in the profile's intensity unit when powers
are in intensity·mm; its integral over x is the power that reached the raster.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr

from optics.errors import OpticsInputError


def pixel_edges(
    x_edges_mm: object | None = None,
    x_range: tuple[float, float, int] | None = None,
) -> np.ndarray:
    """Pixel edges from explicit edges, or from ``(x_min, x_max, n_pixels)``."""
    if x_edges_mm is not None and x_range is not None:
        raise OpticsInputError("give either x_edges_mm or x_range, not both")
    if x_edges_mm is not None:
        e = np.asarray(x_edges_mm, dtype=float).reshape(-1)
        if e.size < 2 or not np.all(np.isfinite(e)) or np.any(np.diff(e) <= 0):
            raise OpticsInputError(
                "x_edges_mm must be at least 2 finite, strictly increasing values"
            )
        return e
    if x_range is None:
        raise OpticsInputError("give x_edges_mm or x_range = (x_min, x_max, n_pixels)")
    try:
        x0, x1, npx = float(x_range[0]), float(x_range[1]), int(x_range[2])
    except (TypeError, ValueError, IndexError) as exc:
        raise OpticsInputError(
            f"x_range must be (x_min, x_max, n_pixels), got {x_range!r}"
        ) from exc
    if not (np.isfinite(x0) and np.isfinite(x1) and x1 > x0 and npx >= 1):
        raise OpticsInputError(
            f"x_range must have x_min < x_max and n_pixels >= 1, got {x_range!r}"
        )
    return np.linspace(x0, x1, npx + 1)


def deposit_pairs(
    xa: np.ndarray, xb: np.ndarray, power: np.ndarray, edges: np.ndarray
) -> np.ndarray:
    """Pixel powers of uniform deposits of ``power[k]`` over ``[xa[k], xb[k]]``
    (either order); power outside the edges is dropped."""
    xa, xb, power = (np.asarray(v, dtype=float).reshape(-1) for v in (xa, xb, power))
    npx = len(edges) - 1
    out = np.zeros(npx)
    if len(xa) == 0:
        return out
    lo = np.minimum(xa, xb)
    hi = np.maximum(xa, xb)
    ilo = np.searchsorted(edges, lo, side="right") - 1
    ihi = np.searchsorted(edges, hi, side="right") - 1
    same = ilo == ihi
    # whole deposit inside one pixel (or a zero-width deposit): exact, no division
    m = same & (ilo >= 0) & (ilo < npx)
    np.add.at(out, ilo[m], power[m])
    sp = ~same
    if np.any(sp):
        lo, hi, ilo, ihi, pw = lo[sp], hi[sp], ilo[sp], ihi[sp], power[sp]
        rho = pw / (hi - lo)
        a = ilo >= 0
        np.add.at(out, ilo[a], rho[a] * (edges[ilo[a] + 1] - lo[a]))
        b = ihi < npx
        np.add.at(out, ihi[b], rho[b] * (hi[b] - edges[ihi[b]]))
        first = np.clip(ilo + 1, 0, npx)
        last = np.clip(ihi, 0, npx)  # exclusive
        full = last > first
        diff = np.zeros(npx + 1)
        np.add.at(diff, first[full], rho[full])
        np.add.at(diff, last[full], -rho[full])
        out += np.cumsum(diff[:-1]) * np.diff(edges)
    return out


def deposit_points(x: np.ndarray, power: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Pixel powers of point deposits (a hit histogram)."""
    x = np.asarray(x, dtype=float).reshape(-1)
    power = np.asarray(power, dtype=float).reshape(-1)
    npx = len(edges) - 1
    i = np.searchsorted(edges, x, side="right") - 1
    m = (i >= 0) & (i < npx)
    return np.bincount(i[m], weights=power[m], minlength=npx).astype(float)


def gaussian_blur(
    irradiance: np.ndarray, edges: np.ndarray, blur_mm: float
) -> np.ndarray:
    """Blur a raster on uniform pixels by a Gaussian of standard deviation
    ``blur_mm``: kernel weights ``Φ((m + ½)Δ/σ) - Φ((m - ½)Δ/σ)``, normalised, zero
    outside the raster (light blurred beyond the ends is lost)."""
    blur_mm = float(blur_mm)
    if blur_mm < 0 or not np.isfinite(blur_mm):
        raise OpticsInputError(f"blur_mm must be >= 0, got {blur_mm}")
    if blur_mm == 0:
        return np.asarray(irradiance, dtype=float).copy()
    w = np.diff(edges)
    if not np.allclose(w, w[0], rtol=1e-9, atol=0):
        raise OpticsInputError("blur needs uniform pixels (equally spaced x edges)")
    dx = w[0]
    half = int(np.ceil(6 * blur_mm / dx))
    m = np.arange(-half, half + 1)
    k = ndtr((m + 0.5) * dx / blur_mm) - ndtr((m - 0.5) * dx / blur_mm)
    k /= k.sum()
    irr = np.asarray(irradiance, dtype=float)
    full = np.convolve(irr, k, mode="full")
    return full[half : half + len(irr)]
