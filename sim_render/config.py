"""Render configuration: frozen, validated dataclasses, named presets, YAML loading.

Every random effect is a closed range `(low, high)` drawn per scene or per frame from a
seeded generator; a probability says how often an optional effect is on. Ranges are
validated when a config is built: an inverted range (low > high), a value outside the
field's allowed bounds or a zero-size resolution raises `ConfigError` naming the field
(as `section.field`) and what it allows, before anything renders.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ledcomm.errors import ConfigError, in_file, reject_unknown, require_file
from ledcomm.values import is_number
from ledcomm.yamlfile import load_yaml_mapping
from sim_render.camera import MAX_IMAGE_SIDE

Range = tuple[float, float]

PRESET_DIR = Path(__file__).with_name("presets")


def _check_range(where: str, value: Any, low: float, high: float = math.inf) -> Range:
    """Validate a `(low, high)` pair inside the allowed bounds; return it as floats."""
    if is_number(value):
        value = (value, value)
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(is_number(v) for v in value):
        raise ConfigError(f"{where}: expected a range [low, high] of two numbers, got {value!r}")  # "12" is no range
    lo, hi = (float(v) for v in value)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"{where}: range bounds must be finite numbers, got [{lo}, {hi}]")
    if lo > hi:
        raise ConfigError(f"{where}: range [{lo}, {hi}] is inverted (low > high)")
    if lo < low or hi > high:
        raise ConfigError(f"{where}: range [{lo}, {hi}] must lie within [{low}, {high}]")
    return (lo, hi)


def _check_number(where: str, value: Any, low: float, high: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    if not low <= float(value) <= high:
        raise ConfigError(f"{where}: {value} must lie within [{low}, {high}]")
    return float(value)


def _check_int(where: str, value: Any, low: int, high: int | float = math.inf) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{where}: expected an integer, got {value!r}")
    if not low <= value <= high:
        raise ConfigError(f"{where}: {value} must lie within [{low}, {high}]")
    return value


def _check_int_range(where: str, value: Any, low: int, high: int | float = math.inf) -> tuple[int, int]:
    lo, hi = _check_range(where, value, low, high)
    if lo != int(lo) or hi != int(hi):
        raise ConfigError(f"{where}: range [{lo}, {hi}] must hold integers")
    return (int(lo), int(hi))


class _Section:
    """Shared validation for config sections: subclasses declare their rules in `_RULES`.

    `_RULES` maps a field name to (kind, low, high) with kind one of `range`, `int_range`,
    `number`, `int`, `prob`, `bool`.
    """

    _NAME = ""
    _RULES: dict[str, tuple[str, float, float]] = {}

    def __post_init__(self) -> None:
        for name, (kind, low, high) in self._RULES.items():
            where = f"{self._NAME}.{name}"
            value = getattr(self, name)
            if kind == "range":
                checked: Any = _check_range(where, value, low, high)
            elif kind == "int_range":
                checked = _check_int_range(where, value, int(low), high)
            elif kind == "int":
                checked = _check_int(where, value, int(low), high)
            elif kind == "bool":
                if not isinstance(value, bool):
                    raise ConfigError(f"{where}: expected true or false, got {value!r}")
                checked = value
            elif kind == "prob":
                checked = _check_number(where, value, 0.0, 1.0)
            else:
                checked = _check_number(where, value, low, high)
            object.__setattr__(self, name, checked)

    @classmethod
    def bounds(cls, name: str) -> tuple[float, float]:
        """The (low, high) bounds a value of field `name` must lie within (e.g. `SensorConfig.bounds("vignetting")`)."""
        _, low, high = cls._RULES[name]
        return (low, high)


@dataclass(frozen=True)
class RobotGeometry(_Section):
    """A robot's body and LED tower, metres.

    The tower stands on the body: 8 rows, top row first, each `row_pitch_m` tall; the
    3 LEDs of a row sit 120° apart (the first at the robot's heading).

    Attributes:
        name: preset name (`prototype1`, `prototype2`) or a free label.
        body_radius_m: radius of the round body.
        body_height_m: height of the body (floor to the tower's foot).
        tower_radius_m: radius of the LED tower (smaller than the body).
        row_pitch_m: height of one LED row.
        led_radius_m: radius of an LED's glowing spot on the tower surface.
        cap_height_m: dark cap on top of the tower that carries the camera.
    """

    name: str = "prototype1"
    body_radius_m: float = 0.0745
    body_height_m: float = 0.07
    tower_radius_m: float = 0.022
    row_pitch_m: float = 0.01
    led_radius_m: float = 0.0025
    cap_height_m: float = 0.004

    _NAME = "robot"
    _RULES = {
        "body_radius_m": ("number", 0.01, 1.0),
        "body_height_m": ("number", 0.005, 1.0),
        "tower_radius_m": ("number", 0.003, 0.5),
        "row_pitch_m": ("number", 0.001, 0.1),
        "led_radius_m": ("number", 0.0002, 0.05),
        "cap_height_m": ("number", 0.0, 0.1),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.tower_radius_m >= self.body_radius_m:
            raise ConfigError(
                f"robot.tower_radius_m ({self.tower_radius_m}) must be smaller than "
                f"body_radius_m ({self.body_radius_m})"
            )

    @property
    def tower_height_m(self) -> float:
        """Height of the 8 LED rows."""
        return 8 * self.row_pitch_m

    @property
    def height_m(self) -> float:
        """Total height, floor to top of the cap."""
        return self.body_height_m + self.tower_height_m + self.cap_height_m

    def row_z(self, row: int) -> tuple[float, float]:
        """(bottom, top) height of LED row `row` (0 = top row) above the floor, metres."""
        top = self.body_height_m + self.tower_height_m - row * self.row_pitch_m
        return (top - self.row_pitch_m, top)


GEOMETRIES: dict[str, RobotGeometry] = {
    "prototype1": RobotGeometry(),
    "prototype2": RobotGeometry(
        name="prototype2",
        body_radius_m=0.04,
        body_height_m=0.045,
        tower_radius_m=0.014,
        row_pitch_m=0.006,
        led_radius_m=0.0018,
        cap_height_m=0.003,
    ),
}
"""Robot presets: prototype 1 (Ø 14.9 cm, 7 cm body + 8 × 1 cm rows) and prototype 2 (Ø 8 cm, 0.6 cm rows)."""


@dataclass(frozen=True)
class ArenaConfig(_Section):
    """The warehouse: floor, four walls, grain stacks, charging stations (metres).

    Attributes:
        width_m: arena extent along x.
        depth_m: arena extent along y.
        wall_height_m: height of the walls.
        wall_thickness_m: thickness of the walls.
        max_grain: grain stacks built (a scene shows `scene.n_grain` of them).
            The bounds of `max_*` and `n_chargers` keep a world within pybullet's label
            packing (`world.MAX_BODIES`) even with two robot presets pooled.
        grain_size_m: footprint edge of a grain stack, range.
        grain_height_m: height of a grain stack, range.
        n_chargers: charging stations along the walls.
        max_robots: robots built (a scene shows `scene.n_robots`).
        max_rats: rats built.
        hall: surround the arena with a hall (walls and a lit ceiling beyond the arena
            walls) instead of an empty background; costs render time.
    """

    width_m: float = 3.0
    depth_m: float = 3.0
    wall_height_m: float = 0.4
    wall_thickness_m: float = 0.05
    max_grain: int = 6
    grain_size_m: Range = (0.15, 0.35)
    grain_height_m: Range = (0.08, 0.3)
    n_chargers: int = 2
    max_robots: int = 8
    max_rats: int = 3
    hall: bool = True

    _NAME = "arena"
    _RULES = {
        "width_m": ("number", 0.5, 50.0),
        "depth_m": ("number", 0.5, 50.0),
        "wall_height_m": ("number", 0.05, 5.0),
        "wall_thickness_m": ("number", 0.005, 1.0),
        "max_grain": ("int", 0, 12),
        "grain_size_m": ("range", 0.02, 2.0),
        "grain_height_m": ("range", 0.02, 2.0),
        "n_chargers": ("int", 0, 4),
        "max_robots": ("int", 1, 15),
        "max_rats": ("int", 0, 8),
        "hall": ("bool", 0, 1),
    }


@dataclass(frozen=True)
class CameraConfig(_Section):
    """Robot cameras (one per robot, on the tower's cap) and the overhead camera.

    Attributes:
        width: image width in pixels.
        height: image height in pixels.
        hfov_deg: horizontal field of view range, degrees.
        pitch_deg: camera tilt range, degrees (positive looks up).
        yaw_offset_deg: turret angle range relative to the robot heading, degrees.
        near_m: near clipping plane.
        far_m: far clipping plane.
    """

    width: int = 320
    height: int = 240
    hfov_deg: Range = (54.0, 66.0)
    pitch_deg: Range = (-12.0, 8.0)
    yaw_offset_deg: Range = (0.0, 0.0)
    near_m: float = 0.02
    far_m: float = 12.0

    _NAME = "camera"
    _RULES = {
        "width": ("int", 1, MAX_IMAGE_SIDE),
        "height": ("int", 1, MAX_IMAGE_SIDE),
        "hfov_deg": ("range", 5.0, 160.0),
        "pitch_deg": ("range", -80.0, 80.0),
        "yaw_offset_deg": ("range", -180.0, 180.0),
        "near_m": ("number", 0.001, 1.0),
        "far_m": ("number", 0.1, 1000.0),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.near_m >= self.far_m:
            raise ConfigError(f"camera.near_m ({self.near_m}) must be smaller than camera.far_m ({self.far_m})")


@dataclass(frozen=True)
class SceneConfig(_Section):
    """How `render_sample` populates a scene.

    Attributes:
        n_robots: robots in a scene besides the camera robot, range.
        n_in_view: of those, robots placed inside the camera's view, range.
        n_rats: rats in a scene, range.
        n_grain: grain stacks shown, range.
        target_distance_m: distance of in-view robots from the camera, range (log-uniform).
        p_message: probability a tower shows a valid message (else a raw random frame).
        p_off_row: probability that a row of a raw frame is off.
        p_dead_led: probability that an LED is dead (shows off).
        geometries: robot presets a robot is drawn from (names of `GEOMETRIES`).
        p_overhead: probability a sample is seen by the overhead camera instead of a robot's.
        camera_height_m: extra lift of the camera above its robot's cap, range (0 = on the robot).
    """

    n_robots: tuple[int, int] = (1, 6)
    n_in_view: tuple[int, int] = (1, 4)
    n_rats: tuple[int, int] = (0, 3)
    n_grain: tuple[int, int] = (2, 6)
    target_distance_m: Range = (0.1, 3.0)
    p_message: float = 0.6
    p_off_row: float = 0.08
    p_dead_led: float = 0.02
    geometries: tuple[str, ...] = ("prototype1", "prototype2")
    p_overhead: float = 0.0
    camera_height_m: Range = (0.0, 0.0)

    _NAME = "scene"
    _RULES = {
        "n_robots": ("int_range", 0, 64),
        "n_in_view": ("int_range", 0, 64),
        "n_rats": ("int_range", 0, 64),
        "n_grain": ("int_range", 0, 64),
        "target_distance_m": ("range", 0.05, 100.0),
        "p_message": ("prob", 0, 1),
        "p_off_row": ("prob", 0, 1),
        "p_dead_led": ("prob", 0, 1),
        "p_overhead": ("prob", 0, 1),
        "camera_height_m": ("range", 0.0, 10.0),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        names = tuple(self.geometries) if not isinstance(self.geometries, str) else (self.geometries,)
        if not names:
            raise ConfigError("scene.geometries: give at least one robot preset")
        for name in names:
            if not isinstance(name, str) or name not in GEOMETRIES:
                raise ConfigError(f"scene.geometries: unknown robot preset {name!r}; allowed: {', '.join(GEOMETRIES)}")
        object.__setattr__(self, "geometries", names)


@dataclass(frozen=True)
class LightingConfig(_Section):
    """Room light, drawn once per scene.

    Attributes:
        ambient: overall room light level (1 = nominal office light), range.
        colour_temp_k: light colour temperature in kelvin, range.
        light_elevation_deg: elevation of the main light direction, range.
        diffuse: share of directional (diffuse) light in the renderer's shading, range.
        p_shadow: probability the scene renders cast shadows.
    """

    ambient: Range = (0.6, 1.4)
    colour_temp_k: Range = (3500.0, 6500.0)
    light_elevation_deg: Range = (35.0, 85.0)
    diffuse: Range = (0.3, 0.6)
    p_shadow: float = 0.0

    _NAME = "lighting"
    _RULES = {
        "ambient": ("range", 0.001, 100.0),
        "colour_temp_k": ("range", 1000.0, 40000.0),
        "light_elevation_deg": ("range", 0.0, 90.0),
        "diffuse": ("range", 0.0, 1.0),
        "p_shadow": ("prob", 0, 1),
    }


@dataclass(frozen=True)
class LedConfig(_Section):
    """Emissive LEDs, applied in post-processing from the row masks.

    Attributes:
        gain: LED radiance relative to a white surface under nominal light, range
            (log-uniform); well above 1 saturates the core to white.
        bloom: strength of the halo around over-exposed pixels, range.
        bloom_sigma_px: halo radius in pixels at 320 px image width, range.
    """

    gain: Range = (2.0, 10.0)
    bloom: Range = (0.1, 0.4)
    bloom_sigma_px: Range = (1.5, 3.0)

    _NAME = "leds"
    _RULES = {
        "gain": ("range", 0.0, 10000.0),
        "bloom": ("range", 0.0, 10.0),
        "bloom_sigma_px": ("range", 0.1, 50.0),
    }


@dataclass(frozen=True)
class ReflectionConfig(_Section):
    """Mirror reflections in the walls.

    Attributes:
        p_glossy: probability a scene's walls are glossy (reflect).
        reflectance: reflectance factor of glossy walls, range in [0, 1].
        blur_px: blur of the mirror image (surface roughness), Gaussian sigma in pixels at
            320 px width, range.
        min_wall_fraction: a wall's reflection is rendered only if it covers at least this
            share of the image.
        only_with_movers: render a wall's reflection only when a robot's or rat's mirror
            image falls on it (faster, but then a visible reflection always holds a mover,
            a shortcut a detector could learn; off by default).
    """

    p_glossy: float = 0.5
    reflectance: Range = (0.1, 0.35)
    blur_px: Range = (0.5, 2.0)
    min_wall_fraction: float = 0.01
    only_with_movers: bool = False

    _NAME = "reflection"
    _RULES = {
        "p_glossy": ("prob", 0, 1),
        "reflectance": ("range", 0.0, 1.0),
        "blur_px": ("range", 0.0, 20.0),
        "min_wall_fraction": ("number", 0.0, 1.0),
        "only_with_movers": ("bool", 0, 1),
    }


@dataclass(frozen=True)
class SensorConfig(_Section):
    """Camera and sensor effects, drawn per frame.

    Attributes:
        exposure: exposure multiplier (log-uniform) on top of auto-exposure, range.
        auto_exposure: how much auto-exposure compensates the room light (0 none, 1 fully).
        white_balance: per-channel white-balance drift (± relative gain), range of magnitude.
        p_motion_blur: probability of motion blur.
        blur_px: motion-blur length in pixels at 320 px width, range.
        defocus_px: defocus blur sigma in pixels at 320 px width, range.
        read_noise: Gaussian read-noise sigma (linear, full scale 1), range.
        shot_noise: Poisson gain (variance per unit signal), range.
        vignetting: corner darkening share, range in [0, 1].
        p_jpeg: probability the frame is JPEG-compressed.
        jpeg_quality: JPEG quality, integer range in [1, 100].
    """

    exposure: Range = (0.8, 1.25)
    auto_exposure: float = 0.7
    white_balance: Range = (0.0, 0.06)
    p_motion_blur: float = 0.25
    blur_px: Range = (0.0, 3.0)
    defocus_px: Range = (0.0, 0.6)
    read_noise: Range = (0.002, 0.01)
    shot_noise: Range = (0.0005, 0.003)
    vignetting: Range = (0.0, 0.3)
    p_jpeg: float = 0.5
    jpeg_quality: tuple[int, int] = (70, 95)

    _NAME = "sensor"
    _RULES = {
        "exposure": ("range", 0.001, 1000.0),
        "auto_exposure": ("number", 0.0, 1.0),
        "white_balance": ("range", 0.0, 0.9),
        "p_motion_blur": ("prob", 0, 1),
        "blur_px": ("range", 0.0, 100.0),
        "defocus_px": ("range", 0.0, 50.0),
        "read_noise": ("range", 0.0, 1.0),
        "shot_noise": ("range", 0.0, 1.0),
        "vignetting": ("range", 0.0, 1.0),
        "p_jpeg": ("prob", 0, 1),
        "jpeg_quality": ("int_range", 1, 100),
    }


_SECTIONS: dict[str, type] = {
    "arena": ArenaConfig,
    "camera": CameraConfig,
    "scene": SceneConfig,
    "lighting": LightingConfig,
    "leds": LedConfig,
    "reflection": ReflectionConfig,
    "sensor": SensorConfig,
}


@dataclass(frozen=True)
class RenderConfig:
    """Everything that shapes a rendered sample: arena, cameras, scene statistics, effects.

    Attributes:
        name: preset name or a free label (recorded in dataset manifests).
        arena, camera, scene, lighting, leds, reflection, sensor: the sections.
    """

    name: str = "custom"
    arena: ArenaConfig = field(default_factory=ArenaConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    lighting: LightingConfig = field(default_factory=LightingConfig)
    leds: LedConfig = field(default_factory=LedConfig)
    reflection: ReflectionConfig = field(default_factory=ReflectionConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"name: expected a non-empty string, got {self.name!r}")
        for key, cls in _SECTIONS.items():
            if not isinstance(getattr(self, key), cls):
                raise ConfigError(f"{key}: expected a {cls.__name__}, got {type(getattr(self, key)).__name__}")

    def check_counts(self) -> None:
        """The scene's counts must fit the world the arena builds (`render_sample` would cap them silently).

        Checked for configs that render samples (`from_dict`, so presets and user YAML); a
        config built for a fixed world (camera mode, the bench scene) places its bodies itself.
        """
        scene, arena = self.scene, self.arena
        for count, cap in (("n_robots", "max_robots"), ("n_rats", "max_rats"), ("n_grain", "max_grain")):
            high, built = getattr(scene, count)[1], getattr(arena, cap)
            if high > built:
                raise ConfigError(f"scene.{count}={list(getattr(scene, count))} asks for up to {high}, but "
                                  f"arena.{cap}={built} builds only {built}: raise arena.{cap} or lower scene.{count}")
        if scene.n_in_view[0] > scene.n_robots[1]:
            raise ConfigError(f"scene.n_in_view={list(scene.n_in_view)} puts at least {scene.n_in_view[0]} robots in "
                              f"view, but scene.n_robots={list(scene.n_robots)} places at most {scene.n_robots[1]}")

    def to_dict(self) -> dict[str, Any]:
        """The full configuration as plain JSON/YAML types (tuples become lists)."""

        def plain(v: Any) -> Any:
            return [plain(x) for x in v] if isinstance(v, (tuple, list)) else v

        out: dict[str, Any] = {"name": self.name}
        for key in _SECTIONS:
            section = getattr(self, key)
            out[key] = {f.name: plain(getattr(section, f.name)) for f in dataclasses.fields(section)}
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], base: RenderConfig | None = None) -> RenderConfig:
        """Build a config from a (possibly partial) dict, over `base` (default: the preset the dict names under
        `preset`, else the built-in defaults).

        Raises:
            ConfigError: unknown sections or fields, or invalid values.
        """
        if not isinstance(data, dict):
            raise ConfigError(f"a render config must be a mapping, got {type(data).__name__}")
        reject_unknown(data, ["name", "preset", *_SECTIONS], "render config")
        if "preset" in data:  # the preset it starts from, as in a .yaml file
            if not isinstance(data["preset"], str) or data["preset"] not in PRESETS:
                raise ConfigError(f"preset: unknown render preset {data['preset']!r}; allowed: "
                                  f"{', '.join(preset_names())}")
            if base is not None and base != PRESETS[data["preset"]]:
                raise ConfigError(f"preset: {data['preset']!r} and another base config given; give one")
            base = PRESETS[data["preset"]]
        base = base if base is not None else cls()
        if not isinstance(base, RenderConfig):
            raise ConfigError(f"base must be a RenderConfig, got {type(base).__name__}")
        kwargs: dict[str, Any] = {"name": data.get("name", base.name)}
        for key, section_cls in _SECTIONS.items():
            current = getattr(base, key)
            given = data.get(key)
            given = {} if given is None else given  # `scene:` with nothing after it; [] or 0 is no mapping
            if not isinstance(given, dict):
                raise ConfigError(f"{key}: expected a mapping of fields, got {type(given).__name__}")
            names = {f.name for f in dataclasses.fields(section_cls)}
            reject_unknown(given, sorted(names), key)
            values = {n: getattr(current, n) for n in names}
            values.update(given)
            if key == "scene" and isinstance(values["geometries"], list):
                values["geometries"] = tuple(values["geometries"])
            kwargs[key] = section_cls(**values)
        config = cls(**kwargs)
        config.check_counts()
        return config


def preset_names() -> tuple[str, ...]:
    """Names of the shipped presets (files `sim_render/presets/*.yaml`)."""
    return tuple(sorted(p.stem for p in PRESET_DIR.glob("*.yaml")))


def load_config(source: str | Path | RenderConfig) -> RenderConfig:
    """Load a preset by name (`nominal`, `hard`, ...) or a YAML file.

    A YAML file may name a `preset:` to start from and override any fields of it.

    Raises:
        ConfigError: unknown preset (the message lists the allowed ones), unreadable file or
            invalid values.
    """
    if isinstance(source, RenderConfig):
        return source
    text = str(source)
    if text in PRESETS:
        return PRESETS[text]
    path = Path(text)
    if path.suffix.lower() not in (".yaml", ".yml"):
        raise ConfigError(f"unknown render preset {text!r}; allowed: {', '.join(preset_names())} or a .yaml file")
    require_file(path, "render preset file", ConfigError)
    data = load_yaml_mapping(path, "render config")
    with in_file(path):
        return RenderConfig.from_dict(data)


def _load_presets() -> dict[str, RenderConfig]:
    presets = {}
    for name in preset_names():
        data = load_yaml_mapping(PRESET_DIR / f"{name}.yaml", "render preset")
        data.setdefault("name", name)
        presets[name] = RenderConfig.from_dict(data)
    return presets


PRESETS: dict[str, RenderConfig] = _load_presets()
"""Shipped presets by name, loaded from `sim_render/presets/*.yaml`."""
