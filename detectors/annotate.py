"""Drawing what perception read onto an image (for `ledcomm decode --annotate` and the docs)."""

from __future__ import annotations

import numpy as np

from detectors.types import ImageError, Observation
from ledcomm.errors import ConfigError
from ledcomm.frame import LedFrame, as_frame
from ledcomm.palette import PALETTE
from ledcomm.values import is_integer

_KIND_COLOURS = {"robot": (255, 255, 255), "rat": (255, 80, 80), "grain": (230, 200, 60), "charger": (80, 200, 255)}


def _text(img: np.ndarray, text: str, org: tuple[int, int], colour, scale: float = 0.35) -> None:
    import cv2

    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


def _swatches(img: np.ndarray, frame: LedFrame, x: int, y: int, size: int) -> None:
    import cv2

    for r, s in enumerate(frame.symbols):
        colour = PALETTE[s].camera_rgb
        cv2.rectangle(img, (x, y + r * size), (x + size - 1, y + (r + 1) * size - 2), colour, -1)


MAX_SCALE = 16
"""Largest magnification of an annotated picture (100000 asked OpenCV for terabytes)."""


def _check_scale(scale: int) -> None:
    if not is_integer(scale) or not 1 <= scale <= MAX_SCALE:
        raise ConfigError(f"annotate scale {scale!r}: must be an integer in 1..{MAX_SCALE}")


def annotate_crop(crop: np.ndarray, frame: LedFrame, label: str, scale: int = 4) -> np.ndarray:
    """The crop enlarged `scale` times, the row colours read beside it and `label` below.

    Args:
        crop: uint8 (H, W, 3) RGB.
        frame: the rows read (an `LedFrame` or 8 symbols).
        label: one line (the message, or why decoding failed).
        scale: enlargement, an integer >= 1.

    Returns:
        uint8 RGB image.

    Raises:
        ImageError: the crop is not one uint8 RGB image (`detectors.led_decoder.prepare_crops`).
        ConfigError: a bad scale.
    """
    import cv2

    from detectors.led_decoder import prepare_crops

    _check_scale(scale)
    crops = prepare_crops(crop)
    if len(crops) != 1:
        raise ImageError(f"annotate_crop draws one crop (H, W, 3), got a batch of {len(crops)}")
    crop, frame, label = crops[0], as_frame(frame), str(label)
    h, w = crop.shape[:2]
    big = cv2.resize(crop, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
    row = max(8, h * scale // 10)
    canvas = np.zeros((h * scale + 40, max(w * scale + row + 16, 260), 3), np.uint8)
    canvas[:h * scale, :w * scale] = big
    top = (h * scale - 8 * row) // 2
    _swatches(canvas, frame, w * scale + 8, max(0, top), row)
    _text(canvas, frame.letters, (4, h * scale + 14), (255, 255, 255))
    _text(canvas, label[:48], (4, h * scale + 32), (255, 255, 255))
    return canvas


def annotate_frame(image: np.ndarray, observations: list[Observation], scale: int = 2) -> np.ndarray:
    """Boxes of every observation on the frame (enlarged `scale` times), with what was read.

    Robots show their row colours, decoded message (or the failure) and distance; rats,
    grain and chargers their kind and distance.

    Args:
        image: uint8 RGB (H, W, 3), the frame the observations were made in.
        observations: that one frame's `Observation`s (`Perception.perceive(...)[0]`).
        scale: enlargement, an integer >= 1.

    Raises:
        ImageError: the image is not one uint8 RGB frame (`detectors.detector.prepare_frame`).
        ConfigError: observations not one frame's list of `Observation`s, or a bad scale.
    """
    import cv2

    from detectors.detector import prepare_frame

    _check_scale(scale)
    image = prepare_frame(image)
    for i, ob in enumerate(observations):
        if isinstance(ob, (list, tuple)):
            raise ConfigError("observations must be one frame's list, e.g. perceive(...)[0], not one list per frame")
        if not isinstance(ob, Observation):
            raise ConfigError(f"observations[{i}] must be an Observation, got {type(ob).__name__}")
    h, w = image.shape[:2]
    out = cv2.resize(image, (w * scale, h * scale), interpolation=cv2.INTER_LINEAR)
    for ob in observations:
        if ob.box is None:
            continue
        # clipped to just outside the image: cv2 takes 32-bit coordinates only
        x1, y1, x2, y2 = (int(round(min(max(v, -1.0), lim + 1.0) * scale))
                          for v, lim in zip(ob.box, (w, h, w, h), strict=True))
        if ob.kind == "robot":
            ok = ob.message is not None
            colour = (60, 255, 60) if ok else (255, 60, 60)
            cv2.rectangle(out, (x1, y1), (x2, y2), colour, 1)
            if ob.frame is not None:
                size = max(4, min(10, (y2 - y1) // 8))
                _swatches(out, ob.frame, min(x2 + 3, out.shape[1] - size), y1, size)
            label = str(ob.message) if ok else (ob.decode_error or "not read")
            _text(out, f"{ob.distance_m:.2f} m", (x1, max(10, y1 - 14)), colour)
            _text(out, label[:40], (x1, max(20, y1 - 3)), colour)
        else:
            colour = _KIND_COLOURS[ob.kind]
            cv2.rectangle(out, (x1, y1), (x2, y2), colour, 1)
            _text(out, f"{ob.kind} {ob.distance_m:.2f} m", (x1, max(10, y1 - 3)), colour)
    return out
