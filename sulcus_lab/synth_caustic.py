"""Digital twin, optics: the laser sheet and an analytic caustic model.

Used when no ray-traced rasters are given, so the twin works alone. Screen coordinate
x (mm) relative to the sheet centre ``c``.

Laser sheet (measured profile, any positive scale)::

    I0(x) = exp(-0.5 * |x / a|**p)              (super-Gaussian, p = 2 is a Gaussian)

Smooth state: the curved bottom of the slab is a cylindrical lens; past its focus the
sheet reaches the screen broadened by a magnification M > 1 (power conserved)::

    B(x) = I0((x - c) / M) / M

Sulcus state with shadow half-width w (mm, growing with the sulcus): the fold deflects
the light that hits it sideways, so a dark shadow forms where it would have landed and
that power lands in two bright peaks at ``c ± (w + q)``::

    S(x)  = exp(-((x - c) / w)**4)                         (shadow mask)
    P_r   = integral of B(x) S(x) dx                        (power removed)
    I(x)  = B(x) (1 - S(x)) + P_r/2 [G(x; c - w - q, q) + G(x; c + w + q, q)]

with G a unit-area Gaussian of standard deviation ``q = peak_fraction * w + q0``. The
total power equals that of B for every w, and I = B at w = 0 (a sulcus that vanishes
continuously leaves no trace).

Shadow size against gap: ``w(g) = max(w_min, w_formation * sqrt((g_v - g) / (g_v -
g_f)))`` for ``g <= g_v`` (g_v the vanishing gap, g_f the loading fold gap), else 0. The
floor w_min keeps the shadow of a vanishing sulcus resolvable by the camera up to the
vanishing gap: a shadow below the camera's resolution would make the truth's shadow
flags unknowable from the record (the real one shrinks continuously to nothing).
Along the sheet (z, across the sample's width W) the sulcus tapers to an almond:
``w(g, z) = w(g) * sqrt(max(0, 1 - (2 z / W_s)**2))`` with ``W_s`` = ``almond_fraction``
* W.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CausticModel:
    """Parameters of the analytic caustic (lengths in mm on the screen)."""

    sheet_half_width_mm: float = 0.45  # a
    sheet_power: float = 2.5  # p
    magnification: float = 2.2  # M
    center_mm: float = 0.0  # c
    w_formation_mm: float = 1.2
    w_min_mm: float = 0.45
    peak_fraction: float = 0.25
    peak_min_mm: float = 0.08
    almond_fraction: float = 0.9

    def laser(self, x_mm: np.ndarray) -> np.ndarray:
        """I0(x), x relative to the sheet centre."""
        a, p = self.sheet_half_width_mm, self.sheet_power
        return np.exp(-0.5 * np.abs(np.asarray(x_mm) / a) ** p)

    def shadow_half_width(
        self, gap_mm: float, fold_gap_mm: float, vanishing_gap_mm: float
    ) -> float:
        """w(g) of a sulcus present at gap ``gap_mm`` (0 above g_v: the sulcus exists
        up to and including g_v, as in :func:`sulcus_lab.mapping.map_steps`)."""
        if gap_mm > vanishing_gap_mm:
            return 0.0
        return max(
            self.w_min_mm,
            self.w_formation_mm
            * float(
                np.sqrt((vanishing_gap_mm - gap_mm) / (vanishing_gap_mm - fold_gap_mm))
            ),
        )

    def almond(self, z_mm: np.ndarray, width_mm: float) -> np.ndarray:
        """Taper factor along the sulcus, 1 at mid-width, 0 beyond the almond's tips."""
        ws = self.almond_fraction * width_mm
        return np.sqrt(np.clip(1 - (2 * np.asarray(z_mm) / ws) ** 2, 0, None))

    def irradiance(self, x_mm: np.ndarray, w_mm: np.ndarray | float) -> np.ndarray:
        """I(x) for shadow half-width ``w_mm`` (scalar or broadcastable to x)."""
        x = np.asarray(x_mm, dtype=float)
        w = np.broadcast_to(np.asarray(w_mm, dtype=float), x.shape)
        m = self.magnification
        xc = x - self.center_mm
        base = self.laser(xc / m) / m
        out = base.copy()
        on = w > 0
        if np.any(on):
            wo = w[on]
            s = np.exp(-((xc[on] / wo) ** 4))
            removed = self._removed_power(wo)
            q = self.peak_fraction * wo + self.peak_min_mm
            peaks = (
                np.exp(-0.5 * ((xc[on] + wo + q) / q) ** 2)
                + np.exp(-0.5 * ((xc[on] - wo - q) / q) ** 2)
            ) / (q * np.sqrt(2 * np.pi))
            out[on] = base[on] * (1 - s) + 0.5 * removed * peaks
        return out

    def _removed_power(self, w: np.ndarray) -> np.ndarray:
        """P_r(w), interpolated in a table over [0, 10 w_formation] (see _power_table;
        P_r is smooth in w, the table's relative error is below 1e-5)."""
        wmax = max(10.0 * self.w_formation_mm, float(w.max()))
        table_w, table = _power_table(self, wmax)
        return np.interp(w, table_w, table)

    def peak_smooth(self) -> float:
        """Largest irradiance of the smooth state (used to normalize exposures)."""
        return _peak_smooth(self)


@functools.cache
def _power_table(model: CausticModel, wmax: float) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature of B(x) S(x) on a fine x grid at 513 values of w in (0, wmax]."""
    table_w = np.linspace(0.0, wmax, 513)[1:]
    xs = np.linspace(-6.0, 6.0, 2001)[:, None] * table_w[None, :]
    m = model.magnification
    vals = model.laser(xs / m) / m * np.exp(-((xs / table_w) ** 4))
    table = np.trapezoid(vals, xs, axis=0)
    return np.r_[0.0, table_w], np.r_[0.0, table]


@functools.cache
def _peak_smooth(model: CausticModel) -> float:
    x = model.center_mm + np.linspace(-5, 5, 4001) * model.sheet_half_width_mm
    return float(model.irradiance(x, 0.0).max())


def laser_profile_samples(
    model: CausticModel, rng: np.random.Generator, n: int = 56, noise: float = 0.02
) -> tuple[np.ndarray, np.ndarray]:
    """A measured laser profile: an irregular grid over ±3.5 a, relative intensity on
    an arbitrary scale with multiplicative noise (x relative to the sheet centre)."""
    a = model.sheet_half_width_mm
    x = np.sort(rng.uniform(-3.5 * a, 3.5 * a, n))
    scale = rng.uniform(2.0, 200.0)
    i = scale * (model.laser(x) * (1 + noise * rng.standard_normal(n)) + 1e-3)
    return x, np.clip(i, 1e-6 * scale, None)
