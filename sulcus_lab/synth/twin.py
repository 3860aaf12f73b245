"""A digital twin: a complete, valid experiment folder written from a simulation.

Input is plain data (:class:`SimCurves`): the smooth and sulcus force-gap curves f(g),
f_sulcus(g) (dimensionless plate force per unit depth in mu0 L_s, so that
``force_N = mu0 L_s width f``, see :mod:`sulcus_lab.compare.mapping`), the loading fold
gap and the vanishing gap, and optionally ray-traced caustic rasters per state. The twin
writes ``DIR/`` in the format of ``EXPERIMENT_FORMAT.md`` (experiment.toml,
force.csv[.gz], caustic.avi or caustic/*.png + caustic_frames.csv, laser_profile.csv,
highspeed.avi, beads.png) and ``DIR.truth.json`` beside it with the known answers, in
the keys of ``sample-a.truth.json``.

Every random choice comes from one ``numpy.random.Generator`` seeded by ``seed``; with
``randomize=True`` the instrument parameters themselves (cameras, noise, tilt, rates,
codec, bit depth, protocol) are drawn from the same seed, so many different folders can
be made. Sub-models: :mod:`sulcus_lab.synth.force` (protocol, force log),
:mod:`sulcus_lab.synth.caustic` (laser sheet, analytic caustic),
:mod:`sulcus_lab.synth.video` (camera model, writers),
:mod:`sulcus_lab.synth.beads` (bead image).
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from sulcus_lab.compare.mapping import force_scale_N
from sulcus_lab.errors import PipelineInputError
from sulcus_lab.io.atomic import atomic_dir, atomic_file
from sulcus_lab.synth import formats
from sulcus_lab.synth.beads import BeadImage, render_beads
from sulcus_lab.synth.caustic import CausticModel, laser_profile_samples
from sulcus_lab.synth.force import (
    PlateMotion,
    SimulatedForceLog,
    SulcusEvent,
    make_protocol,
    simulate_force,
    window_jump,
)
from sulcus_lab.synth.sim import SimCurves, default_sim
from sulcus_lab.synth.traced import traced_rasters
from sulcus_lab.synth.video import (
    CameraModel,
    highspeed_irradiance,
    write_record,
)

TRUTH_FORMAT = "sample-truth/1"


@dataclass(frozen=True)
class SynthParams:
    """Everything the twin's instruments and protocol need (units in the names)."""

    name: str = "synthetic twin"
    length_mm: float = 36.0
    width_mm: float = 26.0
    thickness_mm: float = 4.0
    refractive_index: float = 1.41
    shear_modulus_kPa: float = 300.0
    offset_N: float = 0.04
    start_gap_mm: float = 15.8
    min_gap_mm: float = 12.2
    step_mm: float = 0.2
    n_cycles: int = 2
    dwell_s: float = 50.0
    move_s: float = 1.0
    first_rest_s: float = 20.0
    fold_shift_per_cycle_mm: float = 0.15
    rate_hz: float = 100.0
    noise_N: float = 0.006
    drift_N_per_s: float = 0.0
    tau_s: float = 3.0
    relax_fraction: float = 0.25
    jitter_fraction: float = 0.0
    drop_fraction: float = 0.0
    garble_fraction: float = 0.0
    gzip_force: bool = True
    window_s: float = 1.0
    rise_s: float = 0.21
    frame_lead_s: tuple[float, float] = (2.0, 4.0)
    moving_frames: int = 0
    screen_distance_mm: float = 150.0
    camera: CameraModel = field(default_factory=CameraModel)
    caustic: CausticModel = field(default_factory=CausticModel)
    highspeed: CameraModel = field(
        default_factory=lambda: CameraModel(
            width_px=200,
            height_px=180,
            mm_per_px=0.2,
            axis_px=(100.0, 90.0),
            line_half_length_px=90.0,
            codec="MJPG",
        )
    )
    highspeed_fps: float = 50.0
    highspeed_frames: int = 50
    highspeed_lead_s: tuple[float, float] = (0.18, 0.3)
    almond_max_width_mm: float = 2.0
    beads: BeadImage = field(default_factory=BeadImage)
    write_highspeed: bool = True
    write_beads: bool = True
    # a lab's own containers (sulcus_lab.synth.formats): the same frames and samples
    video_format: str = "avi"  # "avi" (PNGs at 16 bit), "tiff", "tiff-folder", "cine"
    force_format: str = "csv"  # "csv", "instron", "zwick"

    @classmethod
    def quick(cls, **changes: object) -> SynthParams:
        """The default lab with short dwells and a 20 Hz force log (for tests and
        ``--quick``), with ``changes`` applied."""
        quick = {"dwell_s": 10.0, "first_rest_s": 8.0, "rate_hz": 20.0, "tau_s": 1.0}
        return cls(**{**quick, **changes})

    @classmethod
    def random(
        cls,
        rng: np.random.Generator,
        quick: bool = False,
        drift: bool = False,
        misalign: bool = False,
    ) -> SynthParams:
        """Draw a different but physically sensible lab: cameras (size, scale, tilt,
        noise, blur, gamma, codec, bit depth), sensor (rate, noise, jitter, dropped
        and garbled rows, and with ``drift`` a sensor drift of up to 2e-6 N/s, which
        a scale-and-offset fit cannot absorb), sample and protocol. ``quick`` keeps
        dwells short, the force rate low and at most 2 cycles (for tests).

        ``misalign`` adds an ordinary lab's misalignments (:func:`misaligned`): the
        laser sheet off the slab's axis (one caustic flank bright, one dim) and the
        raster line off the screen's axis. They are drawn after everything else, so
        the same seed gives the same lab otherwise."""
        camera = _random_camera(rng)
        caustic = _random_caustic(rng, camera)
        step = float(rng.choice([0.1, 0.2, 0.25]))
        width = float(rng.uniform(18.0, 30.0))
        beads = _random_beads(rng, width)
        lab = cls(
            name=f"synthetic twin (random lab {int(rng.integers(1 << 30))})",
            width_mm=width,
            shear_modulus_kPa=float(rng.uniform(150.0, 600.0)),
            offset_N=float(rng.uniform(-0.2, 0.2)),
            step_mm=step,
            n_cycles=int(rng.integers(1, 3 if quick else 4)),
            dwell_s=10.0 if quick else float(rng.uniform(30.0, 90.0)),
            move_s=float(rng.uniform(0.5, 2.0)),
            first_rest_s=8.0 if quick else float(rng.uniform(10.0, 40.0)),
            fold_shift_per_cycle_mm=float(rng.uniform(0.0, 0.2)),
            rate_hz=20.0 if quick else float(rng.choice([50.0, 100.0, 200.0])),
            noise_N=float(rng.uniform(0.002, 0.015)),
            drift_N_per_s=float(rng.uniform(-2e-6, 2e-6)) if drift else 0.0,
            tau_s=1.0 if quick else float(rng.uniform(1.0, 5.0)),
            relax_fraction=float(rng.uniform(0.0, 0.4)),
            jitter_fraction=float(rng.uniform(0.0, 0.3)),
            drop_fraction=float(rng.uniform(0.0, 0.01)),
            garble_fraction=float(rng.uniform(0.0, 0.001)),
            gzip_force=bool(rng.random() < 0.5),
            moving_frames=int(rng.integers(0, 6)),
            camera=camera,
            caustic=caustic,
            highspeed_fps=float(rng.choice([25.0, 50.0, 100.0])),
            beads=beads,
        )
        return misaligned(lab, rng) if misalign else lab

    def validate(self) -> None:
        for name in ("length_mm", "width_mm", "thickness_mm", "dwell_s", "rate_hz"):
            v = getattr(self, name)
            if not v > 0:
                raise PipelineInputError(f"synth: {name} = {v!r}; expected > 0.")
        if self.tau_s > self.dwell_s / 8:
            raise PipelineInputError(
                f"synth: tau_s = {self.tau_s} > dwell_s / 8 = {self.dwell_s / 8}: the "
                "force would not be equilibrated at the end of a dwell."
            )
        if self.jitter_fraction >= 0.5:
            raise PipelineInputError(
                f"synth: jitter_fraction = {self.jitter_fraction}; expected < 0.5 so "
                "that time_s stays strictly increasing."
            )
        if self.dwell_s < 2 * self.window_s + self.frame_lead_s[1] + 2 * self.rise_s:
            raise PipelineInputError(
                f"synth: dwell_s = {self.dwell_s} is too short for the frame lead "
                f"{self.frame_lead_s[1]} s and two force windows of {self.window_s} s."
            )


#: Largest laser offset (screen mm) and raster-line tilt (degrees) of a misaligned lab.
def protocol_around(sim: SimCurves, params: SynthParams, margin_steps: int = 3) -> dict:
    """Start and lowest gaps of a twin's protocol bracketing a diagram's hysteresis.

    The lab's protocol (``params``) is kept when it lies inside the diagram's gap
    range and brackets its loading fold and vanishing gap; otherwise (another slab's
    diagram has other gaps) it runs from ``margin_steps`` plate steps below the fold
    to as many above the vanishing gap, inside the range."""
    lo, hi = float(sim.gap_mm.min()), float(sim.gap_mm.max())
    step_mm = params.step_mm
    if (
        lo <= params.min_gap_mm < sim.fold_gap_mm
        and sim.vanishing_gap_mm < params.start_gap_mm <= hi
    ):
        return {}
    top = min(hi, sim.vanishing_gap_mm + margin_steps * step_mm)
    bottom = max(lo, sim.fold_gap_mm - margin_steps * step_mm)
    n = int(np.floor((top - bottom) / step_mm + 1e-9))
    return {"start_gap_mm": round(bottom + n * step_mm, 6),
            "min_gap_mm": round(bottom, 6)}  # fmt: skip


def _random_camera(rng: np.random.Generator) -> CameraModel:
    """A caustic camera drawn from ``rng`` (size, scale, axis, tilt, noise, blur,
    gamma, bit depth, codec, channel; see :meth:`SynthParams.random`)."""
    w_px = int(rng.integers(240, 400))
    h_px = int(rng.integers(160, 300))
    tilt = float(rng.uniform(-8, 8))
    half_len = 0.42 * w_px
    bit16 = bool(rng.random() < 0.3)
    sat = int(rng.choice([4095, 65535])) if bit16 else 255
    return CameraModel(
        width_px=w_px,
        height_px=h_px,
        mm_per_px=float(rng.uniform(0.08, 0.2)),
        axis_px=(
            float(round(w_px / 2 + rng.uniform(-10, 10))),
            float(round(h_px / 2 + rng.uniform(-10, 10))),
        ),
        tilt_deg=tilt,
        line_half_length_px=half_len,
        exposure=float(rng.uniform(0.5, 1.1)),
        dark=float(rng.uniform(0.02, 0.1)),
        blur_px=float(rng.uniform(0.5, 2.0)),
        read_noise=float(rng.uniform(0.004, 0.02)),
        shot_noise=float(rng.uniform(0.005, 0.03)),
        gamma=float(rng.choice([1.0, 1.0, 2.2, 1.8])),
        bit_depth=16 if bit16 else 8,
        saturation_level=sat,
        codec=str(rng.choice(["MJPG", "FFV1"])),
        channel=str(rng.choice(["luminance", "green"])),
    )


def _random_caustic(rng: np.random.Generator, camera: CameraModel) -> CausticModel:
    """A laser sheet and caustic drawn from ``rng``, its narrowest shadow
    resolvable by ``camera``."""
    return CausticModel(
        sheet_half_width_mm=float(rng.uniform(0.3, 0.7)),
        sheet_power=float(rng.uniform(2.0, 4.0)),
        magnification=float(rng.uniform(1.6, 3.0)),
        center_mm=float(rng.uniform(-0.5, 0.5)),
        w_formation_mm=float(rng.uniform(0.8, 1.8)),
        # resolvable to the end: a few pixels plus the blur
        w_min_mm=max(0.45, (2.0 + camera.blur_px) * camera.mm_per_px),
    )


def _random_beads(rng: np.random.Generator, width_mm: float) -> BeadImage:
    """A bead image drawn from ``rng`` covering a slab ``width_mm`` wide."""
    bead_mpp = float(rng.uniform(0.02, 0.03))
    return BeadImage(
        width_px=int(rng.integers(300, 520)),
        height_px=int(np.ceil(width_mm / bead_mpp)) + int(rng.integers(20, 100)),
        mm_per_px=bead_mpp,
        bead_radius_px=float(rng.uniform(1.5, 3.0)),
        density_per_px2=float(rng.uniform(0.006, 0.015)),
        max_width_mm=float(rng.uniform(0.5, 1.4)),
        slope=float(rng.uniform(-0.03, 0.03)),
    )


MAX_LASER_OFFSET_MM = 1.0
MAX_LINE_TILT_DEG = 5.0


def misaligned(p: SynthParams, rng: np.random.Generator) -> SynthParams:
    """``p`` with the laser sheet off the slab's axis and the raster line tilted.

    The offset ``d`` (screen mm, :class:`~sulcus_lab.synth.caustic.CausticModel`) is
    uniform in ``+-min(1 mm, 1.5 a M)``, ``a M`` the sheet's half-width on the screen:
    at the bound the fold still gets 8 % (sheet_power 4) to 32 % (sheet_power 2) of
    the sheet's peak light (a sheet that misses the fold shows no shadow at all,
    whatever the truth says). The raster line is drawn up to ``+-5`` degrees off the
    screen's x axis (:class:`~sulcus_lab.synth.video.CameraModel` ``line_tilt_deg``).
    """
    cm = p.caustic
    reach = min(MAX_LASER_OFFSET_MM, 1.5 * cm.sheet_half_width_mm * cm.magnification)
    offset = float(rng.uniform(-reach, reach))
    tilt = float(rng.uniform(-MAX_LINE_TILT_DEG, MAX_LINE_TILT_DEG))
    return dataclasses.replace(
        p,
        caustic=dataclasses.replace(cm, laser_offset_mm=offset),
        camera=dataclasses.replace(p.camera, line_tilt_deg=tilt),
    )


# --------------------------------------------------------------------------------------


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def dumps_toml(doc: dict) -> str:
    """Minimal TOML writer for experiment.toml: top-level scalars, then one level of
    tables holding scalars and (nested) lists."""
    lines = [
        f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)
    ]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"]
            lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def _events(p: SynthParams, sim: SimCurves, protocol, rng) -> list[SulcusEvent]:
    """One sulcification per cycle whose loading passes below its fold gap, at a random
    moment of that dwell before the dwell's caustic frame."""
    events = []
    g = protocol.gaps
    for c in range(p.n_cycles):
        fold_c = sim.fold_gap_mm + c * p.fold_shift_per_cycle_mm
        fold_c = min(fold_c, sim.vanishing_gap_mm - 1e-6)
        cand = np.flatnonzero(
            (protocol.cycle == c) & protocol.loading & (g < fold_c - 1e-9)
        )
        cand = cand[cand > 0]
        if cand.size == 0:
            continue
        i = int(cand[0])
        t0 = protocol.t_start[i] + p.window_s + 0.1
        t1 = protocol.t_end[i] - p.frame_lead_s[1] - p.window_s - p.rise_s - 0.1
        t_nuc = float(rng.uniform(t0, max(t1, t0 + 1e-3)))
        # the sulcus vanishes during the first unloading move that crosses g_v
        j = np.flatnonzero(
            (np.arange(g.size) > i) & ~protocol.loading & (g > sim.vanishing_gap_mm)
        )
        j = j[(protocol.cycle[j] == c)] if j.size else j
        if j.size:
            k = int(j[0])
            a, b = protocol.t_end[k - 1], protocol.t_start[k]
            g0, g1 = g[k - 1], g[k]
            u = (sim.vanishing_gap_mm - g0) / (g1 - g0)
            t_van = a + (b - a) * np.arccos(1 - 2 * u) / np.pi
        else:
            t_van = np.inf
        events.append(
            SulcusEvent(
                cycle=c,
                dwell=i,
                gap_mm=float(g[i]),
                t_nucleation_s=t_nuc,
                t_span_s=t_nuc + p.rise_s,
                t_vanish_s=float(t_van),
            )
        )
    return events


def _traced(
    p: SynthParams, sim: SimCurves, events: list[SulcusEvent], schedule: FrameSchedule
) -> dict:
    """The model's light of every state the caustic frames visit
    (:func:`sulcus_lab.synth.traced.traced_rasters`): the twin's laser sheet
    (``I0`` of :class:`~sulcus_lab.synth.caustic.CausticModel`), sample and screen,
    over the caustic camera's field, blurred by one camera pixel."""
    length = sim.length_mm if sim.length_mm is not None else p.length_mm
    if not np.isclose(length, p.length_mm):
        raise PipelineInputError(
            f"synth: the diagram {sim.branches_file} was scaled with L_s = {length} "
            f"mm but the twin's slab is {p.length_mm} mm long."
        )
    cm, cam = p.caustic, p.camera
    x_pix, _ = cam.screen_coordinates()
    a = cm.sheet_half_width_mm
    px = np.linspace(-3.5 * a, 3.5 * a, 241)
    sulcus = [_shadow_at(t, events) is not None for t in schedule.times]
    # the high-speed record of a nucleation shows both states at its gap
    gaps = [*schedule.gaps, *[e.gap_mm for e in events], *[e.gap_mm for e in events]]
    sulcus += [False] * len(events) + [True] * len(events)
    hs = p.highspeed
    x_hs, _ = hs.screen_coordinates() if p.write_highspeed else (x_pix, None)
    lo = min(float(x_pix.min()), float(x_hs.min())) - 1.0
    hi = max(float(x_pix.max()), float(x_hs.max())) + 1.0
    return traced_rasters(
        sim.branches_file,
        length,
        np.asarray(gaps, float),
        np.asarray(sulcus, bool),
        profile_x_mm=px,
        profile_intensity=cm.laser(px),
        refractive_index=p.refractive_index,
        screen_distance_mm=p.screen_distance_mm,
        x_range_mm=(lo, hi),
        pixel_mm=0.5 * cam.mm_per_px,
        blur_mm=cam.mm_per_px,
        center_mm=cm.center_mm + cm.laser_offset_mm,
    )


def _shadow_at(t: float, events: list[SulcusEvent]) -> SulcusEvent | None:
    for ev in events:
        if ev.t_span_s <= t < ev.t_vanish_s:
            return ev
    return None


def _raster_image(
    p: SynthParams,
    sim: SimCurves,
    x: np.ndarray,
    z: np.ndarray,
    gap: float,
    sulcus: bool,
) -> np.ndarray:
    """Screen irradiance of one state over the camera's pixels."""
    cm = p.caustic
    taper = cm.almond(z, p.width_mm)
    sheet = 1.0 / (1.0 + np.exp((np.abs(z) - p.width_mm / 2) / 0.3))
    if sim.rasters is None:
        w = cm.shadow_half_width(gap, sim.fold_gap_mm, sim.vanishing_gap_mm)
        wz = w * taper if sulcus else 0.0
        return sheet * cm.irradiance(x, wz) / cm.peak_smooth()
    smooth, sulcus_light, peak = _traced_pair(sim.rasters, x, gap)
    if not sulcus:
        img = smooth
    else:
        # the traced raster holds at mid-width; towards the almond's tips blend back
        # to the smooth state
        img = taper * sulcus_light + (1 - taper) * smooth
    return sheet * img / peak


def _traced_pair(
    rasters: dict, x: np.ndarray, gap: float
) -> tuple[np.ndarray, np.ndarray | None, float]:
    """The traced smooth and sulcus light at gap ``gap`` (the states nearest to it;
    None without a sulcus raster) on the screen positions ``x``, and the exposure's
    scale: the brightest smooth light (the exposure is set on the unshadowed sheet,
    the caustic flanks may saturate)."""
    xr = np.asarray(rasters["x_mm"], float)
    labels = np.asarray(rasters["branch"]).astype(str)
    gaps = np.asarray(rasters["gap_mm"], float)
    irr = np.asarray(rasters["irradiance"], float)

    def pick(label: str) -> np.ndarray | None:
        ids = np.flatnonzero(labels == label)
        if ids.size == 0:
            return None
        return np.interp(x, xr, irr[ids[np.argmin(np.abs(gaps[ids] - gap))]])

    smooth = pick("smooth")
    if smooth is None:
        raise PipelineInputError("synth: no ray-traced raster of branch 'smooth'.")
    peak = irr[labels == "smooth"].max()
    return smooth, pick("sulcus"), max(float(peak), 1e-300)


def make_twin(
    out_dir: str | os.PathLike[str],
    sim: SimCurves | None = None,
    params: SynthParams | None = None,
    seed: int = 0,
    randomize: bool = False,
    quick: bool = False,
    progress: bool = False,
    misalign: bool = False,
) -> dict:
    """Write the experiment folder ``out_dir`` and ``<out_dir>.truth.json`` beside it.

    Returns the truth dictionary. The folder is written atomically (a crash leaves no
    half folder); an existing folder is replaced. Reproducible: the same (sim, params,
    seed, randomize, quick, misalign) give byte-identical force logs, frame tables and
    truth. ``misalign`` (with ``randomize``) draws a laser offset and a raster-line
    tilt (:func:`misaligned`). Every random draw comes from one generator, in the
    order of the steps below.
    """
    sim = sim or default_sim()
    rng = np.random.default_rng(seed)
    p = _twin_params(params, rng, randomize, quick, misalign)
    formats.check_formats(p.video_format, p.force_format)
    _check_protocol_inside(p, sim)
    scale = force_scale_N(p.shear_modulus_kPa, p.length_mm, p.width_mm)
    protocol = make_protocol(
        p.start_gap_mm,
        p.min_gap_mm,
        p.step_mm,
        p.n_cycles,
        p.dwell_s,
        p.move_s,
        p.first_rest_s,
    )
    events = _events(p, sim, protocol, rng)
    log = _force_log(p, sim, protocol, events, scale, rng)
    schedule = _frame_schedule(p, protocol, rng)
    if sim.rasters is None and sim.branches_file is not None:
        sim = dataclasses.replace(sim, rasters=_traced(p, sim, events, schedule))
    out_dir = Path(out_dir)
    with atomic_dir(out_dir) as tmp:
        os.chmod(tmp, 0o755)  # mkdtemp makes it private; a lab folder is shared
        frames_truth, cam_name = _write_caustic(
            tmp, p, sim, events, schedule, rng, progress
        )
        force_name = _write_force_log(tmp, p, log)
        _write_laser_profile(tmp, p, rng)
        toml = _experiment_toml(p, cam_name, force_name)
        hs_truth = beads_truth = None
        if p.write_highspeed and events:
            hs_truth = _write_highspeed(p, events[0], tmp, rng, sim)
            toml["highspeed"] = {
                "file": hs_truth["file"],
                "fps": p.highspeed_fps,
                "start_time_s": hs_truth["start_time_s"],
                "mm_per_px": p.highspeed.mm_per_px,
            }
            if p.video_format != "avi":  # its own channel: a grey TIFF/cine has one
                toml["highspeed"]["channel"] = p.highspeed.channel
        if p.write_beads:
            beads_truth = _write_beads(tmp, p, rng)
            toml["beads"] = {
                "file": "beads.png",
                "mm_per_px": p.beads.mm_per_px,
                "scar_direction": "vertical",
            }
        (tmp / "experiment.toml").write_text(dumps_toml(toml))

    truth = _truth(p, sim, scale, protocol, events, log, frames_truth)
    truth["highspeed"] = hs_truth
    truth["beads"] = beads_truth
    truth["seed"] = int(seed)
    truth["randomized"] = bool(randomize)
    truth["params"] = json.loads(json.dumps(dataclasses.asdict(p), default=str))
    truth_path = out_dir.with_name(out_dir.name + ".truth.json")
    with atomic_file(truth_path) as fh:
        json.dump(truth, fh, indent=1)
    os.chmod(truth_path, 0o644)
    return truth


def _twin_params(
    params: SynthParams | None,
    rng: np.random.Generator,
    randomize: bool,
    quick: bool,
    misalign: bool,
) -> SynthParams:
    """``params``, or the lab drawn from ``rng`` (``randomize``), or the lab's
    defaults (quick ones with ``quick``); validated."""
    if params is None:
        params = (
            SynthParams.random(rng, quick=quick, misalign=misalign)
            if randomize
            else SynthParams()
        )
        if quick and not randomize:
            params = SynthParams.quick()
    params.validate()
    return params


def _check_protocol_inside(p: SynthParams, sim: SimCurves) -> None:
    """The protocol's gaps lie inside the simulated range and it starts above the
    vanishing gap (so that each cycle's sulcus vanishes before the next forms)."""
    g_lo = min(p.min_gap_mm, p.start_gap_mm)
    if g_lo < sim.gap_mm[0] or p.start_gap_mm > sim.gap_mm[-1]:
        raise PipelineInputError(
            f"synth: the protocol's gaps [{p.min_gap_mm}, {p.start_gap_mm}] mm leave "
            "the "
            f"simulated range [{sim.gap_mm[0]:g}, {sim.gap_mm[-1]:g}] mm."
        )
    if p.start_gap_mm <= sim.vanishing_gap_mm:
        raise PipelineInputError(
            f"synth: start_gap_mm = {p.start_gap_mm} must exceed the vanishing gap "
            f"{sim.vanishing_gap_mm:g} mm, or a sulcus would never vanish and the "
            "next cycle could not form one."
        )


def _force_log(
    p: SynthParams,
    sim: SimCurves,
    protocol: PlateMotion,
    events: list[SulcusEvent],
    scale: float,
    rng: np.random.Generator,
) -> SimulatedForceLog:
    """The force log of the protocol with the lab's sensor (:func:`simulate_force`)."""
    return simulate_force(
        protocol,
        events,
        sim.smooth,
        sim.depletion,
        scale,
        p.offset_N,
        p.rate_hz,
        p.noise_N,
        p.drift_N_per_s,
        p.tau_s,
        p.relax_fraction,
        p.jitter_fraction,
        p.drop_fraction,
        p.garble_fraction,
        rng,
    )


@dataclass(frozen=True)
class FrameSchedule:
    """When the caustic camera takes its frames (before sorting by time): the gap,
    the cycle and whether the plates were moving at each."""

    times: list[float]
    gaps: list[float]
    cycles: list[int]
    moving: list[bool]


def _frame_schedule(
    p: SynthParams, protocol: PlateMotion, rng: np.random.Generator
) -> FrameSchedule:
    """One caustic frame per dwell, shortly before its end, plus ``moving_frames``
    taken during plate moves (they belong to no step's equilibrated raster)."""
    lead = rng.uniform(*p.frame_lead_s, protocol.gaps.size)
    times = list(np.round(protocol.t_end - lead, 3))
    gaps = [float(g) for g in protocol.gaps]
    cycles = [int(c) for c in protocol.cycle]
    moving = [False] * len(times)
    if p.moving_frames > 0:
        moves = rng.choice(
            np.arange(1, protocol.gaps.size),
            size=min(p.moving_frames, protocol.gaps.size - 1),
            replace=False,
        )
        for i in moves:
            a, b = protocol.t_end[i - 1], protocol.t_start[i]
            tm = round(float(rng.uniform(a + 0.2 * (b - a), b - 0.2 * (b - a))), 3)
            times.append(tm)
            gaps.append(round(float(protocol.gap_at(np.array([tm]))[0]), 3))
            cycles.append(int(protocol.cycle[i]))
            moving.append(True)
    return FrameSchedule(times, gaps, cycles, moving)


def _write_caustic(
    tmp: Path,
    p: SynthParams,
    sim: SimCurves,
    events: list[SulcusEvent],
    schedule: FrameSchedule,
    rng: np.random.Generator,
    progress: bool,
) -> tuple[list[dict], str]:
    """Record the frames in time order (``caustic.avi``, or a PNG folder for 16
    bits) and ``caustic_frames.csv``; returns each frame's truth and the record's
    name."""
    cam = p.camera
    x_pix, z_pix = cam.screen_coordinates()
    order = np.argsort(schedule.times, kind="stable")
    frames, frames_truth = [], []
    for k, j in enumerate(tqdm(order, desc="caustic frames", disable=not progress)):
        ev = _shadow_at(schedule.times[j], events)
        img = _raster_image(p, sim, x_pix, z_pix, schedule.gaps[j], ev is not None)
        frames.append(cam.record(img, rng))
        entry = {
            "frame": k,
            "time_s": float(schedule.times[j]),
            "gap_mm": schedule.gaps[j],
            "cycle": schedule.cycles[j],
            "shadow": ev is not None,
        }
        if p.moving_frames > 0:
            entry["moving"] = schedule.moving[j]
        frames_truth.append(entry)
    cam_name = "caustic" if cam.bit_depth == 16 else "caustic.avi"
    if p.video_format != "avi":
        times = [f["time_s"] for f in frames_truth]
        cam_name = formats.write_video(frames, tmp / "caustic", p.video_format, times)
    else:
        write_record(frames, tmp / cam_name, cam, fps=1.0)
    with open(tmp / "caustic_frames.csv", "w") as fh:
        fh.write("frame,time_s\n")
        fh.writelines(f"{f['frame']},{f['time_s']:.3f}\n" for f in frames_truth)
    return frames_truth, cam_name


def _write_force_log(tmp: Path, p: SynthParams, log: SimulatedForceLog) -> str:
    """``force.csv`` (or ``force.csv.gz``, byte-identical for one seed); its name."""
    body = "time_s,force_N,gap_mm\n" + "\n".join(log.lines) + "\n"
    if p.force_format != "csv":
        body = formats.force_export(log.lines, p.force_format)
    force_name = "force.csv.gz" if p.gzip_force else "force.csv"
    if p.gzip_force:
        # mtime=0: byte-identical output for one seed
        with open(tmp / force_name, "wb") as raw:
            with gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as gz:
                gz.write(body.encode())
    else:
        (tmp / force_name).write_text(body)
    return force_name


def _write_laser_profile(tmp: Path, p: SynthParams, rng: np.random.Generator) -> None:
    """``laser_profile.csv``: the measured sheet profile (x_mm, intensity)."""
    xl, il = laser_profile_samples(p.caustic, rng)
    with open(tmp / "laser_profile.csv", "w") as fh:
        fh.write("x_mm,intensity\n")
        fh.writelines(f"{a:.4f},{b:.5g}\n" for a, b in zip(xl, il, strict=True))


def _write_beads(tmp: Path, p: SynthParams, rng: np.random.Generator) -> dict:
    """``beads.png`` and its truth."""
    img8, beads_truth = render_beads(p.beads, p.width_mm, rng)
    cv2.imwrite(str(tmp / "beads.png"), img8)
    return beads_truth


def _experiment_toml(p: SynthParams, cam_name: str, force_name: str) -> dict:
    """``experiment.toml`` of the twin (sample, protocol, force, laser, camera; the
    high-speed and beads sections are added when written)."""
    cam = p.camera
    return {
        "name": p.name,
        "clock": "s",
        "sample": {
            "length_mm": p.length_mm,
            "width_mm": p.width_mm,
            "thickness_mm": p.thickness_mm,
            "material": "Sylgard 180 (digital twin)",
            "refractive_index": p.refractive_index,
            "shear_modulus_kPa": p.shear_modulus_kPa,
        },
        "protocol": {"step_mm": p.step_mm, "dwell_s": p.dwell_s},
        "force": {"file": force_name, "window_s": p.window_s},
        "laser": {
            "profile_file": "laser_profile.csv",
            "wavelength_nm": 532.0,
            # the sheet's centre (the shadow stays at the fold, center_mm of the
            # caustic model)
            "center_mm": p.caustic.center_mm + p.caustic.laser_offset_mm,
        },
        "camera": {
            "file": cam_name,
            "frames_file": "caustic_frames.csv",
            "channel": "luminance" if cam.channel == "luminance" else "green",
            "gamma": cam.gamma,
            "saturation_level": cam.saturation_level,
            "mm_per_px": cam.mm_per_px,
            "raster_line_px": cam.raster_line_px(),
            "axis_px": [int(round(c)) for c in cam.axis_px],
            "screen_distance_mm": p.screen_distance_mm,
        },
    }


def _write_highspeed(
    p: SynthParams,
    ev: SulcusEvent,
    tmp: Path,
    rng: np.random.Generator,
    sim: SimCurves | None = None,
) -> dict:
    """High-speed record of the first nucleation: the almond grows at constant speed
    from length 0 at t_nucleation to the almond's full length at t_span. With traced
    rasters (a twin of a diagram) every frame is the traced light at the nucleation's
    gap: along z inside the almond the sulcus state's (tapered to its tips as in
    the caustic frames), elsewhere the smooth state's; otherwise the analytic ring
    and almond of :func:`~sulcus_lab.synth.video.highspeed_irradiance`."""
    cam = p.highspeed
    fps = p.highspeed_fps
    start = round(ev.t_nucleation_s - float(rng.uniform(*p.highspeed_lead_s)), 4)
    n_frames = max(p.highspeed_frames, int(np.ceil((ev.t_span_s - start) * fps)) + 10)
    t = start + np.arange(n_frames) / fps
    x, z = cam.screen_coordinates()
    full_len = p.caustic.almond_fraction * p.width_mm
    u = np.clip((t - ev.t_nucleation_s) / (ev.t_span_s - ev.t_nucleation_s), 0, 1)
    lengths = full_len * u
    widths = p.almond_max_width_mm * u
    traced = None
    if sim is not None and sim.rasters is not None:
        xs = np.asarray(sim.rasters["x_mm"], float)
        smooth, sulcus_light, peak = _traced_pair(sim.rasters, xs, ev.gap_mm)
        if sulcus_light is None:
            raise PipelineInputError("synth: no ray-traced raster of branch 'sulcus'.")
        sheet = 1.0 / (1.0 + np.exp((np.abs(z) - p.width_mm / 2) / 0.3))
        traced = (
            sheet * np.interp(x, xs, smooth) / peak,
            sheet * np.interp(x, xs, sulcus_light) / peak,
        )
    frames = []
    for k in range(t.size):
        if traced is None:
            img = highspeed_irradiance(
                x, z, lengths[k], widths[k], 4.0, 0.55 * p.width_mm, 0.6
            )
        else:
            u = (
                np.sqrt(np.clip(1 - (2 * z / lengths[k]) ** 2, 0, None))
                if lengths[k] > 0
                else np.zeros_like(z)
            )
            img = u * traced[1] + (1 - u) * traced[0]
        frames.append(cam.record(img, rng))
    name = "highspeed.avi"
    if p.video_format != "avi":
        name = formats.write_video(frames, tmp / "highspeed", p.video_format, list(t))
    else:
        write_record(frames, tmp / name, cam, fps=fps)
    nuc_frame = int(np.flatnonzero(t > ev.t_nucleation_s)[0])
    span_frame = int(np.flatnonzero(t >= ev.t_span_s - 1e-9)[0])
    return {
        "file": name,
        "fps": fps,
        "start_time_s": float(start),
        "nucleation_frame": nuc_frame,
        "nucleation_time_s": float(ev.t_nucleation_s),
        "span_frame": span_frame,
        "span_time_s": float(ev.t_span_s),
        "almond_length_mm": [float(v) for v in lengths],
        "almond_width_mm": [float(v) for v in widths],
        "almond_area_mm2": [
            float(2 / 3 * a * b) for a, b in zip(lengths, widths, strict=True)
        ],
    }


def _cycle_truth(
    c: int,
    p: SynthParams,
    protocol: PlateMotion,
    events: list[SulcusEvent],
    log: SimulatedForceLog,
    frames_truth: list[dict],
) -> dict:
    """Cycle ``c`` of the truth's summary: its lowest gap, its sulcus event (time,
    gap, force jump of the noiseless signal) and the caustic formation / vanishing
    gaps of its dwell frames."""
    in_c = protocol.cycle == c
    ev = next((e for e in events if e.cycle == c), None)
    entry = {
        "index": c,
        "min_gap_mm": float(protocol.gaps[in_c].min()),
        "sulcus_event": None,
        "caustic": None,
    }
    if ev is None:
        return entry
    t_half = ev.time_s
    gap_then = float(protocol.gap_at(np.array([t_half]))[0])
    entry["sulcus_event"] = {
        "time_s": round(t_half, 4),
        "gap_mm": gap_then,
        "force_jump_N": round(
            window_jump(log.time_clean_s, log.force_clean_N, t_half, p.window_s), 6
        ),
    }
    fr = [f for f in frames_truth if f["cycle"] == c and not f.get("moving", False)]
    first = next((i for i, f in enumerate(fr) if f["shadow"]), None)
    if first is not None:
        van = next((f for f in fr[first:] if not f["shadow"]), None)
        entry["caustic"] = {
            "formation_gap_mm": fr[first]["gap_mm"],
            "vanishing_gap_mm": None if van is None else van["gap_mm"],
        }
    return entry


def _truth(p, sim, scale, protocol, events, log, frames_truth) -> dict:
    """``DIR.truth.json``: per cycle what ``process`` should find, the force model,
    the force log's defects, the dwells and every caustic frame."""
    cycles = [
        _cycle_truth(c, p, protocol, events, log, frames_truth)
        for c in range(p.n_cycles)
    ]
    gm = sim.gap_mm
    return {
        "case": p.name,
        "format": TRUTH_FORMAT,
        "summary": {"format": "sulcus-lab-summary/1", "cycles": cycles},
        "force_model": {
            "scale_N": scale,
            "offset_N": p.offset_N,
            "drift_N_per_s": p.drift_N_per_s,
            "gap_mm": [float(v) for v in gm],
            "f": [float(v) for v in sim.f],
            "f_sulcus": [
                float(v)
                for v in np.where(gm < sim.vanishing_gap_mm, sim.f_sulcus, sim.f)
            ],
            "fold_gap_mm": sim.fold_gap_mm,
            "vanishing_gap_mm": sim.vanishing_gap_mm,
            "meaning": (
                "loading branch at equilibrium: force_N = scale_N * f(gap_mm) + "
                "offset_N (+ drift_N_per_s * time_s); f_sulcus: the sulcus branch"
            ),
        },
        "force_log": {
            "n_rows": int(log.time_s.size),
            "n_dropped": log.n_dropped,
            "garbled_lines": log.garbled_lines,
            "noise_N": p.noise_N,
        },
        "dwells": [
            {
                "gap_mm": float(protocol.gaps[i]),
                "t_start_s": float(protocol.t_start[i]),
                "t_end_s": float(protocol.t_end[i]),
                "cycle": int(protocol.cycle[i]),
                "loading": bool(protocol.loading[i]),
            }
            for i in range(protocol.gaps.size)
        ],
        "caustic_frames": frames_truth,
        "note": (
            "ground truth of this synthetic folder (sulcus_lab.synth): what "
            "`sulcus-lab process`, `fit-force` and the video analysis should recover"
        ),
    }
