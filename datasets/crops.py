"""LED tower crops: the one crop geometry shared by dataset generation and inference.

The perception pipeline applies `crop_tower` to every YOLO `led_tower` box, and the
dataset writer applies it to every true tower box, so the decoder sees the same kind
of crop when it trains and when it runs.

Geometry: the box is grown by `margin` (a fraction of its size, on every side) to take
in the LED halo, then widened or heightened — never squeezed — to the output aspect ratio
(`width / height`, 1:3 by default, upright like a tower), centred on the box centre.
Parts outside the frame are filled with `pad_value`. The region is then resized to
`width × height` (area averaging when shrinking, bilinear when enlarging). Boxes are
given in pixels of the full frame, `(x1, y1, x2, y2)`, x2/y2 exclusive.

A tower cut by the frame edge has a clipped box (true boxes and detections alike), which
would centre the crop on the visible part and shift every row. So a box that touches the
frame on one axis only is first completed past that edge to the tower's shape as the camera
sees it (`CropGeometry.tower_aspect` and `aspect_taper`): the rows keep their places in the
crop and the part outside the frame is padding, which the decoder reads as "not visible".
Near towers look relatively taller than far ones (the camera sees the 8-row band's near
face but the tower's whole width); `aspect_taper` lets the aspect fall with the box's width:
`height = width × (1 / tower_aspect + aspect_taper × width / frame_height)` (see
`TAPERED_GEOMETRY`; the default keeps it fixed).

A box a vertical and a horizontal frame edge cut at once (a tower right in front of the camera)
tells neither the tower's width nor its height. With `complete_corners` (see `CORNER_GEOMETRY`)
it is grown past both cut edges to the least the tower can be: as tall as its visible width
implies and as wide as its visible height implies (each at least what is visible), so the rows
move toward their places; without it, such a box is cut as it is.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from ledcomm.errors import ConfigError, reject_unknown
from ledcomm.values import is_integer, is_number, is_real


@dataclass(frozen=True)
class CropGeometry:
    """How a tower box becomes a decoder input.

    Attributes:
        width: crop width in pixels (>= 4).
        height: crop height in pixels (>= 8); 8 rows, so at least one pixel a row.
        margin: fraction of the box height / width added on each side, in [0, 2].
        pad_value: grey level 0..255 that fills parts of the region outside the frame.
        tower_aspect: width / height of the 8-row band as the camera sees it (of a far tower
            when `aspect_taper` > 0), used to complete boxes cut by the frame edge (0.56 is
            the median over `nominal` renders, 5–95 % range 0.50–0.65); None: crop clipped
            boxes as they are.
        aspect_taper: how the aspect falls as the box widens (see the module docstring);
            0 keeps it fixed.
        complete_corners: also complete boxes cut at a corner of the frame (one vertical and
            one horizontal edge) to their least full size (see the module docstring); needs
            `tower_aspect`.
    """

    width: int = 32
    height: int = 96
    margin: float = 0.2
    pad_value: int = 0
    tower_aspect: float | None = 0.56
    aspect_taper: float = 0.0
    complete_corners: bool = False

    def __post_init__(self) -> None:
        for name, low in (("width", 4), ("height", 8)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ConfigError(f"crop {name} must be an int >= {low}, got {v!r}")
        if not (is_real(self.margin) and 0.0 <= self.margin <= 2.0):  # True is no margin
            raise ConfigError(f"crop margin must be in [0, 2], got {self.margin!r}")
        pv = self.pad_value
        if isinstance(pv, bool) or not isinstance(pv, (int, np.integer)) or not 0 <= pv <= 255:
            raise ConfigError(f"crop pad_value must be an int in 0..255, got {pv!r}")
        ta = self.tower_aspect
        if ta is not None and not (isinstance(ta, (int, float)) and not isinstance(ta, bool) and 0.05 <= ta <= 20.0):
            raise ConfigError(f"crop tower_aspect must be None or a number in [0.05, 20], got {ta!r}")
        tt = self.aspect_taper
        if isinstance(tt, bool) or not isinstance(tt, (int, float)) or not 0.0 <= tt <= 10.0:
            raise ConfigError(f"crop aspect_taper must be a number in [0, 10], got {tt!r}")
        if not isinstance(self.complete_corners, bool):
            raise ConfigError(f"crop complete_corners must be true or false, got {self.complete_corners!r}")
        if self.complete_corners and ta is None:
            raise ConfigError("crop complete_corners needs a tower_aspect to complete boxes with")

    def tower_height(self, box_width: float, frame_height: int) -> float:
        """The whole 8-row band's height in pixels for a tower box `box_width` pixels wide."""
        return box_width / self.tower_aspect + self.aspect_taper * box_width * box_width / frame_height

    def tower_width(self, box_height: float, frame_height: int) -> float:
        """The tower box's width in pixels for a whole band `box_height` pixels tall (`tower_height` inverted)."""
        if self.aspect_taper == 0.0:
            return box_height * self.tower_aspect
        k = self.aspect_taper / frame_height
        a = 1.0 / self.tower_aspect
        return (math.sqrt(a * a + 4.0 * k * box_height) - a) / (2.0 * k)

    def to_dict(self) -> dict:
        """JSON-ready dict (stored in the dataset card, so a decoder knows its input)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> CropGeometry:
        """Inverse of `to_dict`.

        A dict without `tower_aspect` describes crops cut before boxes were completed at
        the frame edge, so it reads as `tower_aspect=None`; one without `aspect_taper`,
        crops cut before the taper, so it reads as `aspect_taper=0`; one without
        `complete_corners`, crops cut before corners were completed (False).

        Raises:
            ConfigError: unknown keys or invalid values.
        """
        data = {"tower_aspect": None, "aspect_taper": 0.0, "complete_corners": False, **data}
        reject_unknown(data, [f.name for f in fields(cls)], "crop geometry")
        return cls(**data)


DEFAULT_GEOMETRY = CropGeometry()

TAPERED_GEOMETRY = CropGeometry(tower_aspect=0.6, aspect_taper=0.87)
"""The default with a tapered aspect: the least-squares fit of the towers cut by the frame's top or
bottom in the first six training sets of `make weights` (2,196 towers, their full height known from the
labels). It completes such towers of the evaluation renders to 0.99 of their height (median; 10–90 %:
0.92–1.09) where the fixed 0.56 gives 0.93 (0.84–1.04); a decoder trained on it read the rows no
better (detectors/weights/README.md, "Tapered crop completion"), so it is not the default."""

CORNER_GEOMETRY = CropGeometry(complete_corners=True)
"""The default that also completes towers cut at a corner of the frame to their least full size."""

EDGE_TOLERANCE_PX = 2.0
"""A box side within this many pixels of the frame edge counts as cut by it."""


def cut_edges(box, frame_width: int, frame_height: int) -> tuple[bool, bool, bool, bool]:
    """Which frame edges cut a box `(x1, y1, x2, y2)`: (top, bottom, left, right), within `EDGE_TOLERANCE_PX`."""
    x1, y1, x2, y2 = (float(v) for v in box)
    tol = EDGE_TOLERANCE_PX
    return y1 <= tol, y2 >= frame_height - tol, x1 <= tol, x2 >= frame_width - tol


def grow_past_cut(box, tall: float, wide: float, top: bool, left: bool) -> tuple[float, float, float, float]:
    """`box` grown to `tall` past its cut top (else bottom) edge and to `wide` past its cut left (else right) edge."""
    x1, y1, x2, y2 = (float(v) for v in box)
    y1, y2 = (y2 - tall, y2) if top else (y1, y1 + tall)
    x1, x2 = (x2 - wide, x2) if left else (x1, x1 + wide)
    return x1, y1, x2, y2


def complete_clipped_box(box, frame_width: int, frame_height: int,
                         geometry: CropGeometry = DEFAULT_GEOMETRY) -> tuple[float, float, float, float]:
    """Extend a tower box cut by the frame edge to the full tower, past the frame.

    A box touching the top or bottom edge (but neither side) gets the height its width
    implies (`geometry.tower_height`), grown away from the edge it touches; one touching
    the left or right edge (but neither top nor bottom) likewise gets the width its height
    implies (`geometry.tower_width`). A box cut at a corner (one of top / bottom and one of
    left / right) is grown past both cut edges to those sizes (each at least what is visible)
    when `geometry.complete_corners` is set, and kept otherwise; a box cut on three or four
    edges, on neither axis, or already at least that tall / wide, is kept; so is every box
    when `geometry.tower_aspect` is None.

    Args:
        box: `(x1, y1, x2, y2)` in pixels of the full frame.
        frame_width, frame_height: the frame's size in pixels, positive integers.
        geometry: the tower's aspect (and its taper with width).

    Raises:
        ConfigError: the box is not 4 finite numbers with x1 < x2 and y1 < y2 (`check_box`), or the frame
            size is not two positive integers.
    """
    x1, y1, x2, y2 = box = check_box(box)
    if not (is_integer(frame_width) and is_integer(frame_height) and frame_width > 0 and frame_height > 0):
        raise ConfigError(f"complete_clipped_box: the frame size must be two positive integers, "
                          f"got {frame_width!r} x {frame_height!r}")
    if geometry.tower_aspect is None:
        return x1, y1, x2, y2
    top, bottom, left, right = cut_edges(box, frame_width, frame_height)
    if (top or bottom) and not (left or right) and not (top and bottom):
        full = geometry.tower_height(x2 - x1, frame_height)
        if full > y2 - y1:
            y1, y2 = (y2 - full, y2) if top else (y1, y1 + full)
    elif (left or right) and not (top or bottom) and not (left and right):
        full = geometry.tower_width(y2 - y1, frame_height)
        if full > x2 - x1:
            x1, x2 = (x2 - full, x2) if left else (x1, x1 + full)
    elif geometry.complete_corners and (top != bottom) and (left != right):
        tall = max(y2 - y1, geometry.tower_height(x2 - x1, frame_height))
        wide = max(x2 - x1, geometry.tower_width(y2 - y1, frame_height))
        return grow_past_cut((x1, y1, x2, y2), tall, wide, top, left)
    return x1, y1, x2, y2


def check_box(box) -> tuple[float, float, float, float]:
    """A tower box as 4 floats `(x1, y1, x2, y2)`.

    Raises:
        ConfigError: the box is not 4 finite numbers with positive width and height.
    """
    try:
        values = tuple(box) if not isinstance(box, (str, bytes)) else ()  # "1234" is no box
    except TypeError:
        values = ()
    if len(values) != 4 or not all(is_number(v) for v in values):
        raise ConfigError(f"tower box must be 4 numbers (x1, y1, x2, y2), got {box!r}")
    x1, y1, x2, y2 = (float(v) for v in values)
    if not all(math.isfinite(v) for v in (x1, y1, x2, y2)) or not (x1 < x2 and y1 < y2):
        raise ConfigError(f"tower box must be finite with x1 < x2 and y1 < y2, got {box!r}")
    return x1, y1, x2, y2


def crop_region(box, geometry: CropGeometry = DEFAULT_GEOMETRY) -> tuple[int, int, int, int]:
    """The integer source region `(x1, y1, x2, y2)` that `crop_tower` resamples; may extend past the frame.

    Args:
        box: `(x1, y1, x2, y2)` in pixels, finite, x1 < x2, y1 < y2.
        geometry: output size and margin.

    Raises:
        ConfigError: the box is not 4 finite numbers with positive width and height.
    """
    return _region(check_box(box), geometry)


MAX_REGION_FRAMES = 4
"""A crop region may be at most this many times the frame's longer side, either way (a tower the frame edge cuts
is completed to at most 2.1 times the longer side in four rendered sets; beyond this the box is not a tower)."""


def _region(box: tuple[float, float, float, float], geometry: CropGeometry) -> tuple[int, int, int, int]:
    """`crop_region` of a box `check_box` has passed."""
    x1, y1, x2, y2 = box
    grow = 1.0 + 2.0 * geometry.margin
    aspect = geometry.width / geometry.height
    h = max((y2 - y1) * grow, (x2 - x1) * grow / aspect)
    w = h * aspect
    cx, cy = (x1 + x2) / 2.0, (y1 + y2) / 2.0
    rx1 = math.floor(cx - w / 2.0 + 0.5)
    ry1 = math.floor(cy - h / 2.0 + 0.5)
    return rx1, ry1, rx1 + max(1, round(w)), ry1 + max(1, round(h))


def crop_tower(image: np.ndarray, box, geometry: CropGeometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Cut one LED tower out of a frame at the fixed decoder input size.

    Args:
        image: uint8 array (H, W, 3), RGB, the full camera frame.
        box: `(x1, y1, x2, y2)` of the tower in pixels of `image` (true box or a detection);
            completed first when the frame edge cuts it (see `complete_clipped_box`).
        geometry: output size, margin, padding and tower aspect.

    Returns:
        uint8 array (geometry.height, geometry.width, 3), RGB.

    Raises:
        ConfigError: the image is not uint8 (H, W, 3), the box is degenerate, or its crop region would be
            more than `MAX_REGION_FRAMES` times the frame's longer side (not a tower of this frame: a bad
            box, whose padded region would take gigabytes).
    """
    import cv2

    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ConfigError(f"crop_tower needs a uint8 (H, W, 3) RGB image, got {image.dtype} {image.shape}")
    height, width = image.shape[:2]
    box = complete_clipped_box(box, width, height, geometry)
    rx1, ry1, rx2, ry2 = _region(box, geometry)
    limit = MAX_REGION_FRAMES * max(height, width)
    if rx2 - rx1 > limit or ry2 - ry1 > limit:
        raise ConfigError(f"crop_tower: box {box} makes a {rx2 - rx1}x{ry2 - ry1} crop region, more than "
                          f"{MAX_REGION_FRAMES} times the {width}x{height} frame's longer side")
    region = np.full((ry2 - ry1, rx2 - rx1, 3), geometry.pad_value, dtype=np.uint8)
    sx1, sy1, sx2, sy2 = max(rx1, 0), max(ry1, 0), min(rx2, width), min(ry2, height)
    if sx1 < sx2 and sy1 < sy2:
        region[sy1 - ry1 : sy2 - ry1, sx1 - rx1 : sx2 - rx1] = image[sy1:sy2, sx1:sx2]
    shrinking = region.shape[0] > geometry.height
    interpolation = cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR
    return cv2.resize(region, (geometry.width, geometry.height), interpolation=interpolation)
