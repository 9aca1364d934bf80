"""Validated types that leave the perception pipeline: `Detection` and `Observation`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ledcomm.errors import ConfigError, StateError
from ledcomm.frame import LedFrame
from ledcomm.message import Message
from ledcomm.values import is_integer, is_real
from sim_render.classes import CLASS_NAMES


def is_box(box) -> bool:
    """True for four finite real numbers (x1, y1, x2, y2) with x1 < x2 and y1 < y2."""
    try:
        ok = len(box) == 4 and all(is_real(v) for v in box)
    except TypeError:  # not a sequence
        return False
    return ok and box[0] < box[2] and box[1] < box[3]


def overlaps_frame(box, width: float, height: float) -> bool:
    """True when a box (x1, y1, x2, y2) lies at least partly inside a `width` × `height` frame."""
    return box[0] < width and box[1] < height and box[2] > 0 and box[3] > 0


@dataclass(frozen=True)
class Detection:
    """One detector box.

    Attributes:
        cls: class index into `CLASS_NAMES` (robot, rat, grain, charger, led_tower).
        box: (x1, y1, x2, y2) in pixels of the full frame, x1 < x2, y1 < y2.
        confidence: detector score in [0, 1].
    """

    cls: int
    box: tuple[float, float, float, float]
    confidence: float

    def __post_init__(self) -> None:
        if not is_integer(self.cls) or not 0 <= self.cls < len(CLASS_NAMES):
            raise StateError(f"detection class {self.cls!r}: must be an integer class index in "
                             f"0..{len(CLASS_NAMES) - 1} ({', '.join(CLASS_NAMES)})")
        if not is_box(self.box):
            raise StateError(f"detection box must be (x1, y1, x2, y2), finite, with x1 < x2, y1 < y2, got {self.box}")
        if not is_real(self.confidence) or not 0.0 <= self.confidence <= 1.0:
            raise StateError(f"detection confidence {self.confidence!r} out of [0, 1]")
        object.__setattr__(self, "cls", int(self.cls))
        object.__setattr__(self, "box", tuple(float(v) for v in self.box))
        object.__setattr__(self, "confidence", float(self.confidence))

    @property
    def name(self) -> str:
        """Class name, e.g. `led_tower`."""
        return CLASS_NAMES[self.cls]


OBSERVATION_KINDS: tuple[str, ...] = ("robot", "rat", "grain", "charger")


@dataclass(frozen=True)
class Observation:
    """What one robot perceives of one thing in view, in its own camera frame.

    Attributes:
        kind: one of `OBSERVATION_KINDS`.
        bearing_rad: angle from the optical axis, radians, positive to the left, in [-π, π].
        distance_m: estimated distance in metres (> 0).
        confidence: detection confidence in [0, 1].
        message: for robots, the decoded message, or None when decoding failed / no tower.
        frame: for robots, the row symbols read (before `ledcomm.decode`), or None.
        decode_error: why decoding failed, or None.
        track_id: identity kept by the temporal filter across frames, or None.
        box: the box it was seen in, (x1, y1, x2, y2) pixels of the frame (the tower's for
            robots whose tower was seen), or None.
        row_confidence: for robots, the probability of each row's chosen class (8 floats), or None.
    """

    kind: str
    bearing_rad: float
    distance_m: float
    confidence: float = 1.0
    message: Message | None = None
    frame: LedFrame | None = None
    decode_error: str | None = None
    track_id: int | None = None
    box: tuple[float, float, float, float] | None = None
    row_confidence: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in OBSERVATION_KINDS:
            raise StateError(f"observation kind {self.kind!r}; allowed: {', '.join(OBSERVATION_KINDS)}")
        b, d, c = self.bearing_rad, self.distance_m, self.confidence
        if not is_real(b) or not -math.pi <= b <= math.pi:
            raise StateError(f"observation bearing_rad {self.bearing_rad!r}: must be a number in [-pi, pi]")
        if not is_real(d) or d <= 0:
            raise StateError(f"observation distance_m {self.distance_m!r}: must be a finite number > 0")
        if type(b) is not float or type(d) is not float:  # numpy's, ints: plain floats from here on
            object.__setattr__(self, "bearing_rad", float(b))
            object.__setattr__(self, "distance_m", float(d))
        if not is_real(c) or not 0.0 <= c <= 1.0:
            raise StateError(f"observation confidence {self.confidence!r}: must be a number in [0, 1]")
        if self.box is not None and not is_box(self.box):
            raise StateError(f"observation box must be (x1, y1, x2, y2), finite, with x1 < x2, y1 < y2, "
                             f"got {self.box}")
        if self.message is not None and not isinstance(self.message, Message):
            raise StateError(f"observation message must be a Message or None, got {type(self.message).__name__}")
        if self.frame is not None and not isinstance(self.frame, LedFrame):
            raise StateError(f"observation frame must be an LedFrame or None, got {type(self.frame).__name__}")
        if self.message is not None and self.kind != "robot":
            raise StateError("only robots carry messages")


class ImageError(ConfigError):
    """An image or crop handed to perception is unusable: wrong dtype, shape, channels, or empty."""
