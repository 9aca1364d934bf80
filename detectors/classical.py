"""Classical LED decoder (OpenCV, no learning beyond a few thresholds): the baseline the CNN must beat.

Steps per crop:
1. Rectify: the crop geometry of `datasets.crops` centres the tower and scales it to a
   known share of the crop width, so the 8-row band has an expected place; its top and
   bottom are refined to where LED pixels start and end, then cut into 8 equal bands.
2. Sample each band: the *halo* (bright, saturated pixels, where the hue is reliable)
   and the *core* (pixels saturated to white in every channel, which carry no hue but
   show that the row is lit).
3. Classify the chroma-weighted circular mean hue of the halo against the palette's
   reference camera colours (HSV hue circle); a band with too few halo or core pixels is
   not visible.
Probabilities come from a softmax over hue distances, with a not-visible share.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields

import numpy as np

from detectors.led_decoder import LedDecoder
from ledcomm.errors import ConfigError
from ledcomm.frame import N_ROWS
from ledcomm.palette import N_DATA_SYMBOLS, NOT_VISIBLE, PALETTE


def _hue_deg(rgb: np.ndarray) -> np.ndarray:
    """Hue in degrees [0, 360) of RGB values (..., 3) in any positive scale."""
    rgb = np.asarray(rgb, dtype=np.float64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    mx, mn = rgb.max(axis=-1), rgb.min(axis=-1)
    d = np.where(mx - mn > 1e-9, mx - mn, 1e-9)
    h = np.where(mx == r, ((g - b) / d) % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4))
    return (h * 60.0) % 360.0


REFERENCE_HUES_DEG = _hue_deg(np.array([c.camera_rgb for c in PALETTE[:N_DATA_SYMBOLS]]))
"""Hue of each data colour's reference camera colour (red, green, blue, yellow, cyan, magenta)."""


@dataclass(frozen=True)
class ClassicalConfig:
    """Thresholds of the classical decoder.

    Attributes:
        lit_value: a pixel can be a LED pixel when its max channel exceeds this (0..255).
        colour_saturation: ... and its HSV saturation exceeds this (0..1): the halo.
        core_value: pixels brighter than this in every channel are the saturated core (0..255).
        min_colour_fraction: a row is visible when at least this share of its band is halo or core.
        hue_temperature_deg: softness of the hue softmax, degrees (> 0).
        column_fraction: central share of the crop width that is sampled, (0, 1].
        tower_aspect: height / width of the 8-row band (prototype 1: 0.08 / 0.044 m).
        margin: crop margin of `datasets.crops` (share of the box added on each side).
        refine_px: the band's top and bottom are searched within this many pixels of the expected place.
    """

    lit_value: float = 90.0
    colour_saturation: float = 0.45
    core_value: float = 235.0
    min_colour_fraction: float = 0.2
    hue_temperature_deg: float = 10.0
    column_fraction: float = 0.5
    tower_aspect: float = 1.6
    margin: float = 0.2
    refine_px: int = 3

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            integer = f.type in ("int", int)
            number = numbers.Integral if integer else numbers.Real
            if isinstance(value, bool) or not isinstance(value, number) or not math.isfinite(value):
                kind = "an integer" if integer else "a finite number"
                raise ConfigError(f"classical decoder {f.name}={value!r} must be {kind}")
        checks = {
            "lit_value": 0 < self.lit_value < 255,
            "colour_saturation": 0 <= self.colour_saturation < 1,
            "core_value": 0 < self.core_value <= 255,
            "min_colour_fraction": 0 <= self.min_colour_fraction < 1,
            "hue_temperature_deg": self.hue_temperature_deg > 0,
            "column_fraction": 0 < self.column_fraction <= 1,
            "tower_aspect": self.tower_aspect > 0,
            "margin": 0 <= self.margin <= 2,
            "refine_px": 0 <= self.refine_px <= 32,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(f"classical decoder {name}={getattr(self, name)} out of range")


class ClassicalDecoder(LedDecoder):
    """Rectify, sample halo and core per row, classify the hue; see the module docstring."""

    name = "classical"

    def __init__(self, config: ClassicalConfig | None = None) -> None:
        self.config = config or ClassicalConfig()
        self.input_size = None

    def _predict(self, crops: np.ndarray) -> np.ndarray:
        return np.stack([self.decode_one(c) for c in crops]).astype(np.float32)

    def band(self, shape: tuple[int, int], led: np.ndarray) -> tuple[float, float]:
        """Top and bottom (crop pixels) of the 8-row band: the expected place from the crop
        geometry (the tower is centred and fills `1 / (1 + 2 margin)` of the crop width),
        refined to the rows where LED pixels start and end."""
        cfg = self.config
        h, w = shape
        grow = 1.0 + 2.0 * cfg.margin
        span = min(h / grow, cfg.tower_aspect * w / grow)
        top, bottom = (h - span) / 2.0, (h + span) / 2.0
        if cfg.refine_px == 0:
            return top, bottom
        rows = np.nonzero(led.mean(axis=1) >= cfg.min_colour_fraction)[0]
        near_top = rows[np.abs(rows - top) <= cfg.refine_px]
        near_bottom = rows[np.abs(rows + 1 - bottom) <= cfg.refine_px]
        if near_top.size:
            top = float(near_top.min())
        if near_bottom.size:
            bottom = float(near_bottom.max() + 1)
        return top, bottom

    def decode_one(self, crop: np.ndarray) -> np.ndarray:
        """Probabilities (8, 7) for one crop (H, W, 3) uint8 RGB."""
        cfg = self.config
        h, w = crop.shape[:2]
        c0 = int(round(w * (1 - cfg.column_fraction) / 2))
        img = crop[:, c0 : max(c0 + 1, w - c0)].astype(np.float64)
        value = img.max(axis=2)
        chroma = value - img.min(axis=2)
        saturation = np.where(value > 0, chroma / np.maximum(value, 1e-9), 0.0)
        halo = (value >= cfg.lit_value) & (saturation >= cfg.colour_saturation)
        core = img.min(axis=2) >= cfg.core_value
        top, bottom = self.band((h, w), halo | core)
        hue = _hue_deg(img)
        edges = np.linspace(top, bottom, N_ROWS + 1)
        probs = np.zeros((N_ROWS, N_DATA_SYMBOLS + 1))
        for r in range(N_ROWS):
            y0 = max(0, int(round(edges[r])))
            y1 = min(h, max(int(round(edges[r + 1])), y0 + 1))
            band_halo, band_core = halo[y0:y1], core[y0:y1]
            share = (band_halo | band_core).mean() if band_halo.size else 0.0
            if share < cfg.min_colour_fraction or not band_halo.any():
                probs[r, NOT_VISIBLE] = 1.0
                continue
            # circular mean of the halo hues, weighted by chroma (strong colour counts more)
            weight = chroma[y0:y1][band_halo]
            angle = np.radians(hue[y0:y1][band_halo])
            mean = math.degrees(math.atan2((weight * np.sin(angle)).sum(), (weight * np.cos(angle)).sum())) % 360.0
            dist = np.abs((mean - REFERENCE_HUES_DEG + 180.0) % 360.0 - 180.0)
            e = np.exp(-(dist - dist.min()) / cfg.hue_temperature_deg)
            visible = min(1.0, share / (2.0 * max(cfg.min_colour_fraction, 1e-9)))
            probs[r, :N_DATA_SYMBOLS] = visible * e / e.sum()
            probs[r, NOT_VISIBLE] = 1.0 - visible
        return probs


TUNING_GRID: dict[str, tuple] = {
    "tower_aspect": (1.45, 1.6),
    "min_colour_fraction": (0.2, 0.3),
    "lit_value": (90.0, 130.0),
    "colour_saturation": (0.45, 0.6),
    "column_fraction": (0.3, 0.5),
}
"""Thresholds `fit_thresholds` searches (every combination)."""


def fit_thresholds(
    crops: np.ndarray, rows: np.ndarray, grid: dict[str, tuple] | None = None
) -> tuple[ClassicalConfig, float]:
    """Pick the grid point with the best row accuracy on labelled crops (a calibration, not learning).

    Args:
        crops: uint8 (N, H, W, 3) RGB crops.
        rows: int (N, 8) true row classes.
        grid: {field: candidate values}; default `TUNING_GRID`.

    Returns:
        The best `ClassicalConfig` and its row accuracy on these crops.
    """
    import itertools

    grid = TUNING_GRID if grid is None else grid
    names = list(grid)
    best, best_acc = ClassicalConfig(), -1.0
    for values in itertools.product(*(grid[n] for n in names)):
        config = ClassicalConfig(**dict(zip(names, values, strict=True)))
        acc = float((ClassicalDecoder(config).decode(crops).symbols == rows).mean())
        if acc > best_acc:
            best, best_acc = config, acc
    return best, best_acc
