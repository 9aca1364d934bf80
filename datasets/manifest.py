"""The dataset card (`DIR/manifest.json`): what made a dataset, what is in it, and its file hashes.

Layout of the card:

* `format`, `format_version` — this file's own format.
* `spec` — everything that determines the content: generator (ledcomm version and the
  versions of the libraries that change pixels), seed, image count, train fraction, the
  full render configuration and the crop geometry. Two folders with equal specs hold
  byte-identical files (except the absolute `path` in `data.yaml`).
* `preset` — the name or file the configuration came from (informative).
* `classes`, `counts`, `histograms` — class order, counts per split, histograms of
  classes, row symbols and of the conditions that made the crops and images.
* `files` — SHA-256 of every file except `data.yaml` (which holds the folder's absolute
  path), by POSIX path relative to the folder.
* `run` — time, duration, worker count, memory: the only fields that may differ between
  two runs of the same command.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np

from datasets.io import sha256_file
from datasets.layout import SPLITS, DatasetLayout
from datasets.yolo import check_yolo_folder
from ledcomm.errors import ConfigError, DatasetError, require_folder
from ledcomm.palette import N_DATA_SYMBOLS, NOT_VISIBLE, PALETTE
from ledcomm.values import is_integer
from sim_render.classes import CLASS_NAMES

FORMAT = "ledcomm-dataset"
FORMAT_VERSION = 1
SCORED_MIN_HEIGHT_PX = 24.0
"""Crops whose tower is at least this tall in the full frame are scored (DESIGN.md)."""
HISTOGRAM_BINS = 10
REQUIRED_KEYS: tuple[str, ...] = ("format", "format_version", "spec", "counts", "files", "run")


class _Numbers:
    """Values per key of rows of conditions, for histograms of the keys every row holds as a number."""

    def __init__(self) -> None:
        self.rows = 0
        self.values: dict[str, list[float]] = {}

    def add(self, row: dict) -> None:
        self.rows += 1
        for key, v in row.items():
            if isinstance(v, (int, float)):
                self.values.setdefault(key, []).append(float(v))

    def histograms(self) -> dict[str, dict]:
        """`{key: {"edges": [...], "counts": [...]}}`, `HISTOGRAM_BINS` equal bins over each key's range."""
        out = {}
        for key in sorted(self.values):
            if len(self.values[key]) != self.rows:
                continue
            counts, edges = np.histogram(np.asarray(self.values[key]), bins=HISTOGRAM_BINS)
            out[key] = {"edges": [float(e) for e in edges], "counts": [int(c) for c in counts]}
        return out


class CardBuilder:
    """Builds the dataset card from the per-sample records, one at a time (memory stays small).

    Add the records of `datasets.writer.write_sample` in index order, then call `card`.
    """

    def __init__(self) -> None:
        self.images = Counter()
        self.labels = {s: Counter() for s in SPLITS}
        self.reflected = Counter()
        self.crops = {s: 0 for s in SPLITS}
        self.scored = {s: 0 for s in SPLITS}
        self.valid = {s: 0 for s in SPLITS}
        self.reflected_towers = 0
        self.row_symbols = Counter()
        self.crop_conditions, self.image_conditions = _Numbers(), _Numbers()
        self.files: dict[str, str] = {}

    def add(self, record: dict) -> None:
        split = record["split"]
        self.images[split] += 1
        self.files.update(record["files"])
        self.labels[split].update(CLASS_NAMES[int(b[0])] for b in record["labels"])
        self.reflected.update(o["name"] for o in record["reflections"]["objects"])
        self.reflected_towers += len(record["reflections"]["towers"])
        self.image_conditions.add(record["reflections"]["conditions"])
        for c in record["crops"]:
            self.crops[split] += 1
            self.scored[split] += c["height_px"] >= SCORED_MIN_HEIGHT_PX
            self.valid[split] += c["valid_message"]
            self.row_symbols.update(NOT_VISIBLE if s < 0 else s for s in c["rows"])
            self.crop_conditions.add({"height_px": c["height_px"], **c["conditions"]})

    def card(self, spec: dict, preset: str, extra_files: dict[str, str], run: dict) -> dict:
        """The dataset card.

        Args:
            spec: the content-determining identity (see module docstring).
            preset: where the configuration came from.
            extra_files: {relative path: sha256} of files assembled at the end (the JSONL files).
            run: the run fields.
        """
        symbol_names = [PALETTE[s].name for s in range(N_DATA_SYMBOLS)] + ["not_visible"]
        files = {**self.files, **extra_files}
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "spec": spec,
            "preset": preset,
            "classes": list(CLASS_NAMES),
            "counts": {
                "images": {s: self.images[s] for s in SPLITS},
                "labels": {s: sum(self.labels[s].values()) for s in SPLITS},
                "crops": dict(self.crops),
                "crops_scored": dict(self.scored),
                "crops_valid_message": dict(self.valid),
                "reflected_objects": sum(self.reflected.values()),
                "reflected_towers": self.reflected_towers,
            },
            "histograms": {
                "labels": {s: {name: self.labels[s][name] for name in CLASS_NAMES} for s in SPLITS},
                "reflected_objects": {name: self.reflected[name] for name in CLASS_NAMES},
                "crop_rows": {name: self.row_symbols[i] for i, name in enumerate(symbol_names)},
                "crop_conditions": self.crop_conditions.histograms(),
                "image_conditions": self.image_conditions.histograms(),
            },
            "files": dict(sorted(files.items())),
            "run": run,
        }


def load_manifest(root: Path) -> dict:
    """Read and sanity-check `root/manifest.json`.

    Raises:
        DatasetError: missing, not JSON, or not a ledcomm dataset card.
    """
    path = DatasetLayout(require_folder(root, "dataset folder")).manifest
    if not path.is_file():
        raise DatasetError(f"{path}: missing (no finished ledcomm dataset in {path.parent})")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DatasetError(f"{path}: corrupt dataset card, not valid JSON ({err})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise DatasetError(f"{path}: corrupt dataset card, not a {FORMAT!r} manifest")
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise DatasetError(f"{path}: corrupt dataset card, missing key(s) {', '.join(missing)}")
    if type(data["format_version"]) is not int or data["format_version"] != FORMAT_VERSION:  # true is no 1
        raise DatasetError(f"{path}: dataset format version {data['format_version']!r}, this ledcomm reads "
                           f"version {FORMAT_VERSION}; regenerate it")
    for key in ("spec", "counts", "files"):
        if not isinstance(data[key], dict):
            raise DatasetError(f"{path}: corrupt dataset card, '{key}' is not an object")
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in data["files"].items()):
        raise DatasetError(f"{path}: corrupt dataset card, 'files' must map paths to sha-256 strings")
    for name in ("images", "crops"):
        per_split = data["counts"].get(name, {})
        if not (isinstance(per_split, dict) and all(is_integer(v) and v >= 0 for v in per_split.values())):
            raise DatasetError(f"{path}: corrupt dataset card, counts.{name} must map splits to counts, got "
                               f"{per_split!r}")
    return data


def verify_dataset(root: Path) -> dict:
    """Check a finished dataset against its card: every listed file exists with its hash, and the YOLO side is sound.

    Returns:
        the manifest.

    Raises:
        DatasetError: naming the first missing or changed file.
    """
    layout = DatasetLayout(root)
    manifest = load_manifest(layout.root)
    listed = manifest["files"]
    for rel, digest in listed.items():
        if Path(rel).is_absolute() or ".." in Path(rel).parts:  # a card lists the dataset's own files only
            raise DatasetError(f"{layout.manifest}: lists {rel!r}, a file outside the dataset folder")
        path = layout.root / rel
        if not path.is_file():
            raise DatasetError(f"{path}: listed in the dataset card but missing")
        if sha256_file(path) != digest:
            raise DatasetError(f"{path}: content differs from the dataset card (hash mismatch)")
    for tree in CARD_TREES:  # a file slipped in (YOLO trains on whatever the images folder holds)
        for path in sorted((layout.root / tree).rglob("*")):
            if path.is_file() and path.suffix != ".cache" and layout.relative(path) not in listed:
                raise DatasetError(f"{path}: not in the dataset card (a file from elsewhere?)")
    images = manifest["counts"].get("images")
    for split, count in (images.items() if isinstance(images, dict) else ()):
        found = sum(1 for rel in listed if rel.startswith(f"images/{split}/"))
        if found != count:
            raise DatasetError(f"{layout.manifest}: counts {count} {split} images, its file table lists {found}")
    check_yolo_folder(layout.root)
    return manifest


def verify_if_finished(root: Path) -> bool:
    """`verify_dataset` for a folder that holds a finished dataset (a card); False, nothing checked, for one that
    does not (a folder of crops or YOLO files made by other means).

    Raises:
        DatasetError: as `verify_dataset`.
    """
    if not DatasetLayout(root).manifest.is_file():
        return False
    verify_dataset(root)
    return True


CARD_TREES = ("images", "labels", "crops", "reflections")
"""The folders of a dataset whose every file the card lists (the root holds the card, data.yaml and a lock),
but for the `.cache` files ultralytics writes beside the labels."""


def crop_geometry(root: Path):
    """The `CropGeometry` a finished dataset's crops were cut with (its card's, or a later re-cut's).

    A card whose crops were cut again after rendering names the new geometry under `recropped`.

    Raises:
        DatasetError: no finished dataset, or a card without a valid crop geometry.
    """
    from datasets.crops import CropGeometry

    require_folder(root, "dataset folder")
    data = load_manifest(root)
    recut = data.get("recropped")
    geometry = recut.get("crop_geometry") if isinstance(recut, dict) else data["spec"].get("crop_geometry")
    if not isinstance(geometry, dict):
        raise DatasetError(f"{DatasetLayout(root).manifest}: the dataset card names no crop geometry")
    try:
        return CropGeometry.from_dict(geometry)
    except ConfigError as err:
        raise DatasetError(f"{DatasetLayout(root).manifest}: invalid crop geometry: {err}") from None


def frame_size(root: Path) -> tuple[int, int] | None:
    """(width, height) in pixels of a finished dataset's camera frames, from its card; None if it names none."""
    camera = load_manifest(root)["spec"].get("config", {}).get("camera", {})
    width, height = camera.get("width"), camera.get("height")
    if not (isinstance(width, int) and isinstance(height, int)):
        return None
    return width, height
