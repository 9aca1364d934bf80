"""Classical LED decoder (OpenCV, no learning beyond a few thresholds): the baseline the CNN must beat.

Steps per crop:
1. Rectify: find the tower's lit band — the rows of the crop where bright or strongly
   coloured pixels sit — and resample it to 8 equal row bands (the tower is upright; the
   crop geometry of `datasets.crops` centres it).
2. Sample each band twice: the *core* (brightest pixels, often saturated to white, whose
   hue survives only at the rim) and the *halo* (coloured pixels around it, where the hue
   is reliable). Both are averaged in linear-ish RGB and turned into hue / saturation.
3. Classify the hue against the palette's reference camera colours on the hue circle
   (HSV), and call the row not visible when the band holds too few lit pixels.
Probabilities come from a softmax over hue distances, with a not-visible score.
"""

from __future__ import annotations

from dataclasses import dataclass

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
        lit_value: a pixel is lit when its max channel exceeds this (0..255).
        colour_saturation: a lit pixel counts as halo (coloured) above this HSV saturation (0..1).
        min_lit_fraction: a row band is visible when at least this share of its pixels are lit.
        hue_temperature_deg: softness of the hue softmax, degrees.
        core_weight: weight of the core colour against the halo colour (0..1).
        column_fraction: central share of the crop width that is sampled (0..1].
    """

    lit_value: float = 90.0
    colour_saturation: float = 0.35
    min_lit_fraction: float = 0.04
    hue_temperature_deg: float = 12.0
    core_weight: float = 0.3
    column_fraction: float = 0.7

    def __post_init__(self) -> None:
        checks = {
            "lit_value": 0 < self.lit_value < 255,
            "colour_saturation": 0 <= self.colour_saturation < 1,
            "min_lit_fraction": 0 <= self.min_lit_fraction < 1,
            "hue_temperature_deg": self.hue_temperature_deg > 0,
            "core_weight": 0 <= self.core_weight <= 1,
            "column_fraction": 0 < self.column_fraction <= 1,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(f"classical decoder {name}={getattr(self, name)} out of range")


def _lit_extent(lit_rows: np.ndarray, min_fraction: float) -> tuple[int, int] | None:
    """First and last crop row (inclusive) whose share of lit pixels reaches `min_fraction`."""
    idx = np.nonzero(lit_rows >= min_fraction)[0]
    if idx.size == 0:
        return None
    return int(idx[0]), int(idx[-1])


class ClassicalDecoder(LedDecoder):
    """Rectify, sample core and halo per row, classify the hue; see the module docstring."""

    name = "classical"

    def __init__(self, config: ClassicalConfig | None = None, tower_span: tuple[float, float] = (1 / 7, 6 / 7)) -> None:
        """
        Args:
            config: thresholds.
            tower_span: where the tower box sits in the crop height when nothing is lit
                (fractions; default: the `datasets.crops` margin of 0.2 on each side).
        """
        self.config = config or ClassicalConfig()
        self.tower_span = tower_span
        self.input_size = None

    def _predict(self, crops: np.ndarray) -> np.ndarray:
        return np.stack([self.decode_one(c) for c in crops]).astype(np.float32)

    def decode_one(self, crop: np.ndarray) -> np.ndarray:
        """Probabilities (8, 7) for one crop (H, W, 3) uint8 RGB."""
        cfg = self.config
        h, w = crop.shape[:2]
        c0 = int(round(w * (1 - cfg.column_fraction) / 2))
        img = crop[:, c0 : max(c0 + 1, w - c0)].astype(np.float64)
        value = img.max(axis=2)
        chroma = value - img.min(axis=2)
        saturation = np.where(value > 0, chroma / np.maximum(value, 1e-9), 0.0)
        lit = value >= cfg.lit_value
        extent = _lit_extent(lit.mean(axis=1), cfg.min_lit_fraction)
        span = self.tower_span
        top, bottom = (span[0] * h, span[1] * h) if extent is None else (extent[0], extent[1] + 1)
        # the lit band spans the tower only when its end rows are lit; never rectify to less than 60 %
        # of the expected tower height (one or two lit rows must not be stretched over all eight).
        expected = (span[1] - span[0]) * h
        if bottom - top < 0.6 * expected:
            mid = (top + bottom) / 2
            box_mid = (span[0] + span[1]) * h / 2
            top, bottom = box_mid - expected / 2, box_mid + expected / 2
            if not (top <= mid <= bottom):
                top, bottom = mid - expected / 2, mid + expected / 2
        edges = np.linspace(top, bottom, N_ROWS + 1)
        probs = np.zeros((N_ROWS, N_DATA_SYMBOLS + 1))
        for r in range(N_ROWS):
            y0, y1 = int(np.floor(edges[r])), int(np.ceil(edges[r + 1]))
            y0, y1 = max(0, y0), min(h, max(y1, y0 + 1))
            band = img[y0:y1].reshape(-1, 3)
            band_lit = lit[y0:y1].ravel()
            band_sat = saturation[y0:y1].ravel()
            if band.shape[0] == 0 or band_lit.mean() < cfg.min_lit_fraction:
                probs[r, NOT_VISIBLE] = 1.0
                continue
            halo = band_lit & (band_sat >= cfg.colour_saturation)
            halo_rgb = band[halo].mean(axis=0) if halo.any() else None
            core = band_lit & ~halo
            core_rgb = band[core].mean(axis=0) - band[core].min() if core.any() else None
            if halo_rgb is None and core_rgb is None:
                probs[r, NOT_VISIBLE] = 1.0
                continue
            weighted = ((halo_rgb, 1 - cfg.core_weight), (core_rgb, cfg.core_weight))
            parts = [(x, wgt) for x, wgt in weighted if x is not None]
            rgb = sum(x * wgt for x, wgt in parts) / sum(wgt for _, wgt in parts)
            if rgb.max() - rgb.min() < 1e-6:
                probs[r, NOT_VISIBLE] = 1.0
                continue
            hue = _hue_deg(rgb)
            dist = np.abs((hue - REFERENCE_HUES_DEG + 180.0) % 360.0 - 180.0)
            logits = -dist / cfg.hue_temperature_deg
            visible = min(1.0, band_lit.mean() / max(cfg.min_lit_fraction * 2, 1e-9))
            e = np.exp(logits - logits.max())
            probs[r, :N_DATA_SYMBOLS] = visible * e / e.sum()
            probs[r, NOT_VISIBLE] = 1.0 - visible
        return probs
