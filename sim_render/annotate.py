"""Ground truth from the segmentation buffers of a `Render`.

Objects get tight boxes of their visible pixels; towers get per-row visibility (the
visible share of each row's camera-facing surface, depth-tested against the render, see
`sim_render.towers.row_visibility`), row labels and viewing conditions. Mirror passes yield the same
labels flagged `reflected`, in the flipped (image) coordinates.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ledcomm.codec import decode
from ledcomm.errors import DecodeError
from ledcomm.frame import N_ROWS
from ledcomm.palette import Symbol
from sim_render.camera import Camera
from sim_render.classes import LED_TOWER
from sim_render.labels import NOT_VISIBLE_LABEL, ObjectLabel, TowerLabel
from sim_render.segmentation import Boxes, label_boxes
from sim_render.towers import TowerState, row_visibility, tower_view

if TYPE_CHECKING:
    from sim_render.world import Render, World

MIN_OBJECT_PX = 4
"""An object needs at least this many visible pixels to be labelled."""

MIN_ROW_VISIBILITY = 0.5
"""A row under this visible share reads as not visible."""


def _pass_labels(seg: np.ndarray, box: tuple[int, int, int, int]) -> tuple[Boxes, dict[tuple[int, int], int]]:
    """`label_boxes` of a mirror pass, computed on the wall's box only (the rest is empty)."""
    x0, y0, x1, y1 = box
    boxes, sizes = label_boxes(seg[y0:y1, x0:x1])
    return {k: (a + x0, b + y0, c + x0, d + y0) for k, (a, b, c, d) in boxes.items()}, sizes


def _union(boxes: list[tuple[int, int, int, int]]) -> tuple[float, float, float, float]:
    a = np.array(boxes)
    return (float(a[:, 0].min()), float(a[:, 1].min()), float(a[:, 2].max()), float(a[:, 3].max()))


def _flip(box: tuple[float, float, float, float], width: int) -> tuple[float, float, float, float]:
    x0, y0, x1, y1 = box
    return (width - x1, y0, width - x0, y1)


def _wrap(angle: float) -> float:
    return float((angle + math.pi) % (2.0 * math.pi) - math.pi)


def _tower_label(
    state: TowerState,
    camera: Camera,
    depth: np.ndarray,
    boxes: dict[tuple[int, int], tuple[int, int, int, int]],
    reflected: bool,
    frame_conditions: dict[str, float | bool | int],
) -> TowerLabel | None:
    view = tower_view(state, camera)
    if view is None:
        return None
    vis = row_visibility(state, camera, depth, flip=reflected)
    if vis.sum() <= 0:
        return None
    w, h = camera.width, camera.height
    lit = state.lit_fraction(camera.position)
    rows = tuple(
        int(s) if (v >= MIN_ROW_VISIBILITY and s != Symbol.OFF and lf >= 0.5) else NOT_VISIBLE_LABEL
        for s, v, lf in zip(state.frame.symbols, vis, lit, strict=True)
    )
    x0, y0, x1, y1 = _flip(tuple(view.box), w) if reflected else tuple(view.box)
    box = (max(0.0, x0), max(0.0, y0), min(float(w), x1), min(float(h), y1))
    if box[2] <= box[0] or box[3] <= box[1]:
        seen = [boxes[(state.body, r)] for r in range(N_ROWS) if (state.body, r) in boxes]
        if not seen:
            return None
        box = _union(seen)
    centre = state.centre
    eye = camera.position
    distance = float(np.linalg.norm(centre - eye))
    pc = camera.to_camera(centre)
    bearing = math.atan2(pc[0], pc[2]) * (-1.0 if reflected else 1.0)
    try:
        message = decode(state.frame)
    except DecodeError:
        message = None
    conditions: dict[str, float | bool | int] = {
        "distance_m": distance,
        "bearing_rad": float(bearing),
        "elevation_rad": float(math.asin(max(-1.0, min(1.0, (centre[2] - eye[2]) / max(distance, 1e-9))))),
        "aspect_rad": _wrap(math.atan2(eye[1] - state.y, eye[0] - state.x) - state.yaw),
        "occlusion": float(1.0 - vis.mean()),
        "dead_leds": int(state.dead.sum()),
        **frame_conditions,
    }
    return TowerLabel(
        box=box,
        rows=rows,
        row_visibility=tuple(float(v) for v in vis),
        frame=state.frame,
        message=message,
        height_px=view.height_px,
        reflected=reflected,
        robot_index=state.index,
        conditions=conditions,
    )


def annotate(world: World, render: Render) -> tuple[tuple[ObjectLabel, ...], tuple[TowerLabel, ...]]:
    """Labels for every object and tower visible in `render`, direct and reflected.

    Returns:
        objects: direct objects first, then reflected ones (`reflected=True`).
        towers: one `TowerLabel` per tower with any visible row pixel, same order.
    """
    conditions = render.conditions
    frame_conditions = {
        "ambient": conditions["ambient"],
        "reflection": conditions["reflection"],
        "blur_px": conditions["blur_px"],
        "defocus_px": conditions["defocus_px"],
        "noise": conditions["noise"],
        "exposure": conditions["exposure"],
        "led_gain": conditions["led_gain"],
        "jpeg_quality": conditions["jpeg_quality"],
    }
    views = [(render.camera, render.depth, False, render.labels)]
    views += [(p.camera, p.depth, True, _pass_labels(p.seg, p.box)) for p in render.passes]
    objects: list[ObjectLabel] = []
    towers: list[TowerLabel] = []
    for camera, depth, reflected, (boxes, sizes) in views:
        per_body: dict[int, list[tuple[int, int]]] = {}
        for body, link in boxes:
            per_body.setdefault(body, []).append((body, link))
        for body, keys in sorted(per_body.items()):
            cls = world.classes.get(body)
            if cls is None or sum(sizes[k] for k in keys) < MIN_OBJECT_PX:
                continue
            objects.append(ObjectLabel(cls, _union([boxes[k] for k in keys]), reflected))
        for state in render.towers:
            rows = [(state.body, r) for r in range(N_ROWS) if (state.body, r) in boxes]
            if sum(sizes[k] for k in rows) >= MIN_OBJECT_PX:
                objects.append(ObjectLabel(LED_TOWER, _union([boxes[k] for k in rows]), reflected))
            label = _tower_label(state, camera, depth, boxes, reflected, frame_conditions)
            if label is not None:
                towers.append(label)
    return tuple(objects), tuple(towers)
