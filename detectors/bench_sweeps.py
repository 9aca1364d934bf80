"""What the robustness bench measures: the nominal scene, the factors it sweeps, the grids.

A `ScenePoint` is one fully specified viewing condition (every factor held at one value).
A `Factor` sweeps one field of it around `NOMINAL`, one value at a time; a `Grid` sweeps
two fields together. `plan_points` turns a selection of factors and grids into the list
of distinct scene points to render: the nominal point belongs to every one-factor sweep
of its layout, so it is rendered once and shared.

Layouts: `open` (camera and target robot on an open floor, walls far away), `wall`
(the target stands beside a mirror wall, so its reflection appears next to it in view)
and `occluder` (another robot stands between camera and target, hiding part of the
tower). The `reflection` and `occlusion` factors use their own layout; their value-0
points are their baselines (same layout, nothing reflected / hidden).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace

from ledcomm.errors import ConfigError, reject_unknown

LAYOUTS: tuple[str, ...] = ("open", "wall", "occluder")

REFERENCE_REFLECTANCE = 0.35
"""Wall reflectance of the channel model's "reflection in view" bin (top of the nominal preset's range)."""


@dataclass(frozen=True)
class ScenePoint:
    """One controlled viewing condition: a camera, one target robot, and the effects.

    Attributes:
        layout: `open`, `wall` or `occluder` (see the module docstring).
        distance_m: camera to the target tower's axis, horizontal, metres, in [0.05, 20]
            (`occluder` layout: at least 0.5).
        bearing_deg: target off the optical axis, degrees, positive to the left, in [-80, 80].
        elevation_deg: target tower centre above (+) / below (-) the optical axis, degrees, in [-60, 60].
        ambient: room light relative to nominal, in [0.001, 100].
        led_gain: LED radiance relative to a white surface under nominal light, in [0.01, 10000].
        exposure: exposure multiplier on top of auto-exposure, in [0.001, 1000].
        reflectance: mirror-wall reflectance in [0, 1] (`wall` layout only; 0 elsewhere).
        blur_px: motion-blur length in pixels at 320 px width, in [0, 100].
        defocus_px: defocus sigma in pixels at 320 px width, in [0, 50].
        read_noise: sensor read-noise sigma (full scale 1), in [0, 1]; shot noise is
            `SHOT_PER_READ` times it.
        jpeg_quality: JPEG quality in [1, 100], or 0 for no JPEG.
        occlusion: share of the tower's width the occluder is placed to hide, in [0, 1]
            (`occluder` layout only; 0 elsewhere).
        dead_led: probability that an LED is dead, in [0, 1].
        width: image width in pixels (height is 3/4 of it), in [32, 2048].
    """

    layout: str = "open"
    distance_m: float = 0.5
    bearing_deg: float = 0.0
    elevation_deg: float = 0.0
    ambient: float = 1.0
    led_gain: float = 4.0
    exposure: float = 1.0
    reflectance: float = 0.0
    blur_px: float = 0.0
    defocus_px: float = 0.0
    read_noise: float = 0.005
    jpeg_quality: int = 90
    occlusion: float = 0.0
    dead_led: float = 0.0
    width: int = 320

    _LIMITS = {
        "distance_m": (0.05, 20.0),
        "bearing_deg": (-80.0, 80.0),
        "elevation_deg": (-60.0, 60.0),
        "ambient": (0.001, 100.0),
        "led_gain": (0.01, 10000.0),
        "exposure": (0.001, 1000.0),
        "reflectance": (0.0, 1.0),
        "blur_px": (0.0, 100.0),
        "defocus_px": (0.0, 50.0),
        "read_noise": (0.0, 1.0),
        "jpeg_quality": (0, 100),
        "occlusion": (0.0, 1.0),
        "dead_led": (0.0, 1.0),
        "width": (32, 2048),
    }

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ConfigError(f"scene point layout {self.layout!r}; allowed: {', '.join(LAYOUTS)}")
        for name, (lo, hi) in self._LIMITS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
                raise ConfigError(f"scene point {name}: expected a number, got {value!r}")
            if not lo <= value <= hi:
                raise ConfigError(f"scene point {name}={value} out of range [{lo}, {hi}]")
            integer = name in ("jpeg_quality", "width")
            if integer and value != int(value):
                raise ConfigError(f"scene point {name}={value} must be an integer")
            object.__setattr__(self, name, int(value) if integer else float(value))
        if self.reflectance > 0 and self.layout != "wall":
            raise ConfigError("scene point reflectance > 0 needs layout 'wall'")
        if self.occlusion > 0 and self.layout != "occluder":
            raise ConfigError("scene point occlusion > 0 needs layout 'occluder'")
        if self.layout == "occluder" and self.distance_m < 0.5:
            raise ConfigError(f"scene point distance_m={self.distance_m}: the occluder layout needs at least 0.5 m")

    @property
    def height(self) -> int:
        """Image height in pixels (4:3 frames)."""
        return max(1, round(self.width * 3 / 4))

    def to_json(self) -> dict:
        """JSON-ready dict of every field."""
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> ScenePoint:
        """Inverse of `to_json`.

        Raises:
            ConfigError: unknown fields or invalid values.
        """
        reject_unknown(data, sorted(f.name for f in fields(cls)), "scene point")
        return cls(**data)


NOMINAL = ScenePoint()
"""The centre of every one-factor sweep: 0.5 m (tower 45 px tall at 320 px), on axis, office light, mild sensor
effects. Chosen inside the working range (at 1 m the tower is 23 px tall and reading is already marginal) so that
each sweep shows how its factor degrades a well-read tower."""

SHOT_PER_READ = 0.3
"""Shot-noise gain per unit of read-noise sigma: one `read_noise` knob moves both."""


@dataclass(frozen=True)
class Factor:
    """A one-factor sweep: `field` of `ScenePoint` takes each of `values` around the layout's baseline.

    Attributes:
        name: the name used on the command line (`--factors`).
        field: the `ScenePoint` field it sets.
        values: the full sweep (published figures), in plotting order.
        quick: the `--quick` sweep (a subset-sized list, may differ from `values`).
        label: axis label for plots and tables, with the unit.
        layout: the layout every point of the sweep uses.
        log: plot the axis on a log scale.
        channel_axis: the `ledcomm.channel.CONDITION_AXES` name this factor feeds, or None.
        help: one line for `--help` and the report.
    """

    name: str
    field: str
    values: tuple[float, ...]
    quick: tuple[float, ...]
    label: str
    layout: str = "open"
    log: bool = False
    channel_axis: str | None = None
    help: str = ""

    def __post_init__(self) -> None:
        if self.field not in {f.name for f in fields(ScenePoint)} or self.field == "layout":
            raise ConfigError(f"factor {self.name}: unknown scene field {self.field!r}")
        for vs in (self.values, self.quick):
            if not vs:
                raise ConfigError(f"factor {self.name}: empty range of values")
            for v in vs:
                self.point(v)  # validates the value against the scene point's limits

    @property
    def baseline(self) -> ScenePoint:
        """The sweep's centre: `NOMINAL` in this factor's layout."""
        return replace(NOMINAL, layout=self.layout)

    def point(self, value: float) -> ScenePoint:
        """The scene point with this factor at `value`, everything else at the baseline."""
        return replace(self.baseline, **{self.field: value})

    def nominal_value(self) -> float:
        """The baseline's value of this factor."""
        return getattr(self.baseline, self.field)


@dataclass(frozen=True)
class Grid:
    """A two-factor sweep: every pair of `x_values` × `y_values`.

    `blur_from_motion` grids sweep relative speed (m/s) × exposure time (ms) and render
    the motion blur they cause at the nominal distance: `speed · t · fx / distance` pixels
    (fx: focal length in pixels at 320 px width for the nominal 60° lens).
    """

    name: str
    x: str
    y: str
    x_values: tuple[float, ...]
    y_values: tuple[float, ...]
    x_quick: tuple[float, ...]
    y_quick: tuple[float, ...]
    x_label: str
    y_label: str
    x_log: bool = False
    y_log: bool = False
    help: str = ""

    def __post_init__(self) -> None:
        for vs in (self.x_values, self.y_values, self.x_quick, self.y_quick):
            if not vs:
                raise ConfigError(f"grid {self.name}: empty range of values")
        for x in (*self.x_values, *self.x_quick):
            for y in (*self.y_values, *self.y_quick):
                self.point(x, y)

    def point(self, x: float, y: float) -> ScenePoint:
        """The scene point at grid cell (x, y)."""
        if self.x == "speed_mps" and self.y == "exposure_ms":
            return replace(NOMINAL, blur_px=round(motion_blur_px(x, y, NOMINAL.distance_m), 4))
        return replace(NOMINAL, **{self.x: x, self.y: y})


NOMINAL_HFOV_DEG = 60.0
"""Horizontal field of view of the bench camera, degrees (between OV5647 and Pi Camera v3)."""


def focal_px(width: int = 320, hfov_deg: float = NOMINAL_HFOV_DEG) -> float:
    """Focal length in pixels of a `width`-pixel image with horizontal field of view `hfov_deg`."""
    return 0.5 * width / math.tan(math.radians(hfov_deg) / 2.0)


def motion_blur_px(speed_mps: float, exposure_ms: float, distance_m: float) -> float:
    """Blur length in pixels (at 320 px width) of a target moving across the view.

    Args:
        speed_mps: relative speed across the line of sight, m/s, >= 0.
        exposure_ms: exposure time, milliseconds, >= 0.
        distance_m: target distance, metres, > 0.
    """
    return speed_mps * exposure_ms * 1e-3 * focal_px() / distance_m


FACTORS: dict[str, Factor] = {
    f.name: f
    for f in (
        Factor("distance", "distance_m", (0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0),
               (0.2, 0.5, 1.0, 2.0, 4.0), "distance (m)", log=True, channel_axis="distance_m",
               help="camera to target, 0.1 m to where decoding fails"),
        Factor("bearing", "bearing_deg", (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 28.0), (0.0, 15.0, 28.0),
               "bearing off the optical axis (deg)", channel_axis="bearing_deg",
               help="target off the optical axis, to the image edge (60 deg lens); mirrored for the left side"),
        Factor("elevation", "elevation_deg", (-20.0, -15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0, 20.0),
               (-20.0, 0.0, 20.0), "elevation off the optical axis (deg)", channel_axis="elevation_deg",
               help="target above / below the optical axis (camera pitched), to the image edge"),
        Factor("ambient", "ambient", (0.02, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.5, 4.0, 6.0, 10.0),
               (0.05, 1.0, 6.0), "ambient light (x nominal)", log=True, channel_axis="ambient",
               help="room light, very dark to glaring (auto-exposure compensates part of it)"),
        Factor("led_gain", "led_gain", (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0), (1.0, 4.0, 32.0),
               "LED brightness (x white surface)", log=True,
               help="LED radiance: dim to saturated white cores with bloom"),
        Factor("exposure", "exposure", (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0), (0.25, 1.0, 4.0),
               "exposure (x auto)", log=True, help="camera exposure on top of auto-exposure"),
        Factor("reflection", "reflectance", (0.0, 0.1, 0.2, REFERENCE_REFLECTANCE, 0.5, 0.7, 0.9),
               (0.0, REFERENCE_REFLECTANCE, 0.9), "mirror wall reflectance", layout="wall",
               channel_axis="reflection", help="the target beside a mirror wall, its reflection in view"),
        Factor("motion_blur", "blur_px", (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0), (0.0, 4.0, 12.0),
               "motion blur (px at 320 px)", help="motion-blur length (direction drawn per frame)"),
        Factor("defocus", "defocus_px", (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0), (0.0, 1.5, 4.0),
               "defocus sigma (px at 320 px)", help="Gaussian defocus"),
        Factor("noise", "read_noise", (0.0, 0.005, 0.01, 0.02, 0.04, 0.08, 0.15), (0.005, 0.04, 0.15),
               "sensor noise (read sigma)", help="Poisson-Gaussian sensor noise"),
        Factor("jpeg", "jpeg_quality", (95, 90, 75, 50, 30, 15, 5), (90, 30, 5), "JPEG quality",
               help="JPEG compression quality"),
        Factor("occlusion", "occlusion", (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8), (0.0, 0.3, 0.6),
               "share of the tower hidden", layout="occluder", channel_axis="occlusion",
               help="another robot in front hides part of the tower's width"),
        Factor("dead_leds", "dead_led", (0.0, 0.05, 0.1, 0.2, 0.35, 0.5), (0.0, 0.1, 0.35),
               "P(LED dead)", help="each LED dead (dark) with this probability"),
        Factor("resolution", "width", (80, 120, 160, 240, 320, 480, 640), (160, 320, 640),
               "image width (px, 4:3)", log=True, help="camera resolution at the nominal 60 deg lens"),
    )
}
"""Every one-factor sweep, by command-line name."""

GRIDS: dict[str, Grid] = {
    g.name: g
    for g in (
        Grid("distance_x_ambient", "distance_m", "ambient", (0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0),
             (0.05, 0.2, 1.0, 4.0, 10.0), (0.5, 2.0, 5.0), (0.1, 1.0, 6.0), "distance (m)",
             "ambient light (x nominal)", x_log=True, y_log=True,
             help="message success over distance x ambient light (the heat map)"),
        Grid("speed_x_exposure", "speed_mps", "exposure_ms", (0.0, 0.1, 0.25, 0.5, 1.0), (2.0, 8.0, 16.0, 33.0),
             (0.0, 0.5, 1.0), (8.0, 33.0), "relative speed (m/s)", "exposure time (ms)",
             help="motion blur from robot speed x exposure time, target at the nominal distance"),
    )
}
"""Two-factor grids, by command-line name (they are selected with `--factors` too)."""

SWEEP_NAMES: tuple[str, ...] = (*FACTORS, *GRIDS)


def check_names(names: Sequence[str] | None) -> tuple[str, ...]:
    """Validate a `--factors` selection (None: every factor and grid).

    Raises:
        ConfigError: an unknown name (the message lists the allowed ones) or an empty selection.
    """
    if names is None:
        return SWEEP_NAMES
    names = tuple(dict.fromkeys(n.strip() for n in names if n.strip()))
    if not names:
        raise ConfigError("factors: give at least one factor or grid")
    unknown = [n for n in names if n not in FACTORS and n not in GRIDS]
    if unknown:
        raise ConfigError(f"unknown factor(s) {', '.join(unknown)}; allowed: {', '.join(SWEEP_NAMES)}")
    return names


@dataclass(frozen=True)
class SweepEntry:
    """One point of one sweep: which sweep, its coordinates there, and the scene point rendered.

    Attributes:
        sweep: factor or grid name.
        coords: {axis name: value}: one entry for a factor, two for a grid.
        point: the scene point rendered for it.
    """

    sweep: str
    coords: dict[str, float]
    point: ScenePoint


def plan_sweeps(names: Sequence[str], quick: bool) -> list[SweepEntry]:
    """Every (sweep, coordinates, scene point) of the selected sweeps, in sweep order.

    Args:
        names: factor and grid names (validated with `check_names`).
        quick: use the `--quick` value lists.
    """
    entries: list[SweepEntry] = []
    for name in check_names(names):
        if name in FACTORS:
            f = FACTORS[name]
            for v in f.quick if quick else f.values:
                entries.append(SweepEntry(name, {f.field: float(v)}, f.point(v)))
        else:
            g = GRIDS[name]
            for x in g.x_quick if quick else g.x_values:
                for y in g.y_quick if quick else g.y_values:
                    entries.append(SweepEntry(name, {g.x: float(x), g.y: float(y)}, g.point(x, y)))
    return entries


def distinct_points(entries: Sequence[SweepEntry]) -> list[ScenePoint]:
    """The distinct scene points of `entries`, in first-seen order (each is rendered once)."""
    return list(dict.fromkeys(e.point for e in entries))
