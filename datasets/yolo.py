"""The ultralytics YOLO side of a dataset: label lines, `data.yaml`, and `check_yolo_folder`.

Label files hold one line per real object, `cls cx cy w h`, centre and size normalised by
the image width and height (6 decimals). Reflected objects never get a label: the
detector must learn to ignore mirror images.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from datasets.layout import LABEL_SUFFIX, SPLITS
from ledcomm.errors import DatasetError
from ledcomm.yamlfile import load_yaml_mapping
from sim_render.classes import CLASS_NAMES

YOLO_IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"})


def yolo_line(cls: int, box, image_width: int, image_height: int) -> str:
    """One YOLO label line for a pixel box.

    Args:
        cls: class index into `CLASS_NAMES`.
        box: `(x1, y1, x2, y2)` in pixels, inside the image.
        image_width: W in pixels.
        image_height: H in pixels.

    Raises:
        DatasetError: unknown class or a box outside the image or without area.
    """
    if not 0 <= int(cls) < len(CLASS_NAMES):
        raise DatasetError(f"class {cls} out of range 0..{len(CLASS_NAMES) - 1}")
    x1, y1, x2, y2 = (float(v) for v in box)
    if not (0.0 <= x1 < x2 <= image_width and 0.0 <= y1 < y2 <= image_height):
        raise DatasetError(f"box {tuple(box)} is not inside the {image_width}x{image_height} image with positive area")
    cx, cy = (x1 + x2) / 2.0 / image_width, (y1 + y2) / 2.0 / image_height
    w, h = (x2 - x1) / image_width, (y2 - y1) / image_height
    return f"{int(cls)} {cx:.6f} {cy:.6f} {w:.6f} {h:.6f}\n"


def data_yaml_text(root: Path) -> str:
    """`data.yaml` for a dataset at `root`: absolute `path`, train/val folders, class names; no `download:`."""
    data = {
        "path": str(Path(root).expanduser().absolute()),
        "train": "images/train",
        "val": "images/val",
        "nc": len(CLASS_NAMES),
        "names": dict(enumerate(CLASS_NAMES)),
    }
    return yaml.safe_dump(data, sort_keys=False)


@dataclass(frozen=True)
class YoloFolderSummary:
    """What `check_yolo_folder` found.

    Attributes:
        images: images per split.
        boxes: label boxes per class name (all splits).
    """

    images: dict[str, int]
    boxes: dict[str, int] = field(default_factory=dict)


def _load_data_yaml(root: Path) -> dict:
    path = root / "data.yaml"
    if not path.is_file():
        raise DatasetError(f"{path}: missing (not a YOLO dataset folder)")
    data = load_yaml_mapping(path, "YOLO dataset file", error=DatasetError)
    if "download" in data:
        raise DatasetError(f"{path}: has a 'download' key; datasets must never download")
    if not isinstance(data.get("path"), str) or not Path(data["path"]).is_absolute():
        raise DatasetError(f"{path}: 'path' must be an absolute folder, got {data.get('path')!r}")
    names = data.get("names")
    if isinstance(names, dict):
        names = [names[k] for k in sorted(names)]
    if names != list(CLASS_NAMES):
        raise DatasetError(f"{path}: 'names' must be {list(CLASS_NAMES)} in this order, got {names!r}")
    if "nc" in data and data["nc"] != len(CLASS_NAMES):
        raise DatasetError(f"{path}: 'nc' must be {len(CLASS_NAMES)}, got {data['nc']!r}")
    return data


def read_label_file(path: Path) -> list[tuple[int, float, float, float, float]]:
    """The boxes of a YOLO label file, `(cls, cx, cy, w, h)` normalised, each line checked.

    Raises:
        DatasetError: a missing or unreadable file, or a line that is not a known class id and a
            finite box of positive size inside the image (naming the file and line).
    """
    try:
        text = path.read_text(encoding="ascii")
    except FileNotFoundError:
        raise DatasetError(f"{path}: label file missing") from None
    except (UnicodeDecodeError, OSError) as err:
        raise DatasetError(f"{path}: unreadable label file ({err.__class__.__name__})") from None
    out = []
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        where = f"{path}:{number}"
        if len(fields) != 5:
            raise DatasetError(f"{where}: expected 5 fields 'cls cx cy w h', got {len(fields)}")
        try:
            cls = int(fields[0])
            cx, cy, w, h = (float(v) for v in fields[1:])
        except ValueError:
            raise DatasetError(f"{where}: fields must be an int class and 4 numbers, got {line!r}") from None
        if not 0 <= cls < len(CLASS_NAMES):
            raise DatasetError(f"{where}: class id {cls} out of range 0..{len(CLASS_NAMES) - 1}")
        values = (cx, cy, w, h)
        if not all(math.isfinite(v) for v in values) or not (w > 0 and h > 0):
            raise DatasetError(f"{where}: box needs finite values and w, h > 0, got {line!r}")
        tol = 1e-6
        if cx - w / 2 < -tol or cy - h / 2 < -tol or cx + w / 2 > 1 + tol or cy + h / 2 > 1 + tol:
            raise DatasetError(f"{where}: box {line!r} reaches outside the image (normalised coordinates in [0, 1])")
        out.append((cls, cx, cy, w, h))
    return out


def _check_label_file(path: Path, counts: dict[str, int]) -> None:
    for cls, *_ in read_label_file(path):
        counts[CLASS_NAMES[cls]] += 1


def check_yolo_folder(root: Path) -> YoloFolderSummary:
    """Check that a YOLO dataset folder is consistent, like Gymnasium's `check_env`.

    Checks `data.yaml` (absolute `path`, no `download:`, our class names in order), that
    every image of `images/{train,val}` has its label file in `labels/{train,val}` and
    every label file its image, and that every label line has a valid class id and a box
    inside the image with positive size.

    Args:
        root: the dataset folder.

    Returns:
        image counts per split and box counts per class.

    Raises:
        DatasetError: naming the first file (and line) that is wrong.
    """
    root = Path(root).expanduser().absolute()
    _load_data_yaml(root)
    counts = dict.fromkeys(CLASS_NAMES, 0)
    images: dict[str, int] = {}
    for split in SPLITS:
        image_dir, label_dir = root / "images" / split, root / "labels" / split
        if not image_dir.is_dir():
            raise DatasetError(f"{image_dir}: missing image folder")
        stems = set()
        for path in sorted(image_dir.iterdir()):
            if path.name.startswith(".") or path.suffix.lower() not in YOLO_IMAGE_SUFFIXES:
                continue
            label = label_dir / (path.stem + LABEL_SUFFIX)
            if not label.is_file():
                raise DatasetError(f"{path}: image has no label file {label}")
            _check_label_file(label, counts)
            stems.add(path.stem)
        if label_dir.is_dir():
            for label in sorted(label_dir.glob(f"*{LABEL_SUFFIX}")):
                if label.stem not in stems:
                    raise DatasetError(f"{label}: label file has no image in {image_dir}")
        images[split] = len(stems)
    return YoloFolderSummary(images=images, boxes=counts)

