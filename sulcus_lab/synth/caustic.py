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

Laser off the slab's axis by ``d = laser_offset_mm`` (on the screen): the sheet is
centred at ``c + d`` while the fold, and so the shadow, stays at ``c``. The light the
fold takes from each side of its axis goes to that side's flank::

    B(x)  = I0((x - c - d) / M) / M
    P_l   = integral over x < c of B S dx,    P_r = integral over x > c of B S dx
    I(x)  = B (1 - S) + P_l G(x; c - w - q, q) + P_r G(x; c + w + q, q)

so one flank is bright and the other dim (d = 0 gives the symmetric form above).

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
    laser_offset_mm: float = 0.0  # d: sheet centre minus shadow centre (screen mm)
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
        up to and including g_v, as in :func:`sulcus_lab.compare.mapping.map_steps`)."""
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
        base = self.laser((xc - self.laser_offset_mm) / m) / m
        out = base.copy()
        on = w > 0
        if np.any(on):
            wo = w[on]
            s = np.exp(-((xc[on] / wo) ** 4))
            left, right = self._removed_sides(wo)
            q = self.peak_fraction * wo + self.peak_min_mm
            norm = q * np.sqrt(2 * np.pi)
            peaks = (
                left * np.exp(-0.5 * ((xc[on] + wo + q) / q) ** 2)
                + right * np.exp(-0.5 * ((xc[on] - wo - q) / q) ** 2)
            ) / norm
            out[on] = base[on] * (1 - s) + peaks
        return out

    def _removed_sides(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(P_l, P_r): the power the fold takes from each side of its axis."""
        if self.laser_offset_mm == 0.0:
            half = 0.5 * self._removed_power(w)
            return half, half
        wmax = max(10.0 * self.w_formation_mm, float(w.max()))
        table_w, left, right = _side_tables(self, wmax)
        return np.interp(w, table_w, left), np.interp(w, table_w, right)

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
def _side_tables(
    model: CausticModel, wmax: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """P_l(w), P_r(w) by quadrature of B(x) S(x) over each half line, x relative to
    the shadow centre, at 513 values of w in (0, wmax]."""
    table_w = np.linspace(0.0, wmax, 513)[1:]
    u = np.linspace(0.0, 6.0, 1001)[:, None] * table_w[None, :]
    m, d = model.magnification, model.laser_offset_mm
    mask = np.exp(-((u / table_w) ** 4))
    right = np.trapezoid(model.laser((u - d) / m) / m * mask, u, axis=0)
    left = np.trapezoid(model.laser((-u - d) / m) / m * mask, u, axis=0)
    return np.r_[0.0, table_w], np.r_[0.0, left], np.r_[0.0, right]


@functools.cache
def _peak_smooth(model: CausticModel) -> float:
    centre = model.center_mm + model.laser_offset_mm
    x = centre + np.linspace(-5, 5, 4001) * model.sheet_half_width_mm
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
