"""The `LedDecoder` interface: tower crops in, per-row class probabilities and frames out.

Every decoder (`cnn`, `vgg16`, `classical`, and their ONNX Runtime twins) takes a batch of
uint8 RGB tower crops and returns, per row, a probability over the 7 row classes (the six
data colours plus not visible, `ledcomm.palette.NOT_VISIBLE`). Input checks live here, once.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from datasets.crops import DEFAULT_GEOMETRY, CropGeometry
from detectors.types import ImageError
from ledcomm.errors import ConfigError, WeightsError
from ledcomm.frame import N_ROWS, LedFrame
from ledcomm.palette import N_CLASSES, NOT_VISIBLE
from ledcomm.values import is_real

MIN_ROW_CONFIDENCE = 0.7
"""Rows read with less confidence count as not visible when a frame is decoded (`DecoderOutput.read`),
unless one alone in its frame (`read_symbols`).

An unsure row then makes the frame fail to decode instead of, now and then, giving a wrong
message that passes the check symbol. 0.7 is the smallest multiple of 0.05 at which the
shipped decoder (stage 12) lets at most 0.1 % of the crops through with a wrong message (the
target) in each preset on 13,100 validation crops rendered for it (`make row-confidence`, seeds
1019–1022, never trained on: nominal 0 of 3,955, hard 9 of 9,145; at 0.65 hard lets 11
through). For stage 11 it was 0.75 (hard 8; 10 at 0.7). Read without the lone-row rule, stage
11 asked 0.6 (hard 7), with fewer messages read: nominal 96.2 vs 97.0 %, hard 79.2 vs 80.8 %.
The evaluation renders were not used to choose it.
"""

DECODER_NAMES: tuple[str, ...] = ("cnn", "vgg16", "classical")


def read_symbols(probs: np.ndarray, min_confidence: float = MIN_ROW_CONFIDENCE) -> np.ndarray:
    """int64 (..., 8): per row the most likely class of `probs` (..., 8, 7), or not visible
    where its probability is under `min_confidence` (0 keeps every row).

    A frame with a single unsure row read as a colour keeps that colour: the check symbol
    then accepts or rejects the guess, and a wrong guess passes it only if another row is
    wrong as well. Two or more unsure colour rows are all read as not visible.
    """
    if not (is_real(min_confidence) and 0.0 <= min_confidence <= 1.0):
        raise ConfigError(f"min_confidence {min_confidence!r}: must be a number in [0, 1]")
    probs = np.asarray(probs)
    best = probs.argmax(axis=-1)
    unsure = (probs.max(axis=-1) < min_confidence) & (best != NOT_VISIBLE)
    lone = unsure.sum(axis=-1, keepdims=True) == 1
    return np.where(unsure & ~lone, NOT_VISIBLE, best).astype(np.int64)


@dataclass(frozen=True)
class DecoderOutput:
    """What a decoder read from a batch of crops.

    Attributes:
        probs: float32 (N, 8, 7), per row a probability over the 7 classes (rows sum to 1).
    """

    probs: np.ndarray

    def __post_init__(self) -> None:
        probs = np.asarray(self.probs, dtype=np.float32)
        if probs.ndim != 3 or probs.shape[1:] != (N_ROWS, N_CLASSES):
            raise ImageError(f"decoder probabilities must have shape (N, {N_ROWS}, {N_CLASSES}), got {probs.shape}")
        if not np.isfinite(probs).all():  # uint8 crops cannot cause it: the weights can
            raise WeightsError("the decoder gave NaN or infinite probabilities: its weights are broken")
        object.__setattr__(self, "probs", probs)

    @property
    def symbols(self) -> np.ndarray:
        """int64 (N, 8): the most likely class of each row."""
        return self.probs.argmax(axis=-1).astype(np.int64)

    @property
    def row_confidence(self) -> np.ndarray:
        """float32 (N, 8): the probability of the chosen class of each row."""
        return self.probs.max(axis=-1)

    def read(self, min_confidence: float = MIN_ROW_CONFIDENCE) -> np.ndarray:
        """int64 (N, 8): the symbols a frame is decoded from (see `read_symbols`)."""
        return read_symbols(self.probs, min_confidence)

    @property
    def frames(self) -> list[LedFrame]:
        """The most likely `LedFrame` of each crop."""
        return [LedFrame(tuple(row)) for row in self.symbols.tolist()]

    def __len__(self) -> int:
        return len(self.probs)


def prepare_crops(crops: np.ndarray, size: tuple[int, int] | None = None) -> np.ndarray:
    """Check a batch of crops and bring it to one size.

    Args:
        crops: uint8 RGB, (H, W, 3) for one crop or (N, H, W, 3) for a batch; a list of
            (H, W, 3) arrays of any sizes is accepted when `size` is given.
        size: (height, width) in pixels the decoder works at; crops of another size are
            resized (area interpolation when shrinking, linear when growing). None keeps
            the size (then all crops must share it).

    Returns:
        uint8 (N, height, width, 3), C-contiguous.

    Raises:
        ImageError: not uint8, grayscale, not 3 channels, or an empty image.
    """
    if isinstance(crops, (list, tuple)):
        if size is None and len({np.shape(c) for c in crops}) > 1:
            raise ImageError("crops of different sizes need a target size")
        items = [_check_one(np.asarray(c), i) for i, c in enumerate(crops)]
        if not items:
            h, w = size if size is not None else (1, 1)
            return np.zeros((0, h, w, 3), np.uint8)
        return np.stack([_resize(c, size) for c in items])
    arr = np.asarray(crops)
    if arr.ndim in (2, 3):
        return _resize(_check_one(arr, 0), size)[None]
    if arr.ndim != 4:
        raise ImageError(f"crops must be (H, W, 3) or (N, H, W, 3) uint8 RGB, got shape {arr.shape}")
    if arr.dtype != np.uint8:
        raise ImageError(f"crops must be uint8 RGB (0..255), got dtype {arr.dtype}")
    if arr.shape[-1] != 3:
        raise ImageError(_channel_message(arr.shape))
    if arr.shape[1] == 0 or arr.shape[2] == 0:
        raise ImageError(f"crops are empty images, shape {arr.shape}")
    if size is None or arr.shape[1:3] == tuple(size):
        return np.ascontiguousarray(arr)
    return np.stack([_resize(c, size) for c in arr]) if len(arr) else np.zeros((0, *size, 3), np.uint8)


def _channel_message(shape: tuple[int, ...]) -> str:
    if shape[-1] == 1:
        return f"grayscale crop (shape {shape}): LED colours need an RGB image (H, W, 3)"
    return f"crops must have 3 channels (RGB), got shape {shape}"


def _check_one(img: np.ndarray, index: int) -> np.ndarray:
    if img.ndim == 2:
        raise ImageError(f"crop {index} is grayscale (shape {img.shape}): LED colours need an RGB image (H, W, 3)")
    if img.ndim != 3:
        raise ImageError(f"crop {index} must be (H, W, 3) uint8 RGB, got shape {img.shape}")
    if img.dtype != np.uint8:
        raise ImageError(f"crop {index} must be uint8 RGB (0..255), got dtype {img.dtype}")
    if img.shape[-1] != 3:
        raise ImageError(f"crop {index}: " + _channel_message(img.shape))
    if img.shape[0] == 0 or img.shape[1] == 0:
        raise ImageError(f"crop {index} is an empty image, shape {img.shape}")
    return img


def _resize(img: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    if size is None or img.shape[:2] == tuple(size):
        return np.ascontiguousarray(img)
    import cv2

    h, w = size
    shrink = img.shape[0] > h or img.shape[1] > w
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


class LedDecoder(ABC):
    """Reads LED towers: crops (N, H, W, 3) uint8 RGB → per-row probabilities (N, 8, 7).

    Subclasses implement `predict_proba` on crops already brought to `input_size`.
    """

    name: str = "decoder"
    input_size: tuple[int, int] | None = None
    """(height, width) the decoder works at; None accepts any size."""
    geometry: CropGeometry = DEFAULT_GEOMETRY
    """How a frame's tower boxes are to be cut into this decoder's crops (`datasets.crops.crop_tower`)."""

    @abstractmethod
    def _predict(self, crops: np.ndarray) -> np.ndarray:
        """Probabilities (N, 8, 7) float32 for checked crops (N, H, W, 3) uint8."""

    def predict_proba(self, crops: np.ndarray) -> np.ndarray:
        """Per-row class probabilities.

        Args:
            crops: uint8 RGB, (H, W, 3) or (N, H, W, 3) (or a list of crops); other sizes are resized.

        Returns:
            float32 (N, 8, 7).

        Raises:
            WeightsError: the probabilities are not finite (broken weights: NaN would read as the first class).
        """
        batch = prepare_crops(crops, self.input_size)
        if len(batch) == 0:
            return np.zeros((0, N_ROWS, N_CLASSES), np.float32)
        return DecoderOutput(self._predict(batch)).probs  # checked: shape, and finite

    def decode(self, crops: np.ndarray) -> DecoderOutput:
        """Probabilities and most likely frames of a batch of crops (see `predict_proba`)."""
        return DecoderOutput(self.predict_proba(crops))
