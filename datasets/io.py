"""The dataset's files: atomic writes that return the SHA-256 the manifest records, PNGs, JSON forms.

Files are written with `ledcomm.atomic` (a temporary name beside the target, `.NAME.XXXX.tmp`,
then `os.replace`), so every file appears complete or not at all. A process killed at any
moment leaves at most a stray temporary file, which `remove_temp_files` clears on the next
run. Files are not fsync'ed: this protects against a killed process, not against power loss.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from ledcomm import atomic

TEMP_SUFFIX = ".tmp"
PNG_COMPRESSION = 3
"""zlib level of every PNG we write (fixed: the bytes, and so the hashes, depend on it)."""


def sha256_bytes(data: bytes) -> str:
    """Hex SHA-256 of `data`."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> str:
    """Write `data` to `path` atomically (`ledcomm.atomic`); returns its SHA-256."""
    atomic.atomic_write_bytes(path, data)
    return sha256_bytes(data)


class AtomicTextFile:
    """A UTF-8 text file written piece by piece that appears at `path` only when closed cleanly.

    Use as a context manager; `sha256` holds the file's hash after a clean exit. On an
    exception the temporary file is removed and `path` keeps what it held before.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.sha256 = ""
        self._digest = hashlib.sha256()

    def __enter__(self) -> AtomicTextFile:
        self._place = atomic.atomic_path(self.path)
        self._file = open(self._place.__enter__(), "wb")  # noqa: SIM115 - closed in __exit__
        return self

    def write(self, text: str) -> None:
        data = text.encode("utf-8")
        self._digest.update(data)
        self._file.write(data)

    def __exit__(self, exc_type, exc, tb) -> None:
        self._file.close()
        self._place.__exit__(exc_type, exc, tb)
        if exc_type is None:
            self.sha256 = self._digest.hexdigest()


def atomic_write_text(path: Path, text: str) -> str:
    """Write UTF-8 `text` to `path` atomically; returns its SHA-256."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def dump_json(data: object) -> str:
    """The one JSON text form we write: indented, key order kept, no NaN, trailing newline."""
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def dump_json_line(data: object) -> str:
    """One compact JSON line (JSONL), no NaN, newline-terminated."""
    return json.dumps(data, separators=(",", ":"), allow_nan=False) + "\n"


def atomic_write_json(path: Path, data: object) -> str:
    """Write `data` as JSON (see `dump_json`) atomically; returns its SHA-256."""
    return atomic_write_text(path, dump_json(data))


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an RGB image.

    Args:
        image: uint8 array (H, W, 3), RGB.
    """
    import cv2

    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected a uint8 (H, W, 3) RGB image, got {image.dtype} {image.shape}")
    bgr = np.ascontiguousarray(image[:, :, ::-1])
    ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])
    if not ok:  # pragma: no cover - OpenCV fails only on broken builds
        raise RuntimeError("OpenCV could not encode a PNG")
    return buf.tobytes()


def write_png(path: Path, image: np.ndarray) -> str:
    """Write an RGB image as PNG atomically; returns the file's SHA-256."""
    return atomic_write_bytes(path, encode_png(image))


def read_png(path: Path) -> np.ndarray:
    """Read a PNG written by `write_png` back as uint8 (H, W, 3) RGB.

    Raises:
        OSError: the file is missing or not a readable image.
    """
    import cv2

    data = np.fromfile(str(path), dtype=np.uint8)
    try:
        image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    except cv2.error:  # OpenCV refuses a header that declares more pixels than it decodes (a decompression bomb)
        raise OSError(f"{path}: not a readable image (its header declares more pixels than OpenCV reads)") from None
    if image is None:
        raise OSError(f"{path}: not a readable image")
    return image[:, :, ::-1].copy()


def remove_temp_files(folders: list[Path]) -> int:
    """Delete temporary files left by killed writers in `folders` (not recursive); returns how many."""
    removed = 0
    for folder in folders:
        if not folder.is_dir():
            continue
        for entry in folder.iterdir():
            if entry.name.startswith(".") and entry.name.endswith(TEMP_SUFFIX) and entry.is_file():
                entry.unlink(missing_ok=True)
                removed += 1
    return removed


def to_jsonable(value: object) -> object:
    """Plain JSON types for numpy scalars/arrays, tuples, enums and nested containers.

    Raises:
        ValueError: a float is NaN or infinite (JSON has no such numbers, and a label never should).
    """
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [to_jsonable(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not np.isfinite(v):
            raise ValueError(f"non-finite number {v} cannot be stored")
        return v
    if value is None or isinstance(value, str):
        return value
    if hasattr(value, "to_json"):
        return to_jsonable(value.to_json())
    raise TypeError(f"cannot store a {type(value).__name__} as JSON")
