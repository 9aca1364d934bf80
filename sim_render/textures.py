"""Procedural textures for the floor and walls, made from a seeded generator.

pybullet loads textures from image files only, so `load_texture` writes the image to a
temporary file, loads it into the client and deletes the file; nothing is shipped or
downloaded, and the same generator gives the same texture.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from ledcomm.values import check_rng
from sim_render.bullet import pb


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], sigma: float) -> np.ndarray:
    noise = rng.standard_normal(shape).astype(np.float32)
    noise = cv2.GaussianBlur(noise, (0, 0), sigma)
    return noise / max(float(noise.std()), 1e-6)


def concrete_floor(rng: np.random.Generator, size: int = 1024, tiles: int = 6) -> np.ndarray:
    """Worn grey concrete: mottling, grit, a few stains and saw-cut joints; uint8 (size, size, 3) RGB."""
    check_rng(rng)
    base = np.array([150.0, 148.0, 140.0], np.float32)
    shade = 14.0 * _smooth_noise(rng, (size, size), size / 40) + 6.0 * _smooth_noise(rng, (size, size), 3.0)
    grit = 7.0 * rng.standard_normal((size, size)).astype(np.float32)
    img = base[None, None, :] + (shade + grit)[:, :, None]
    for _ in range(int(rng.integers(3, 8))):
        c = rng.integers(0, size, 2)
        axes = (int(rng.integers(size // 40, size // 10)), int(rng.integers(size // 40, size // 10)))
        stain = np.zeros((size, size), np.float32)
        cv2.ellipse(stain, (int(c[0]), int(c[1])), axes, float(rng.uniform(0, 180)), 0, 360, 1.0, -1)
        img -= (cv2.GaussianBlur(stain, (0, 0), size / 100) * float(rng.uniform(8, 25)))[:, :, None]
    step = size // tiles
    for k in range(1, tiles):
        img[k * step - 1 : k * step + 1, :] *= 0.55
        img[:, k * step - 1 : k * step + 1] *= 0.55
    return np.clip(img, 0, 255).astype(np.uint8)


def painted_wall(rng: np.random.Generator, width: int = 1024, height: int = 256, panels: int = 3) -> np.ndarray:
    """Painted wall panels with seams, faint scuffs and a dark skirting board; uint8 (height, width, 3) RGB."""
    check_rng(rng)
    base = np.array([205.0, 204.0, 196.0], np.float32)
    shade = 5.0 * _smooth_noise(rng, (height, width), 12.0) + 2.5 * rng.standard_normal((height, width))
    img = base[None, None, :] + shade[:, :, None].astype(np.float32)
    step = width // panels
    for k in range(1, panels):
        img[:, k * step - 2 : k * step + 2] *= 0.7
    for _ in range(int(rng.integers(4, 10))):
        x, y = int(rng.integers(0, width)), int(rng.integers(height // 2, height))
        cv2.line(img, (x, y), (x + int(rng.integers(10, 60)), y + int(rng.integers(-4, 4))), (150, 150, 145), 1)
    img[:, :, :] = img
    skirting = height // 10
    img[-skirting:, :] = np.array([70.0, 70.0, 72.0], np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def hall_wall(rng: np.random.Generator, width: int = 1024, height: int = 256, bays: int = 8) -> np.ndarray:
    """The warehouse hall around the arena: ribbed metal cladding over a block base, doors; uint8 RGB."""
    check_rng(rng)
    tint = np.array([120.0, 124.0, 128.0], np.float32) + rng.uniform(-10, 10, 3).astype(np.float32)
    x = np.arange(width, dtype=np.float32)
    ribs = 10.0 * np.sin(x * (2.0 * np.pi / 12.0))[None, :]
    grime = 12.0 * _smooth_noise(rng, (height, width), 20.0) + 3.0 * rng.standard_normal((height, width))
    img = tint[None, None, :] + (ribs + grime)[:, :, None].astype(np.float32)
    base = height * 2 // 5
    img[-base:, :] = (
        np.array([105.0, 102.0, 96.0], np.float32) + 8.0 * _smooth_noise(rng, (base, width), 2.0)[:, :, None]
    )
    img[-base::16, :] *= 0.75
    step = width // bays
    for k in range(bays):
        img[:, k * step : k * step + 4] *= 0.5  # columns
        if rng.random() < 0.35:
            x0 = k * step + int(rng.integers(10, max(11, step - 60)))
            img[height // 3 :, x0 : x0 + 50] = np.array([70.0, 80.0, 95.0], np.float32)  # a door
    return np.clip(img, 0, 255).astype(np.uint8)


def ceiling(rng: np.random.Generator, size: int = 512, lights: int = 4) -> np.ndarray:
    """Dark hall ceiling with rows of light panels; uint8 (size, size, 3) RGB."""
    check_rng(rng)
    img = np.full((size, size, 3), 55.0, np.float32) + (6.0 * _smooth_noise(rng, (size, size), 6.0))[:, :, None]
    step = size // lights
    for i in range(lights):
        for j in range(lights):
            cy, cx = i * step + step // 2, j * step + step // 2
            img[cy - 6 : cy + 6, cx - step // 4 : cx + step // 4] = 250.0
    return np.clip(img, 0, 255).astype(np.uint8)


def load_texture(client: int, rgb: np.ndarray) -> int:
    """Load an RGB uint8 image into a pybullet client as a texture; returns its id."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "texture.png"
        if not cv2.imwrite(str(path), rgb[:, :, ::-1]):  # pragma: no cover - disk full
            raise OSError(f"cannot write texture to {path}")
        texture = pb.loadTexture(str(path), physicsClientId=client)
    if texture < 0:  # pragma: no cover - pybullet reads any PNG
        raise RuntimeError("pybullet could not load a generated texture")
    return texture
