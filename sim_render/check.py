"""`check_sample`: the invariants every rendered sample's labels must satisfy.

In the spirit of Gymnasium's `check_env`: the tests run it over many seeds, and a dataset
writer may run it on what it is about to store.
"""

from __future__ import annotations

import math

from ledcomm.codec import decode
from ledcomm.errors import DecodeError, StateError
from ledcomm.palette import Symbol
from sim_render.annotate import MIN_ROW_VISIBILITY
from sim_render.labels import NOT_VISIBLE_LABEL
from sim_render.sample import Sample


def check_sample(sample: Sample) -> None:
    """Raise `StateError` naming the first broken invariant of `sample`'s labels.

    Checked: boxes lie inside the image and are not empty; a row label is its frame's
    symbol or not visible, never a symbol on an off row or a row under half visible; the
    message is exactly what the frame decodes to; occlusion matches the row visibility;
    conditions are finite; reflected labels agree with the frame's `reflection` flag.
    """
    h, w = sample.image.shape[:2]
    for i, obj in enumerate(sample.objects):
        x0, y0, x1, y1 = obj.box
        if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
            raise StateError(f"objects[{i}]: box {obj.box} is empty or outside the {w}x{h} image")
    for i, tower in enumerate(sample.towers):
        x0, y0, x1, y1 = tower.box
        if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
            raise StateError(f"towers[{i}]: box {tower.box} is empty or outside the {w}x{h} image")
        for r, (label, sym, vis) in enumerate(zip(tower.rows, tower.frame.symbols, tower.row_visibility, strict=True)):
            if label == NOT_VISIBLE_LABEL:
                continue
            if label != sym or sym == Symbol.OFF or vis < MIN_ROW_VISIBILITY:
                raise StateError(f"towers[{i}].rows[{r}] = {label}, but the row shows {sym} at visibility {vis:.2f}")
        try:
            truth = decode(tower.frame)
        except DecodeError:
            truth = None
        if tower.message != truth:
            raise StateError(f"towers[{i}].message {tower.message} is not what its frame decodes to ({truth})")
        occlusion = 1.0 - sum(tower.row_visibility) / len(tower.row_visibility)
        if abs(tower.conditions["occlusion"] - occlusion) > 1e-9:
            raise StateError(f"towers[{i}]: occlusion {tower.conditions['occlusion']} != 1 - mean visibility")
        for key, value in tower.conditions.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise StateError(f"towers[{i}].conditions[{key!r}] is not finite: {value}")
    has_reflected = any(o.reflected for o in sample.objects) or any(t.reflected for t in sample.towers)
    if has_reflected and not sample.conditions.get("reflection", False):
        raise StateError("reflected labels present but conditions['reflection'] is false")
