"""Validated types that leave the perception pipeline: `Detection` and `Observation`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ledcomm.errors import ConfigError, StateError
from ledcomm.frame import LedFrame
from ledcomm.message import Message
from sim_render.classes import CLASS_NAMES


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
        if not 0 <= int(self.cls) < len(CLASS_NAMES):
            raise StateError(f"detection class {self.cls} out of range 0..{len(CLASS_NAMES) - 1}")
        box = tuple(float(v) for v in self.box)
        if len(box) != 4 or any(math.isnan(v) for v in box) or not (box[0] < box[2] and box[1] < box[3]):
            raise StateError(f"detection box must be (x1, y1, x2, y2) with x1 < x2, y1 < y2, got {self.box}")
        if not 0.0 <= float(self.confidence) <= 1.0:
            raise StateError(f"detection confidence {self.confidence} out of [0, 1]")
        object.__setattr__(self, "cls", int(self.cls))
        object.__setattr__(self, "box", box)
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
        b, d, c = float(self.bearing_rad), float(self.distance_m), float(self.confidence)
        if math.isnan(b) or not -math.pi <= b <= math.pi:
            raise StateError(f"observation bearing_rad {self.bearing_rad} out of [-pi, pi]")
        if math.isnan(d) or d <= 0:
            raise StateError(f"observation distance_m {self.distance_m} must be > 0")
        if math.isnan(c) or not 0.0 <= c <= 1.0:
            raise StateError(f"observation confidence {self.confidence} out of [0, 1]")
        if self.message is not None and self.kind != "robot":
            raise StateError("only robots carry messages")


class ImageError(ConfigError):
    """An image or crop handed to perception is unusable: wrong dtype, shape, channels, or empty."""
