"""Ground-truth label types: `ObjectLabel` (a detector box) and `TowerLabel` (a tower's rows).

Reflected objects (mirror images in a wall) carry `reflected=True`: they are for metrics
only (reflection false positives) and must never become detector labels.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ledcomm.errors import StateError
from ledcomm.frame import N_ROWS, LedFrame
from ledcomm.message import Message
from ledcomm.palette import N_DATA_SYMBOLS
from ledcomm.values import is_integer, is_real
from sim_render.classes import CLASS_NAMES

NOT_VISIBLE_LABEL = -1
"""Row label for a row that is off, dead, occluded or under half visible."""

TOWER_CONDITIONS = (
    "distance_m",
    "bearing_rad",
    "elevation_rad",
    "ambient",
    "reflection",
    "blur_px",
    "noise",
    "occlusion",
    "exposure",
)
"""Keys every `TowerLabel.conditions` holds (more may follow)."""


def _sequence(value: Any) -> tuple | None:
    """`value` as a tuple, None when it is not a sequence (a number, None; a string is no sequence of numbers)."""
    if isinstance(value, (str, bytes)):
        return None
    try:
        return tuple(value)
    except TypeError:
        return None


def _check_box(box: Any, what: str) -> tuple[float, float, float, float]:
    values = _sequence(box)
    if values is None or len(values) != 4 or not all(is_real(v) for v in values):
        raise StateError(f"{what}.box must be 4 finite numbers (x0, y0, x1, y1), got {box!r}")
    x0, y0, x1, y1 = (float(v) for v in values)
    if x1 < x0 or y1 < y0:
        raise StateError(f"{what}.box must have x0 <= x1 and y0 <= y1, got {box!r}")
    return (x0, y0, x1, y1)


@dataclass(frozen=True)
class ObjectLabel:
    """One object in view.

    Attributes:
        cls: class index into `CLASS_NAMES` (robot, rat, grain, charger, led_tower).
        box: tight xyxy box of the visible pixels, image pixels.
        reflected: True for a mirror image in a wall (never a detector label).
    """

    cls: int
    box: tuple[float, float, float, float]
    reflected: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.cls, bool) or not isinstance(self.cls, int) or not 0 <= self.cls < len(CLASS_NAMES):
            raise StateError(f"ObjectLabel.cls must be an int in 0..{len(CLASS_NAMES) - 1}, got {self.cls!r}")
        object.__setattr__(self, "box", _check_box(self.box, "ObjectLabel"))
        object.__setattr__(self, "reflected", bool(self.reflected))

    @property
    def name(self) -> str:
        """Class name."""
        return CLASS_NAMES[self.cls]

    def to_json(self) -> dict[str, Any]:
        """Plain JSON form."""
        return {"cls": self.cls, "name": self.name, "box": list(self.box), "reflected": self.reflected}


@dataclass(frozen=True)
class TowerLabel:
    """Truth of one LED tower in view.

    Attributes:
        box: xyxy extent of the tower's 8 rows (the whole band, occluded parts included),
            clipped to the image.
        rows: 8 row labels, top row first: the symbol 0..5, or -1 (not visible: off, dead,
            occluded or under half visible).
        row_visibility: 8 shares in [0, 1]: visible pixels of the row / pixels it would
            cover unoccluded (out-of-frame parts count as hidden).
        frame: what the tower shows.
        message: the message the frame encodes, None if it is not a valid message.
        height_px: the 8 rows' height in the full frame, pixels (unclipped).
        reflected: True for a tower seen in a wall mirror.
        robot_index: the robot's index in its world (an integer >= 0).
        conditions: what made the view: a dict with at least `TOWER_CONDITIONS`.

    Raises:
        StateError: a malformed field, named (`TowerLabel.rows must be ...`).
    """

    box: tuple[float, float, float, float]
    rows: tuple[int, ...]
    row_visibility: tuple[float, ...]
    frame: LedFrame
    message: Message | None
    height_px: float
    reflected: bool
    robot_index: int
    conditions: dict[str, float | bool | int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "box", _check_box(self.box, "TowerLabel"))
        rows = _sequence(self.rows)
        if (
            rows is None
            or len(rows) != N_ROWS
            or not all(is_integer(r) and NOT_VISIBLE_LABEL <= r < N_DATA_SYMBOLS for r in rows)
        ):
            raise StateError(
                f"TowerLabel.rows must be 8 labels in -1..{N_DATA_SYMBOLS - 1} (integers), got {self.rows!r}"
            )
        vis = _sequence(self.row_visibility)
        if vis is None or len(vis) != N_ROWS or not all(is_real(v) and 0.0 <= v <= 1.0 for v in vis):
            raise StateError(f"TowerLabel.row_visibility must be 8 shares in [0, 1], got {self.row_visibility!r}")
        if not isinstance(self.frame, LedFrame):
            raise StateError(f"TowerLabel.frame must be an LedFrame, got {type(self.frame).__name__}")
        if self.message is not None and not isinstance(self.message, Message):
            raise StateError(f"TowerLabel.message must be a Message or None, got {type(self.message).__name__}")
        if not is_real(self.height_px) or self.height_px < 0:
            raise StateError(f"TowerLabel.height_px must be a finite number >= 0, got {self.height_px!r}")
        if not isinstance(self.reflected, (bool, np.bool_)):
            raise StateError(f"TowerLabel.reflected must be True or False, got {self.reflected!r}")
        if not is_integer(self.robot_index) or self.robot_index < 0:
            raise StateError(f"TowerLabel.robot_index must be an integer >= 0, got {self.robot_index!r}")
        if not isinstance(self.conditions, dict):
            raise StateError(f"TowerLabel.conditions must be a dict, got {type(self.conditions).__name__}")
        missing = [k for k in TOWER_CONDITIONS if k not in self.conditions]
        if missing:
            raise StateError(f"TowerLabel.conditions lacks {missing}")
        object.__setattr__(self, "rows", tuple(int(r) for r in rows))
        object.__setattr__(self, "row_visibility", tuple(float(v) for v in vis))
        object.__setattr__(self, "height_px", float(self.height_px))
        object.__setattr__(self, "reflected", bool(self.reflected))
        object.__setattr__(self, "robot_index", int(self.robot_index))

    def to_json(self) -> dict[str, Any]:
        """Plain JSON form."""
        return {
            "box": list(self.box),
            "rows": list(self.rows),
            "row_visibility": list(self.row_visibility),
            "frame": list(self.frame.symbols),
            "valid_message": self.message is not None,
            "message": self.message.to_json() if self.message is not None else None,
            "height_px": self.height_px,
            "reflected": self.reflected,
            "robot_index": self.robot_index,
            "conditions": dict(self.conditions),
        }
