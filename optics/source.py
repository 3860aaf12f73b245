"""The light source: a laser sheet with a measured transverse profile I0(x), sampled
as an ordered fan of parallel rays travelling toward -y.

The profile is interpolated monotonically (PCHIP: no overshoot, so a non-negative
profile stays non-negative) between its samples and is zero outside them. Rays sit at
``N`` equally spaced abscissae ``x_0 < ... < x_{N-1}`` spanning the samples; interval
``k`` between rays ``k`` and ``k+1`` carries the exact power of the interpolant,

    Π_k = ∫_{x_k}^{x_{k+1}} I0(x) dx,

so the launched power ``Σ Π_k = ∫ I0 dx`` holds to rounding whatever ``N``. Units: x
in mm (relative to the sheet centre in the file), I0 in the file's intensity unit, power
in intensity·mm (per unit sheet length).
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.interpolate import PchipInterpolator

from optics.errors import OpticsInputError


@dataclass(frozen=True)
class LaserProfile:
    """A validated transverse profile: strictly increasing ``x_mm``, ``intensity >= 0``
    with a positive integral."""

    x_mm: np.ndarray
    intensity: np.ndarray
    source: str = "profile"

    def interpolant(self) -> PchipInterpolator:
        return self._pchip

    @cached_property
    def _pchip(self) -> PchipInterpolator:
        return PchipInterpolator(self.x_mm, self.intensity, extrapolate=False)

    @cached_property
    def antiderivative(self):
        """∫_{x_0}^x I0 of the interpolant (a PPoly, nan outside the samples)."""
        return self._pchip.antiderivative()

    def __call__(self, x: np.ndarray) -> np.ndarray:
        v = self.interpolant()(np.asarray(x, dtype=float))
        return np.nan_to_num(v, nan=0.0)

    @property
    def power(self) -> float:
        """∫ I0 dx of the interpolant (intensity·mm)."""
        f = self.interpolant()
        return float(f.integrate(self.x_mm[0], self.x_mm[-1]))


def make_profile(
    x_mm: object, intensity: object, source: str = "profile"
) -> LaserProfile:
    """Validate a profile given as arrays (any order; duplicates of x are an error).

    Raises :class:`OpticsInputError` naming ``source`` for empty, non-finite or
    negative data, repeated abscissae, or a profile with no power.
    """
    try:
        x = np.asarray(x_mm, dtype=float).reshape(-1)
        y = np.asarray(intensity, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise OpticsInputError(
            f"{source}: profile values are not numbers ({exc})"
        ) from exc
    if x.shape != y.shape:
        raise OpticsInputError(
            f"{source}: x_mm has {x.size} values but intensity has {y.size}"
        )
    if x.size < 2:
        raise OpticsInputError(
            f"{source}: the laser profile needs at least 2 samples, got {x.size}"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        i = int(np.argmax(~(np.isfinite(x) & np.isfinite(y))))
        raise OpticsInputError(
            f"{source}: sample {i} is not finite (x_mm={x[i]}, intensity={y[i]})"
        )
    if np.any(y < 0):
        i = int(np.argmax(y < 0))
        raise OpticsInputError(
            f"{source}: intensity must be >= 0, sample {i} has intensity {y[i]} at "
            f"x_mm = {x[i]}"
        )
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    if np.any(np.diff(x) == 0):
        i = int(np.argmax(np.diff(x) == 0))
        raise OpticsInputError(
            f"{source}: x_mm = {x[i]} appears twice; abscissae must be distinct"
        )
    prof = LaserProfile(x, y, source)
    if not prof.power > 0:
        raise OpticsInputError(
            f"{source}: the profile has no power (all intensities 0)"
        )
    return prof


def read_profile(path: str | os.PathLike[str]) -> LaserProfile:
    """Read a ``x_mm,intensity`` CSV (header required, any grid, any order)."""
    name = str(path)
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise OpticsInputError(
            f"{name}: cannot read the laser profile ({exc})"
        ) from exc
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise OpticsInputError(f"{name}: the laser profile file is empty")
    header = [c.strip() for c in rows[0]]
    if header[:2] != ["x_mm", "intensity"]:
        raise OpticsInputError(
            f"{name}: expected the header 'x_mm,intensity', found {','.join(header)!r}"
        )
    xs, ys = [], []
    for k, r in enumerate(rows[1:], start=2):
        if len(r) < 2:
            raise OpticsInputError(
                f"{name}: line {k} has {len(r)} field(s), expected 2"
            )
        try:
            xs.append(float(r[0]))
            ys.append(float(r[1]))
        except ValueError as exc:
            raise OpticsInputError(f"{name}: line {k} is not numeric: {r}") from exc
    if not xs:
        raise OpticsInputError(f"{name}: the laser profile has a header but no samples")
    return make_profile(xs, ys, name)


@dataclass(frozen=True)
class RayFan:
    """An ordered fan of parallel rays: abscissae ``x`` (mm, scene frame), launch
    height ``y0``, interval powers ``interval_power`` (N - 1,), per-ray powers
    ``ray_power = ½ (Π_{k-1} + Π_k)`` (N,), direction (0, -1)."""

    x: np.ndarray
    y0: float
    interval_power: np.ndarray
    ray_power: np.ndarray

    @property
    def origins(self) -> np.ndarray:
        return np.column_stack([self.x, np.full(len(self.x), self.y0)])

    @property
    def directions(self) -> np.ndarray:
        return np.tile([0.0, -1.0], (len(self.x), 1))

    @property
    def power(self) -> float:
        return float(self.interval_power.sum())


def ray_fan(
    profile: LaserProfile,
    n_rays: int,
    y0: float,
    center_mm: float = 0.0,
    sampling: str = "uniform",
) -> RayFan:
    """``n_rays`` rays across the profile's support, shifted by ``center_mm``, starting
    at height ``y0`` and travelling toward -y: equally spaced (``"uniform"``) or
    denser where the profile is bright (``"power"``, equal steps of half the
    normalised abscissa plus half the normalised cumulative power)."""
    n_rays = int(n_rays)
    if n_rays < 2:
        raise OpticsInputError(f"n_rays must be >= 2, got {n_rays}")
    if sampling not in ("uniform", "power"):
        raise OpticsInputError(
            f"sampling must be 'uniform' or 'power', got {sampling!r}"
        )
    x0, x1 = profile.x_mm[0], profile.x_mm[-1]
    if sampling == "uniform":
        xr = np.linspace(x0, x1, n_rays)
    else:
        # equal steps of G(x) = ½ (x - x0)/(x1 - x0) + ½ ∫I0/∫I0: half the rays
        # follow the power, half stay uniform so the dim tails keep their rays
        grid = np.linspace(x0, x1, 16 * n_rays + 1)
        cum = profile.antiderivative(grid)
        cum = np.nan_to_num(cum - cum[0], nan=0.0)
        g = 0.5 * (grid - x0) / (x1 - x0) + 0.5 * cum / cum[-1]
        g = np.maximum.accumulate(g)
        xr = np.interp(np.linspace(0.0, 1.0, n_rays), g, grid)
        xr[0], xr[-1] = x0, x1
    return fan_at(profile, xr, y0, center_mm)


def fan_at(
    profile: LaserProfile, x_rel_mm: np.ndarray, y0: float, center_mm: float = 0.0
) -> RayFan:
    """A fan at given increasing abscissae (relative to the sheet centre), with the
    exact interval powers of the interpolated profile."""
    xr = np.asarray(x_rel_mm, dtype=float)
    if xr.ndim != 1 or len(xr) < 2 or np.any(np.diff(xr) <= 0):
        raise OpticsInputError("fan abscissae must be >= 2 strictly increasing values")
    anti = profile.antiderivative
    lo, hi = profile.x_mm[0], profile.x_mm[-1]
    cum = np.nan_to_num(anti(np.clip(xr, lo, hi)), nan=0.0)
    pi = np.clip(np.diff(cum), 0.0, None)  # rounding only: the interpolant is >= 0
    ray_p = 0.5 * (np.r_[0.0, pi] + np.r_[pi, 0.0])
    return RayFan(xr + float(center_mm), float(y0), pi, ray_p)
