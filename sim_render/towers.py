"""LED tower geometry seen by a camera: LED positions, emission, row areas, tower boxes.

Pure numpy over a `TowerState` snapshot; used by rendering (emission in post-processing,
since pybullet has no emissive materials) and by ground truth (unoccluded row areas).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ledcomm.frame import LEDS_PER_ROW, N_ROWS, LedFrame
from ledcomm.palette import PALETTE, Symbol
from sim_render.camera import Camera
from sim_render.config import RobotGeometry
from sim_render.effects import GAMMA

LED_ANGLES = np.arange(LEDS_PER_ROW) * (2.0 * math.pi / LEDS_PER_ROW)
"""Azimuth of a row's LEDs relative to the robot heading: 0°, 120°, 240°."""

LED_LINEAR = (np.array([c.camera_rgb for c in PALETTE], np.float32) / 255.0) ** GAMMA
"""(7, 3) linear camera-space colour per symbol (row 6, off, is never emitted)."""

GLOW_SIGMA_RAD = math.radians(40.0)
"""Angular spread of an LED's glow along the row (diffusing plastic)."""

GLOW_LEVEL = 0.12
"""Glow of the row surface next to an LED, relative to the LED's own spot."""

GLOW_HEIGHT = 0.3
"""Vertical spread (sigma) of the glow as a share of the row pitch: rows stay apart."""

PSF_PX = 0.5
"""Optical point-spread sigma in pixels: an LED smaller than this spreads over it."""

_SEGMENTS = 32


@lru_cache(maxsize=16)
def row_centres(geometry: RobotGeometry) -> np.ndarray:
    """(8,) height of each row's centre above the floor, metres, top row first (read-only)."""
    z = np.array([sum(geometry.row_z(r)) / 2.0 for r in range(N_ROWS)])
    z.flags.writeable = False
    return z


@dataclass(frozen=True)
class TowerState:
    """Snapshot of one robot's tower when a frame was rendered.

    Attributes:
        body: pybullet body id.
        index: robot index in the world (order of `add_robot`).
        geometry: the robot geometry.
        x, y: position in metres; yaw: heading in radians.
        frame: the symbols shown.
        dead: (8, 3) bool, True where an LED is dead (shows off).
    """

    body: int
    index: int
    geometry: RobotGeometry
    x: float
    y: float
    yaw: float
    frame: LedFrame
    dead: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        """(3,) centre of the 8-row band (on the axis, mid height)."""
        g = self.geometry
        return np.array([self.x, self.y, g.body_height_m + g.tower_height_m / 2.0])

    def led_geometry(self) -> tuple[np.ndarray, np.ndarray]:
        """LED centres (8, 3, 3) and outward unit normals (8, 3, 3), world frame."""
        g = self.geometry
        angles = self.yaw + LED_ANGLES
        normal = np.stack([np.cos(angles), np.sin(angles), np.zeros(LEDS_PER_ROW)], axis=-1)
        z = row_centres(g)
        pos = np.empty((N_ROWS, LEDS_PER_ROW, 3))
        pos[..., 0] = self.x + g.tower_radius_m * normal[None, :, 0]
        pos[..., 1] = self.y + g.tower_radius_m * normal[None, :, 1]
        pos[..., 2] = z[:, None]
        return pos, np.broadcast_to(normal, (N_ROWS, LEDS_PER_ROW, 3))

    def led_weights(self, eye: np.ndarray, geometry: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """(8, 3) how much of each LED faces a viewer at `eye` (cosine, 0 when facing away).

        Args:
            geometry: `led_geometry()` if already computed.
        """
        pos, normal = geometry if geometry is not None else self.led_geometry()
        view = eye - pos
        view /= np.linalg.norm(view, axis=-1, keepdims=True)
        return np.maximum((view * normal).sum(axis=-1), 0.0)

    def lit_fraction(self, eye: np.ndarray) -> np.ndarray:
        """(8,) share of each row's light towards `eye` that comes from live LEDs (0 for off rows)."""
        w = self.led_weights(eye)
        on = np.array([s != Symbol.OFF for s in self.frame.symbols])[:, None] & ~self.dead
        total = w.sum(axis=1)
        return np.where(total > 0, (w * on).sum(axis=1) / np.maximum(total, 1e-12), 0.0)


@dataclass(frozen=True)
class TowerView:
    """Where a tower's 8 rows land in an image, had nothing occluded them.

    Attributes:
        box: (4,) xyxy extent of the 8 rows' camera-facing surface, pixels, unclipped.
        height_px: vertical extent of the 8 rows in the full frame, pixels.
    """

    box: np.ndarray
    height_px: float


_RING = np.stack([np.cos(np.arange(_SEGMENTS) * 2 * math.pi / _SEGMENTS),
                  np.sin(np.arange(_SEGMENTS) * 2 * math.pi / _SEGMENTS)], axis=-1)  # fmt: skip


def tower_view(state: TowerState, camera: Camera) -> TowerView | None:
    """Project a tower's row band; None when none of its camera-facing surface is in front of the camera.

    The band's side surface projects inside the projections of its top and bottom rims
    (each point lies on a vertical segment between them), so the camera-facing arcs of
    the two rims give its extent.
    """
    g = state.geometry
    rim = np.array([state.x, state.y]) + g.tower_radius_m * _RING
    to_eye = camera.position[:2] - rim
    facing = (_RING * to_eye).sum(axis=1) >= 0.0
    if not facing.any():
        return None
    top = g.body_height_m + g.tower_height_m
    arc = rim[facing]
    pts = np.concatenate(
        [np.column_stack([arc, np.full(len(arc), top)]), np.column_stack([arc, np.full(len(arc), g.body_height_m)])]
    )
    uv, z = camera.project(pts)
    if not (z > camera.near).all():
        if not (z > camera.near).any():
            return None
        uv = uv[z > camera.near]
    box = np.array([uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()])
    return TowerView(box, float(box[3] - box[1]))


_PATCH = 3
"""Half size of the fixed pixel patch that small LED spots are splatted into together."""


def add_led_spots(
    radiance: np.ndarray, camera: Camera, depth: np.ndarray, states: list[TowerState], gain: float
) -> None:
    """Add the LED spots of every tower to `radiance` (H, W, 3 linear), in place.

    Each live LED is a Gaussian splat whose footprint is the LED's projected size widened
    by the optics (`PSF_PX`), energy-preserving so that far LEDs get dimmer and smaller,
    gated by the depth buffer so that whatever stands in front of an LED hides it. Small
    spots (the common case) are splatted in one vectorised pass; large ones one by one.
    """
    if not states:
        return
    h, w = depth.shape
    eye = camera.position
    pos, wt, tol, led_r, colour = [], [], [], [], []
    for state in states:
        sym = np.array(state.frame.symbols)
        lit = (sym != Symbol.OFF)[:, None] & ~state.dead
        if not lit.any():
            continue
        geometry = state.led_geometry()
        p = geometry[0]
        weight = state.led_weights(eye, geometry)
        live = lit & (weight > 0.02)
        if not live.any():
            continue
        rr, _kk = np.nonzero(live)
        pos.append(p[live])
        wt.append(weight[live])
        tol.append(np.full(len(rr), state.geometry.tower_radius_m + 0.01))
        led_r.append(np.full(len(rr), state.geometry.led_radius_m))
        colour.append(LED_LINEAR[sym[rr]])
    if not pos:
        return
    uv, z = camera.project(np.concatenate(pos))
    wt_a, tol_a, colour_a = np.concatenate(wt), np.concatenate(tol), np.concatenate(colour)
    front = z > camera.near
    rho = 0.6 * camera.fx * np.concatenate(led_r) / np.where(front, z, 1.0)
    sx, sy = np.hypot(rho * wt_a, PSF_PX), np.hypot(rho, PSF_PX)
    amp = gain * wt_a * (rho * wt_a) * rho / (sx * sy)
    u, v = uv[:, 0], uv[:, 1]
    reach = 3.0 * np.maximum(sx, sy)
    onscreen = front & (u + reach > 0) & (u - reach < w) & (v + reach > 0) & (v - reach < h)
    small = onscreen & (reach <= _PATCH)
    if small.any():
        offs = np.arange(-_PATCH, _PATCH + 1)
        cx, cy = np.floor(u[small]).astype(np.int64), np.floor(v[small]).astype(np.int64)
        px = cx[:, None] + offs[None, :]
        py = cy[:, None] + offs[None, :]
        gx = np.exp(-0.5 * ((px + 0.5 - u[small, None]) / sx[small, None]) ** 2)
        gy = np.exp(-0.5 * ((py + 0.5 - v[small, None]) / sy[small, None]) ** 2)
        okx, oky = (px >= 0) & (px < w), (py >= 0) & (py < h)
        pxc, pyc = np.clip(px, 0, w - 1), np.clip(py, 0, h - 1)
        patch = gy[:, :, None] * gx[:, None, :] * (oky[:, :, None] & okx[:, None, :])
        seen = depth[pyc[:, :, None], pxc[:, None, :]] >= (z[small] - tol_a[small])[:, None, None]
        value = (patch * seen * amp[small, None, None])[..., None] * colour_a[small, None, None, :]
        flat = (pyc[:, :, None] * w + pxc[:, None, :]).reshape(-1)
        np.add.at(radiance.reshape(-1, 3), flat, value.reshape(-1, 3).astype(np.float32))
    for i in np.nonzero(onscreen & ~small)[0]:
        x0, x1 = max(int(u[i] - reach[i]), 0), min(int(u[i] + reach[i]) + 2, w)
        y0, y1 = max(int(v[i] - reach[i]), 0), min(int(v[i] + reach[i]) + 2, h)
        gx = np.exp(-0.5 * ((np.arange(x0, x1) + 0.5 - u[i]) / sx[i]) ** 2)
        gy = np.exp(-0.5 * ((np.arange(y0, y1) + 0.5 - v[i]) / sy[i]) ** 2)
        spot = (gy[:, None] * gx[None, :]) * (depth[y0:y1, x0:x1] >= z[i] - tol_a[i])
        radiance[y0:y1, x0:x1] += (amp[i] * spot)[:, :, None].astype(np.float32) * colour_a[i]


def add_row_glow(
    radiance: np.ndarray,
    camera: Camera,
    depth: np.ndarray,
    seg: np.ndarray,
    states: list[TowerState],
    gain: float,
    boxes: dict[tuple[int, int], tuple[int, int, int, int]] | None = None,
) -> None:
    """Light the visible row surfaces next to live LEDs (the ring glows around each LED), in place.

    Every row pixel is back-projected to the tower surface; its glow falls off with the
    angle to the nearest live LED of its row, so a dead LED leaves a dark arc.

    Args:
        boxes: the frame's (body, link) pixel boxes if known (`segmentation.label_boxes`):
            then only each tower's rows' box is scanned, not the whole frame.
    """
    h, w = seg.shape
    pixel_to_ray = (camera.pose[:3, :3] @ np.linalg.inv(camera.intrinsics)).T
    eye = camera.pose[:3, 3]
    spacing = 2.0 * math.pi / LEDS_PER_ROW
    for state in states:
        sym = np.array(state.frame.symbols)
        live = (sym != Symbol.OFF)[:, None] & ~state.dead
        if not live.any():
            continue
        if boxes is None:
            x0, y0, x1, y1 = 0, 0, w, h
        else:
            rows = [boxes[(state.body, r)] for r in range(N_ROWS) if (state.body, r) in boxes]
            if not rows:
                continue
            a = np.array(rows)
            x0, y0, x1, y1 = a[:, 0].min(), a[:, 1].min(), a[:, 2].max(), a[:, 3].max()
        sub = seg[y0:y1, x0:x1]
        link_field = sub >> 24  # link + 1; -1 where nothing was hit
        ys, xs = np.nonzero((link_field >= 1) & (link_field <= N_ROWS) & ((sub & 0xFFFFFF) == state.body))
        if len(ys) == 0:
            continue
        ys, xs = ys + y0, xs + x0
        rr = (seg[ys, xs] >> 24) - 1
        z = depth[ys, xs].astype(np.float64)
        wp = (np.stack([xs + 0.5, ys + 0.5, np.ones_like(z)], axis=-1) @ pixel_to_ray) * z[:, None] + eye
        phi = np.arctan2(wp[:, 1] - state.y, wp[:, 0] - state.x) - state.yaw
        if state.dead.any():
            diff = np.abs((phi[:, None] - LED_ANGLES[None, :] + math.pi) % (2.0 * math.pi) - math.pi)
            nearest = np.where(live[rr], diff, math.pi).min(axis=1)
        else:  # every LED of a lit row is live: the nearest is within half the spacing
            nearest = np.abs((phi + spacing / 2.0) % spacing - spacing / 2.0)
        dz = (wp[:, 2] - row_centres(state.geometry)[rr]) / (GLOW_HEIGHT * state.geometry.row_pitch_m)
        glow = np.exp(-0.5 * ((nearest / GLOW_SIGMA_RAD) ** 2 + dz**2)) * (gain * GLOW_LEVEL)
        glow *= live[rr, 0] | live[rr, 1] | live[rr, 2]
        radiance[ys, xs] += glow[:, None].astype(np.float32) * LED_LINEAR[sym[rr]]


_VIS_ANGLES = 36
_VIS_HEIGHTS = 4


def row_visibility(state: TowerState, camera: Camera, depth: np.ndarray, flip: bool = False) -> np.ndarray:
    """(8,) share of each row's camera-facing surface that the camera sees.

    Points spread over each row's camera-facing half are projected and depth-tested
    against the rendered depth buffer, weighted by how squarely they face the camera
    (their share of image area). Points outside the image count as hidden. The test works
    at any tower size, down to rows thinner than a pixel, and uses the same depth
    tolerance that gates the LED spots, so labels and LED pixels agree.

    Args:
        state: the tower.
        camera: the camera (for a mirror pass: the mirrored camera).
        depth: (H, W) depth buffer in metres as seen in the image; -inf where nothing of
            this view may show (a mirror pass outside its wall).
        flip: the image is the camera's view flipped left-right (mirror passes).
    """
    g = state.geometry
    theta = (np.arange(_VIS_ANGLES) + 0.5) * (2.0 * math.pi / _VIS_ANGLES)
    normal = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    surface = np.array([state.x, state.y]) + g.tower_radius_m * normal
    to_eye = camera.position[:2] - surface
    facing = (normal * to_eye).sum(axis=-1)
    dist = np.linalg.norm(np.concatenate([to_eye, np.full((_VIS_ANGLES, 1), 0.0)], axis=1), axis=1)
    weight = np.maximum(facing / np.maximum(dist, 1e-9), 0.0)
    keep = weight > 0
    theta, surface, weight = theta[keep], surface[keep], weight[keep]
    frac = (np.arange(_VIS_HEIGHTS) + 0.5) / _VIS_HEIGHTS
    z = (row_centres(g) - 0.5 * g.row_pitch_m)[:, None] + frac[None, :] * g.row_pitch_m  # (8, heights)
    pts = np.empty((N_ROWS, _VIS_HEIGHTS, len(theta), 3))
    pts[..., 0] = surface[None, None, :, 0]
    pts[..., 1] = surface[None, None, :, 1]
    pts[..., 2] = z[:, :, None]
    uv, zc = camera.project(pts)
    h, w = depth.shape
    u = w - uv[..., 0] if flip else uv[..., 0]
    v = uv[..., 1]
    inside = (zc > camera.near) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    ui = np.clip(u, 0, w - 1).astype(np.int64)
    vi = np.clip(v, 0, h - 1).astype(np.int64)
    seen = inside & (depth[vi, ui] >= zc - (g.tower_radius_m + 0.01))
    wts = np.broadcast_to(weight, seen.shape)
    return (wts * seen).sum(axis=(1, 2)) / wts.sum(axis=(1, 2))
