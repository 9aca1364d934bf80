"""Lighting and sensor effects: seeded draws and the vectorised image pipeline.

The renderer's 8-bit output is taken as display-referred; the pipeline linearises it,
adds LED emission, composites wall reflections, then "develops" the frame like a camera:
exposure and white balance, bloom around over-exposed light, motion blur, defocus,
vignetting, Poisson–Gaussian noise, saturation (clipping, which turns bright LED cores
white), gamma and optional JPEG. Every random number comes from the generator passed in.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import cv2
import numpy as np

from ledcomm.errors import ConfigError
from ledcomm.values import check_rng, is_integer, is_real
from sim_render.camera import MAX_IMAGE_SIDE, check_image_size
from sim_render.config import LedConfig, LightingConfig, ReflectionConfig, RenderConfig, SensorConfig

GAMMA = 2.2
REFERENCE_WIDTH = 320.0
"""Pixel sizes in the config (blur, bloom, defocus) are given at this image width."""

_TO_LINEAR = ((np.arange(256, dtype=np.float64) / 255.0) ** GAMMA).astype(np.float32)
_LEVELS = 1 << 16
_TO_DISPLAY = np.round(255.0 * ((np.arange(_LEVELS) + 0.5) / (_LEVELS - 1)).clip(0, 1) ** (1.0 / GAMMA)).astype(
    np.uint8
)
"""Linear signal quantised to 16 bits → 8-bit display value (gamma), one table lookup per pixel."""

_SLACK = 1e-9
"""Relative slack on a field's bounds: a log-uniform draw (exp of a log) may land an ulp outside its range."""


def _check_field(where: str, value: object, low: float, high: float = math.inf) -> None:
    """Refuse a value that is not a finite number within [low, high] (give or take `_SLACK`)."""
    if not is_real(value) or not low - _SLACK * abs(low) <= value <= high + _SLACK * abs(high):
        raise ConfigError(f"{where} must be a finite number within [{low:g}, {high:g}], got {value!r}")


def _check_gains(where: str, value: object) -> tuple[float, float, float]:
    """`value` as 3 floats when it is 3 finite numbers (a direction or per-channel gains)."""
    try:
        gains = tuple(value)
    except TypeError:
        gains = ()
    if len(gains) != 3 or not all(is_real(v) for v in gains):
        raise ConfigError(f"{where} must be 3 finite numbers, got {value!r}")
    return (float(gains[0]), float(gains[1]), float(gains[2]))


def _max_px(section: type, name: str) -> float:
    """Largest value of a config pixel size (given at `REFERENCE_WIDTH`) scaled to any image width up to
    `MAX_IMAGE_SIDE`."""
    return section.bounds(name)[1] * MAX_IMAGE_SIDE / REFERENCE_WIDTH


def uniform(rng: np.random.Generator, span: tuple[float, float]) -> float:
    """One draw, uniform in the closed range `span`."""
    check_rng(rng)
    lo, hi = span
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def log_uniform(rng: np.random.Generator, span: tuple[float, float]) -> float:
    """One draw, log-uniform in `span` (both bounds > 0; uniform when a bound is 0)."""
    check_rng(rng)
    lo, hi = span
    if lo == hi:
        return float(lo)
    if lo <= 0.0:
        return float(rng.uniform(lo, hi))
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


@lru_cache(maxsize=256)
def kelvin_rgb(kelvin: float) -> np.ndarray:
    """Relative RGB (3,) of black-body light at `kelvin`, normalised so 5500 K is (1, 1, 1); read-only.

    Uses the usual piecewise fit of the Planckian locus in sRGB (good to a few percent
    over 1000..40000 K), which is all a room-light tint needs.

    Raises:
        ConfigError: `kelvin` is not a finite number > 0.
    """
    if not is_real(kelvin) or kelvin <= 0.0:
        raise ConfigError(f"colour temperature must be a finite number of kelvin > 0, got {kelvin!r}")

    def raw(k: float) -> np.ndarray:
        t = k / 100.0
        r = 255.0 if t <= 66 else 329.698727446 * (t - 60) ** -0.1332047592
        g = 99.4708025861 * math.log(t) - 161.1195681661 if t <= 66 else 288.1221695283 * (t - 60) ** -0.0755148492
        if t >= 66:
            b = 255.0
        elif t <= 19:
            b = 0.0
        else:
            b = 138.5177312231 * math.log(t - 10) - 305.0447927307
        return (np.clip([r, g, b], 1.0, 255.0) / 255.0) ** GAMMA

    rgb = (raw(kelvin) / raw(5500.0)).astype(np.float32)
    rgb.flags.writeable = False
    return rgb


@dataclass(frozen=True)
class Lighting:
    """Room light of one scene.

    Every range is the one the render config allows (`LightingConfig`, `ReflectionConfig`).

    Attributes:
        ambient: overall light level (1 = nominal), in [0.001, 100].
        colour_temp_k: colour temperature, kelvin, in [1000, 40000].
        direction: (3,) unit vector towards the main light (finite, not zero).
        diffuse: share of directional shading in [0, 1].
        shadow: whether cast shadows are rendered.
        reflectance: wall reflectance in [0, 1] (0: matte walls, no reflection renders).
        reflection_blur_px: blur of the mirror image (rough finish), sigma in pixels at 320 px width,
            in [0, 20].

    Raises:
        ConfigError: a field out of its range, named (`Lighting.ambient must be ...`).
    """

    ambient: float = 1.0
    colour_temp_k: float = 5500.0
    direction: tuple[float, float, float] = (0.3, 0.2, 0.93)
    diffuse: float = 0.45
    shadow: bool = False
    reflectance: float = 0.0
    reflection_blur_px: float = 0.0

    def __post_init__(self) -> None:
        _check_field("Lighting.ambient", self.ambient, *LightingConfig.bounds("ambient"))
        _check_field("Lighting.colour_temp_k", self.colour_temp_k, *LightingConfig.bounds("colour_temp_k"))
        direction = _check_gains("Lighting.direction", self.direction)
        if direction == (0.0, 0.0, 0.0):
            raise ConfigError("Lighting.direction must not be the zero vector")
        _check_field("Lighting.diffuse", self.diffuse, *LightingConfig.bounds("diffuse"))
        if not isinstance(self.shadow, (bool, np.bool_)):
            raise ConfigError(f"Lighting.shadow must be True or False, got {self.shadow!r}")
        _check_field("Lighting.reflectance", self.reflectance, *ReflectionConfig.bounds("reflectance"))
        _check_field("Lighting.reflection_blur_px", self.reflection_blur_px, *ReflectionConfig.bounds("blur_px"))
        object.__setattr__(self, "direction", direction)
        object.__setattr__(self, "shadow", bool(self.shadow))

    def to_conditions(self) -> dict[str, float | bool]:
        """The scalar draws, for labels."""
        return {
            "ambient": self.ambient,
            "colour_temp_k": self.colour_temp_k,
            "light_elevation_rad": float(math.asin(max(-1.0, min(1.0, self.direction[2])))),
            "diffuse": self.diffuse,
            "shadow": self.shadow,
            "reflectance": self.reflectance,
        }


def draw_lighting(config: RenderConfig, rng: np.random.Generator) -> Lighting:
    """Draw a scene's room light and wall gloss from `config.lighting` and `config.reflection`.

    Raises:
        TypeError: `rng` is not a `numpy.random.Generator`.
    """
    check_rng(rng)
    light: LightingConfig = config.lighting
    elevation = math.radians(uniform(rng, light.light_elevation_deg))
    azimuth = float(rng.uniform(0.0, 2.0 * math.pi))
    direction = (
        math.cos(elevation) * math.cos(azimuth),
        math.cos(elevation) * math.sin(azimuth),
        math.sin(elevation),
    )
    ambient = log_uniform(rng, light.ambient)
    colour_temp = uniform(rng, light.colour_temp_k)
    diffuse = uniform(rng, light.diffuse)
    shadow = bool(rng.random() < light.p_shadow)
    glossy = bool(rng.random() < config.reflection.p_glossy)
    reflectance = uniform(rng, config.reflection.reflectance) if glossy else 0.0
    blur = uniform(rng, config.reflection.blur_px)
    return Lighting(ambient, colour_temp, direction, diffuse, shadow, reflectance, blur)


@dataclass(frozen=True)
class FrameEffects:
    """Per-frame draws of the LED and sensor effects (pixel sizes at the actual width).

    The ranges are those the render config allows (`SensorConfig`, `LedConfig`), pixel
    sizes scaled from 320 px to any image width up to `MAX_IMAGE_SIDE`.

    Attributes:
        exposure: total exposure multiplier (auto-exposure times drift), finite, > 0.
        white_balance: (3,) per-channel gains (green = 1), finite, > 0.
        led_gain: LED radiance relative to a white surface under nominal light, in [0, 10000].
        bloom: halo strength in [0, 10]; bloom_sigma_px: halo radius in pixels, > 0.
        blur_px: motion-blur length in pixels (0: none), >= 0; blur_angle_rad: its direction, finite.
        defocus_px: Gaussian defocus sigma in pixels, >= 0.
        read_noise: Gaussian noise sigma in [0, 1]; shot_noise: Poisson variance gain in [0, 1].
        vignetting: corner darkening share in [0, 1].
        jpeg_quality: JPEG quality, an integer in 1..100, or 0 for none.

    Raises:
        ConfigError: a field out of its range, named (`FrameEffects.exposure must be ...`).
    """

    exposure: float = 1.0
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    led_gain: float = 4.0
    bloom: float = 0.0
    bloom_sigma_px: float = 2.0
    blur_px: float = 0.0
    blur_angle_rad: float = 0.0
    defocus_px: float = 0.0
    read_noise: float = 0.0
    shot_noise: float = 0.0
    vignetting: float = 0.0
    jpeg_quality: int = 0

    def __post_init__(self) -> None:
        if not is_real(self.exposure) or self.exposure <= 0.0:
            raise ConfigError(f"FrameEffects.exposure must be a finite number > 0, got {self.exposure!r}")
        white_balance = _check_gains("FrameEffects.white_balance", self.white_balance)
        if min(white_balance) <= 0.0:
            raise ConfigError(f"FrameEffects.white_balance gains must be > 0, got {self.white_balance!r}")
        _check_field("FrameEffects.led_gain", self.led_gain, *LedConfig.bounds("gain"))
        _check_field("FrameEffects.bloom", self.bloom, *LedConfig.bounds("bloom"))
        sigma_high = _max_px(LedConfig, "bloom_sigma_px")
        if not is_real(self.bloom_sigma_px) or not 0.0 < self.bloom_sigma_px <= sigma_high:
            raise ConfigError(f"FrameEffects.bloom_sigma_px must be a finite number in (0, {sigma_high:g}], "
                              f"got {self.bloom_sigma_px!r}")
        _check_field("FrameEffects.blur_px", self.blur_px, 0.0, _max_px(SensorConfig, "blur_px"))
        if not is_real(self.blur_angle_rad):
            raise ConfigError(f"FrameEffects.blur_angle_rad must be a finite number, got {self.blur_angle_rad!r}")
        _check_field("FrameEffects.defocus_px", self.defocus_px, 0.0, _max_px(SensorConfig, "defocus_px"))
        _check_field("FrameEffects.read_noise", self.read_noise, *SensorConfig.bounds("read_noise"))
        _check_field("FrameEffects.shot_noise", self.shot_noise, *SensorConfig.bounds("shot_noise"))
        _check_field("FrameEffects.vignetting", self.vignetting, *SensorConfig.bounds("vignetting"))
        low, high = SensorConfig.bounds("jpeg_quality")
        quality = self.jpeg_quality
        if not is_integer(quality) or not (quality == 0 or low <= quality <= high):
            raise ConfigError(f"FrameEffects.jpeg_quality must be an integer in {low}..{high}, or 0 for no JPEG, "
                              f"got {quality!r}")
        object.__setattr__(self, "white_balance", white_balance)
        object.__setattr__(self, "jpeg_quality", int(quality))

    def to_conditions(self) -> dict[str, float | int]:
        """Scalar draws for labels (`noise` is the read-noise sigma)."""
        d = asdict(self)
        wb = d.pop("white_balance")
        d["wb_red"], d["wb_blue"] = float(wb[0]), float(wb[2])
        d["noise"] = d.pop("read_noise")
        return d


AUTO_WHITE_BALANCE = 0.75
"""Share of the room light's colour cast that the camera's auto white balance removes."""


def draw_frame_effects(config: RenderConfig, lighting: Lighting, width: int, rng: np.random.Generator) -> FrameEffects:
    """Draw the per-frame effects.

    Args:
        config: the render configuration.
        lighting: the scene's light (auto-exposure and auto white balance partly compensate it).
        width: image width in pixels, 1..`MAX_IMAGE_SIDE` (config pixel sizes scale from 320 px).
        rng: generator for the draws.

    Raises:
        ConfigError: `width` out of range.
        TypeError: `rng` is not a `numpy.random.Generator`.
    """
    check_rng(rng)
    check_image_size(width, 1, "draw_frame_effects")
    s, leds = config.sensor, config.leds
    scale = width / REFERENCE_WIDTH
    exposure = log_uniform(rng, s.exposure) * lighting.ambient ** (-s.auto_exposure)
    drift = rng.uniform(-1.0, 1.0, size=2) * uniform(rng, s.white_balance)
    awb = kelvin_rgb(lighting.colour_temp_k) ** -AUTO_WHITE_BALANCE
    awb = awb / awb[1]
    white_balance = (float(awb[0] * (1.0 + drift[0])), 1.0, float(awb[2] * (1.0 + drift[1])))
    led_gain = log_uniform(rng, leds.gain)
    bloom = uniform(rng, leds.bloom)
    bloom_sigma = uniform(rng, leds.bloom_sigma_px) * scale
    blurred = bool(rng.random() < s.p_motion_blur)
    blur_px = uniform(rng, s.blur_px) * scale if blurred else 0.0
    blur_angle = float(rng.uniform(0.0, math.pi))
    defocus = uniform(rng, s.defocus_px) * scale
    read_noise = uniform(rng, s.read_noise)
    shot_noise = uniform(rng, s.shot_noise)
    vignetting = uniform(rng, s.vignetting)
    jpeg = bool(rng.random() < s.p_jpeg)
    quality = int(rng.integers(s.jpeg_quality[0], s.jpeg_quality[1] + 1)) if jpeg else 0
    return FrameEffects(
        exposure, white_balance, led_gain, bloom, bloom_sigma, blur_px, blur_angle,
        defocus, read_noise, shot_noise, vignetting, quality,
    )  # fmt: skip


def linearise(rgb: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """uint8 (H, W, 3) display RGB → float32 linear radiance, times a per-channel `scale` (3,)."""
    if scale is None:
        return cv2.LUT(rgb, _TO_LINEAR)
    table = (_TO_LINEAR[:, None] * np.asarray(scale, np.float32)[None, :]).reshape(256, 1, 3)
    return cv2.LUT(rgb, table)


@lru_cache(maxsize=8)
def _radius_squared(height: int, width: int) -> np.ndarray:
    y = (np.arange(height, dtype=np.float32) + 0.5 - height / 2.0) / (height / 2.0)
    x = (np.arange(width, dtype=np.float32) + 0.5 - width / 2.0) / (width / 2.0)
    r2 = (x[None, :] ** 2 + y[:, None] ** 2) / 2.0
    return np.ascontiguousarray(np.repeat(r2[:, :, None], 3, axis=2).astype(np.float32))


def motion_kernel(length: float, angle: float) -> np.ndarray:
    """Normalised line kernel `length` pixels long at `angle` (anti-aliased ends)."""
    size = int(math.ceil(length)) | 1
    size = max(size, 3)
    kernel = np.zeros((size * 4, size * 4), np.float32)
    c = size * 2.0
    dx, dy = math.cos(angle) * length * 2.0, math.sin(angle) * length * 2.0
    cv2.line(
        kernel,
        (round(c - dx), round(c - dy)),
        (round(c + dx), round(c + dy)),
        1.0,
        thickness=2,
        lineType=cv2.LINE_AA,
    )
    kernel = cv2.resize(kernel, (size, size), interpolation=cv2.INTER_AREA)
    return kernel / kernel.sum()


_NOISE_BANK_SIZE = 1 << 22


@lru_cache(maxsize=1)
def _noise_bank() -> np.ndarray:
    return np.random.default_rng(0x5EED).standard_normal(_NOISE_BANK_SIZE, dtype=np.float32)


def gaussian_noise(shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    """Standard-normal float32 noise of `shape`, a window of a fixed bank at a random offset.

    Drawing 230 k normals per frame costs as much as the rest of the sensor model; a
    window of a 4 M-sample bank (made once from a fixed seed) at an offset and sign drawn
    from `rng` is as Gaussian and as seeded, at a fraction of the cost. Frames larger than
    the bank draw directly.
    """
    check_rng(rng)
    n = math.prod(shape)
    if n * 2 > _NOISE_BANK_SIZE:
        return rng.standard_normal(shape, dtype=np.float32)
    start = int(rng.integers(_NOISE_BANK_SIZE - n))
    window = _noise_bank()[start : start + n].reshape(shape)
    return -window if rng.random() < 0.5 else window


def _bloom(x: np.ndarray, strength: float, sigma: float) -> None:
    """Add a Gaussian halo of everything above full scale, in place, blurring only where it is."""
    h, w = x.shape[:2]
    bright = cv2.compare(x.reshape(h, w * 3), 1.0, cv2.CMP_GT)  # per channel, columns interleaved
    if cv2.countNonZero(bright) == 0:
        return
    bx, by, bw, bh = cv2.boundingRect(bright)
    bx, bw = bx // 3, bw // 3 + 2
    pad = int(math.ceil(3.0 * sigma)) + 1
    x0, y0, x1, y1 = max(bx - pad, 0), max(by - pad, 0), min(bx + bw + pad, w), min(by + bh + pad, h)
    roi = x[y0:y1, x0:x1]
    glare = np.maximum(roi - 1.0, 0.0)
    roi += np.float32(strength) * cv2.GaussianBlur(glare, (0, 0), sigma, borderType=cv2.BORDER_CONSTANT)


def develop(radiance: np.ndarray, fx: FrameEffects, rng: np.random.Generator) -> np.ndarray:
    """Turn linear scene radiance into the camera's 8-bit RGB image.

    Args:
        radiance: float32 (H, W, 3) linear radiance; 1 = white surface under nominal light
            at nominal exposure; LEDs may be far above 1. Modified in place.
        fx: the frame's effect draws.
        rng: generator for the sensor noise.

    Returns:
        uint8 (H, W, 3) RGB.

    Raises:
        TypeError: `rng` is not a `numpy.random.Generator`.
    """
    check_rng(rng)
    x = radiance
    x *= np.asarray(fx.white_balance, np.float32) * np.float32(fx.exposure)
    if fx.bloom > 0.0:
        _bloom(x, fx.bloom, fx.bloom_sigma_px)
    if fx.blur_px >= 1.0:
        x = cv2.filter2D(x, -1, motion_kernel(fx.blur_px, fx.blur_angle_rad), borderType=cv2.BORDER_REFLECT)
    if fx.defocus_px >= 0.3:
        x = cv2.GaussianBlur(x, (0, 0), fx.defocus_px)
    if fx.vignetting > 0.0:
        falloff = _radius_squared(*x.shape[:2]) * np.float32(-fx.vignetting)
        falloff += 1.0
        cv2.multiply(x, falloff, dst=x)
    if fx.read_noise > 0.0 or fx.shot_noise > 0.0:  # x >= 0 here: radiance and every kernel are non-negative
        shot, read2 = fx.shot_noise, fx.read_noise**2
        sigma = cv2.multiply(x, (shot, shot, shot, 0.0))
        cv2.add(sigma, (read2, read2, read2, 0.0), dst=sigma)
        cv2.sqrt(sigma, dst=sigma)
        cv2.accumulateProduct(sigma, gaussian_noise(x.shape, rng), x)
    np.clip(x, 0.0, 1.0, out=x)
    x *= np.float32(_LEVELS - 1)
    out = _TO_DISPLAY.take(x.astype(np.uint16))  # take: the same as indexing, faster
    if fx.jpeg_quality > 0:
        ok, buf = cv2.imencode(
            ".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, fx.jpeg_quality]
        )
        if not ok:  # pragma: no cover - OpenCV always encodes a valid uint8 image
            raise RuntimeError("JPEG encoding failed")
        out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    return out
