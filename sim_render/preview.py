"""Contact sheets: a grid of samples with their boxes and tower row labels drawn on.

Direct objects get solid boxes in their class colour; reflected ones dashed grey boxes
marked `R`. Each tower's box carries its 8 row labels as colour chips (top row first,
a dash for not visible) and, below it, its height in pixels and mean row visibility.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from ledcomm.palette import PALETTE
from sim_render.classes import CLASS_NAMES, LED_TOWER
from sim_render.labels import NOT_VISIBLE_LABEL
from sim_render.sample import Sample

CLASS_COLOURS = ((255, 255, 255), (255, 80, 80), (255, 200, 60), (80, 255, 120), (80, 200, 255))
"""RGB box colour per class: robot, rat, grain, charger, led_tower."""

MIN_CHIP_TOWER_PX = 24
"""Towers drawn smaller than this (in the sheet) get their box only, no row chips or text."""

_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _dashed_rect(img: np.ndarray, p0: tuple[int, int], p1: tuple[int, int], colour: tuple[int, int, int]) -> None:
    (x0, y0), (x1, y1) = p0, p1
    for a, b in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))):
        length = int(np.hypot(b[0] - a[0], b[1] - a[1]))
        for s in range(0, length, 6):
            t0, t1 = s / max(length, 1), min(s + 3, length) / max(length, 1)
            q0 = (round(a[0] + (b[0] - a[0]) * t0), round(a[1] + (b[1] - a[1]) * t0))
            q1 = (round(a[0] + (b[0] - a[0]) * t1), round(a[1] + (b[1] - a[1]) * t1))
            cv2.line(img, q0, q1, colour, 1, cv2.LINE_AA)


def draw_sample(sample: Sample, scale: int = 2) -> np.ndarray:
    """One sample upscaled by `scale` with its labels drawn; uint8 (H·s, W·s, 3) RGB."""
    img = cv2.resize(sample.image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    for obj in sample.objects:
        x0, y0, x1, y1 = (round(v * scale) for v in obj.box)
        if obj.reflected:
            _dashed_rect(img, (x0, y0), (x1 - 1, y1 - 1), (170, 170, 170))
            cv2.putText(img, "R", (x0 + 2, y0 + 10), _FONT, 0.35, (170, 170, 170), 1, cv2.LINE_AA)
        elif obj.cls != LED_TOWER:
            cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), CLASS_COLOURS[obj.cls], 1, cv2.LINE_AA)
            cv2.putText(
                img, CLASS_NAMES[obj.cls], (x0 + 2, max(y0 - 3, 9)), _FONT, 0.33, CLASS_COLOURS[obj.cls], 1, cv2.LINE_AA
            )
    for tower in sample.towers:
        x0, y0, x1, y1 = (round(v * scale) for v in tower.box)
        colour = (170, 170, 170) if tower.reflected else CLASS_COLOURS[LED_TOWER]
        if tower.reflected:
            _dashed_rect(img, (x0, y0), (x1 - 1, y1 - 1), colour)
        else:
            cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), colour, 1, cv2.LINE_AA)
        if tower.height_px * scale < MIN_CHIP_TOWER_PX:
            continue
        chip = 6
        cx = min(x1 + 2, img.shape[1] - chip - 1)
        for r, label in enumerate(tower.rows):
            cy = y0 + r * (chip + 1)
            if cy + chip >= img.shape[0]:
                break
            if label == NOT_VISIBLE_LABEL:
                cv2.rectangle(img, (cx, cy), (cx + chip, cy + chip), (40, 40, 40), -1)
                cv2.line(img, (cx + 1, cy + chip // 2), (cx + chip - 1, cy + chip // 2), (220, 220, 220), 1)
            else:
                cv2.rectangle(img, (cx, cy), (cx + chip, cy + chip), PALETTE[label].drive_rgb, -1)
        vis = float(np.mean(tower.row_visibility))
        text = f"{tower.height_px:.0f}px v{vis:.2f}" + (" R" if tower.reflected else "")
        cv2.putText(img, text, (x0, min(y1 + 10, img.shape[0] - 2)), _FONT, 0.3, colour, 1, cv2.LINE_AA)
    return img


def contact_sheet(samples: Sequence[Sample], cols: int = 4, scale: int = 2) -> np.ndarray:
    """A grid of labelled samples.

    Args:
        samples: the samples (all of one resolution).
        cols: grid columns (>= 1).
        scale: upscaling of each sample.

    Returns:
        uint8 (rows·H·s, cols·W·s, 3) RGB image.
    """
    if not samples:
        raise ValueError("contact_sheet needs at least one sample")
    if cols < 1:
        raise ValueError(f"cols must be >= 1, got {cols}")
    tiles = [draw_sample(s, scale) for s in samples]
    h, w = tiles[0].shape[:2]
    if any(t.shape[:2] != (h, w) for t in tiles):
        raise ValueError("contact_sheet needs samples of one resolution")
    rows = -(-len(tiles) // cols)
    sheet = np.full((rows * (h + 2), min(cols, len(tiles)) * (w + 2), 3), 32, np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, cols)
        sheet[r * (h + 2) : r * (h + 2) + h, c * (w + 2) : c * (w + 2) + w] = tile
        cv2.putText(
            sheet,
            f"seed {samples[i].seed}",
            (c * (w + 2) + 4, r * (h + 2) + h - 6),
            _FONT,
            0.35,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
    return sheet
