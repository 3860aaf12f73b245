"""Digital twin, beads: a bead-dusted sample, unfolded after a cycle, with the scar.

The scar runs along the image rows' direction v = z / mm_per_px + v_c (vertical, the
format's default ``scar_direction``); its centre line is ``u_c(z) = u0 + slope * z /
mm_per_px``. Its width (the band free of bead centres, measured along a row: the
convention of the lab's reference sample, see docs/experiment-format.md)::

    w(z) = w_max * max(0, 1 - (z / z_e)**2) ** exponent

with ``z_e = tip_fraction * width_mm / 2``. Bead centres are uniform (Poisson) over the
image, except inside ``|u - u_c(z)| < w(z) / (2 mm_per_px)`` (so the band between the
innermost bead centres is w, and the bare band between bead edges w - 2 r); the beads
plowed out of it pile up in a band of one bead diameter on each side (the number is
conserved). Beads are bright Gaussian spots of
radius ``r_px`` on a darker, unevenly lit background with sensor noise; 8-bit PNG.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class BeadImage:
    width_px: int = 480
    height_px: int = 1120
    mm_per_px: float = 0.025
    bead_radius_px: float = 2.0
    density_per_px2: float = 0.012
    max_width_mm: float = 0.9
    exponent: float = 0.75
    tip_fraction: float = 0.93
    slope: float = 0.0
    noise: float = 6.0


def scar_width_mm(p: BeadImage, z_mm: np.ndarray, sample_width_mm: float) -> np.ndarray:
    """w(z) of the module docstring (mm)."""
    ze = p.tip_fraction * sample_width_mm / 2
    return p.max_width_mm * np.clip(1 - (np.asarray(z_mm) / ze) ** 2, 0, None) ** (
        p.exponent
    )


def render_beads(
    p: BeadImage, sample_width_mm: float, rng: np.random.Generator
) -> tuple[np.ndarray, dict]:
    """The 8-bit image (height, width) and the truth of its scar."""
    h, w = p.height_px, p.width_px
    vc, u0 = (h - 1) / 2, (w - 1) / 2
    n = rng.poisson(p.density_per_px2 * h * w)
    u = rng.uniform(0, w - 1, n)
    v = rng.uniform(0, h - 1, n)
    z = (v - vc) * p.mm_per_px
    uc = u0 + p.slope * z / p.mm_per_px
    half = scar_width_mm(p, z, sample_width_mm) / (2 * p.mm_per_px)
    inside = (np.abs(u - uc) < half) & (half > 0)
    # beads plowed out of the scar pile up just beside it, on the side they were on
    side = np.where(u[inside] >= uc[inside], 1.0, -1.0)
    pile = uc[inside] + side * (
        half[inside] + rng.uniform(0, 2 * p.bead_radius_px, side.size)
    )
    u = np.r_[u[~inside], pile]
    v = np.r_[v[~inside], v[inside]]
    ok = (u >= 0) & (u <= w - 1)
    u, v = u[ok], v[ok]
    spots = np.zeros((h, w), dtype=np.float64)
    # bilinear deposit of each bead, then one blur gives Gaussian spots
    iu, iv = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - iu, v - iv
    for du, dv, wt in (
        (0, 0, (1 - fu) * (1 - fv)),
        (1, 0, fu * (1 - fv)),
        (0, 1, (1 - fu) * fv),
        (1, 1, fu * fv),
    ):
        np.add.at(spots, (np.clip(iv + dv, 0, h - 1), np.clip(iu + du, 0, w - 1)), wt)
    sigma = p.bead_radius_px / 1.5
    spots = cv2.GaussianBlur(spots, (0, 0), sigma) * (2 * np.pi * sigma**2)
    vv, uu = np.mgrid[0:h, 0:w]
    background = 40 + 15 * (uu / w) + 10 * np.cos(np.pi * vv / h)
    img = background + 170 * np.clip(spots, 0, 1.3)
    img = img + p.noise * rng.standard_normal(img.shape)
    img8 = np.clip(np.round(img), 0, 255).astype(np.uint8)
    z_grid = np.round(
        np.arange(-sample_width_mm / 2, sample_width_mm / 2 + 1e-9, 0.5), 6
    )
    truth = {
        "orientation": (
            "the scar is vertical in the image: rows (v) run along the sulcus (z, v = "
            "z/mm_per_px + v_centre), its width is measured along a row (u)"
        ),
        "mm_per_px": p.mm_per_px,
        "v_centre_px": vc,
        "u_centre_px": u0,
        "slope": p.slope,
        "z_mm": z_grid.tolist(),
        "width_mm": np.round(scar_width_mm(p, z_grid, sample_width_mm), 5).tolist(),
        "max_width_mm": p.max_width_mm,
        "n_beads": int(u.size),
    }
    return img8, truth
