"""Digital twin, cameras: render screen irradiance into recorded frames and write them.

Pixel (u, v) sees the screen point with coordinates along and across the raster line
(``e`` = unit vector from its first to its second end point, ``n`` = e rotated by
+90°)::

    x_mm = ((u, v) - axis_px) . e * mm_per_px
    z_mm = ((u, v) - axis_px) . n * mm_per_px

(``axis_px`` lies on the line, so this is the format's signed distance along the line).

Camera model, in linear counts of a sensor whose full well is ``saturation_level``::

    E   = exposure * I(x, z) * A(z) + dark           (A: soft top-hat over the width)
    E_b = GaussianBlur(E, blur_px)                    (optics + sensor MTF)
    E_n = E_b + N(0, read_noise**2 + shot_noise**2 * E_b)
    rec = saturation_level * clip(E_n / saturation_level, 0, 1) ** (1 / gamma)

rounded to the bit depth; 8-bit records are written as AVI (MJPG or FFV1), 16-bit ones
as a folder of PNG files. The colour channel that holds the signal is ``channel``
("luminance": grey in all three channels; "green": others at 10 %).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from sulcus_lab.errors import PipelineInputError


@dataclass(frozen=True)
class CameraModel:
    """A camera looking at the screen (or, for the high-speed record, at the sample)."""

    width_px: int = 320
    height_px: int = 240
    mm_per_px: float = 0.15
    axis_px: tuple[float, float] = (160.0, 120.0)
    tilt_deg: float = 0.0
    line_tilt_deg: float = 0.0  # raster line drawn this far off the screen's x axis
    line_half_length_px: float = 140.0
    exposure: float = 0.8
    dark: float = 0.07
    blur_px: float = 1.0
    read_noise: float = 0.012
    shot_noise: float = 0.02
    gamma: float = 1.0
    bit_depth: int = 8
    saturation_level: int = 255
    codec: str = "MJPG"
    channel: str = "luminance"

    def raster_line_px(self) -> list[list[int]]:
        """Integer end points of the raster line through ``axis_px`` at ``tilt_deg +
        line_tilt_deg``, inside the image."""
        e = self.direction(self.tilt_deg + self.line_tilt_deg)
        au, av = self.axis_px
        ends = []
        for sign in (-1, 1):
            u = au + sign * self.line_half_length_px * e[0]
            v = av + sign * self.line_half_length_px * e[1]
            ends.append([int(round(u)), int(round(v))])
        for u, v in ends:
            if not (0 <= u <= self.width_px - 1 and 0 <= v <= self.height_px - 1):
                raise PipelineInputError(
                    f"camera: raster line end point {[u, v]} lies outside the "
                    f"{self.width_px}x{self.height_px} image; shorten "
                    "line_half_length_px or reduce tilt_deg."
                )
        return ends

    def direction(self, deg: float | None = None) -> np.ndarray:
        """Unit vector (u, v) at ``deg`` (default ``tilt_deg``) from the image rows."""
        th = np.deg2rad(self.tilt_deg if deg is None else deg)
        return np.array([np.cos(th), np.sin(th)])

    def screen_coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """(x_mm, z_mm) of every pixel, shape (height, width).

        Without ``line_tilt_deg`` x runs along the rounded end points of the raster
        line (the line the toml states); with it, along ``tilt_deg`` (the screen's
        axis), so the line the toml states crosses the screen at ``line_tilt_deg``.
        """
        if self.line_tilt_deg == 0.0:
            (u0, v0), (u1, v1) = self.raster_line_px()
            e = np.array([u1 - u0, v1 - v0], dtype=float)
            e /= np.linalg.norm(e)
        else:
            e = self.direction()
        n = np.array([-e[1], e[0]])
        vv, uu = np.mgrid[0 : self.height_px, 0 : self.width_px].astype(float)
        du = uu - self.axis_px[0]
        dv = vv - self.axis_px[1]
        x = (du * e[0] + dv * e[1]) * self.mm_per_px
        z = (du * n[0] + dv * n[1]) * self.mm_per_px
        return x, z

    def record(self, irradiance: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Linear irradiance image (height, width) -> recorded frame (h, w, 3)."""
        sat = float(self.saturation_level)
        e = (self.exposure * irradiance + self.dark) * sat
        if self.blur_px > 0:
            e = cv2.GaussianBlur(e, (0, 0), self.blur_px)
        noisy = e + rng.standard_normal(e.shape) * np.sqrt(
            (self.read_noise * sat) ** 2
            + self.shot_noise**2 * sat * np.clip(e, 0, None)
        )
        rec = sat * np.clip(noisy / sat, 0, 1) ** (1.0 / self.gamma)
        dtype = np.uint8 if self.bit_depth == 8 else np.uint16
        grey = np.round(rec).astype(dtype)
        if self.channel == "luminance":
            return np.repeat(grey[:, :, None], 3, axis=2)
        if self.channel == "green":
            other = np.round(0.1 * rec).astype(dtype)
            return np.stack([other, grey, other], axis=2)  # BGR
        raise PipelineInputError(
            f"camera: channel {self.channel!r}; the twin writes 'luminance' or 'green'."
        )


def write_record(
    frames: list[np.ndarray], path: Path, camera: CameraModel, fps: float
) -> str:
    """Write frames as ``path`` (.avi, 8-bit) or as a folder ``path`` of PNGs (16-bit).

    Returns the file name to put in experiment.toml (relative to the folder).
    """
    if camera.bit_depth == 16:
        path.mkdir(parents=True, exist_ok=False)
        for k, fr in enumerate(frames):
            name = str(path / f"frame_{k:05d}.png")
            if not cv2.imwrite(name, fr, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
                raise OSError(f"could not write {path / f'frame_{k:05d}.png'}")
        return path.name
    if camera.bit_depth != 8:
        raise PipelineInputError(
            f"camera: bit_depth {camera.bit_depth}; expected 8 (AVI) or 16 (PNG)."
        )
    fourcc = cv2.VideoWriter_fourcc(*camera.codec)
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), fourcc, float(fps), (w, h), True)
    if not writer.isOpened():
        raise PipelineInputError(
            f"camera: OpenCV cannot write codec {camera.codec!r} to {path.name}."
        )
    for fr in frames:
        writer.write(fr)
    writer.release()
    return path.name


def almond_mask(
    x_mm: np.ndarray, z_mm: np.ndarray, length_mm: float, width_mm: float
) -> np.ndarray:
    """Inside a lens-shaped (almond) region centred at the origin, long axis along z:
    ``|x| < (width/2) (1 - (2 z / length)**2)``; area = (2/3) length * width."""
    if length_mm <= 0 or width_mm <= 0:
        return np.zeros(np.shape(x_mm), dtype=bool)
    half = 0.5 * width_mm * (1 - (2 * z_mm / length_mm) ** 2)
    return (np.abs(z_mm) < 0.5 * length_mm) & (np.abs(x_mm) < half)


def highspeed_irradiance(
    x_mm: np.ndarray,
    z_mm: np.ndarray,
    almond_length_mm: float,
    almond_width_mm: float,
    ring_x_mm: float,
    ring_z_mm: float,
    ring_thickness_mm: float,
) -> np.ndarray:
    """Nucleation seen by the high-speed camera: a bright elliptical ring (the caustic
    of the curved slab bottom), a moderately lit interior, and a dark almond (the
    sulcus shadow) of the given length and width at its centre."""
    r = np.sqrt((x_mm / ring_x_mm) ** 2 + (z_mm / ring_z_mm) ** 2)
    ring = np.exp(-0.5 * ((r - 1) * min(ring_x_mm, ring_z_mm) / ring_thickness_mm) ** 2)
    interior = 0.35 * (r < 1)
    img = 0.9 * ring + interior
    dark = almond_mask(x_mm, z_mm, almond_length_mm, almond_width_mm)
    return np.where(dark, 0.03, img)
