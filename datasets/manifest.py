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
from ledcomm.errors import DatasetError
from ledcomm.palette import N_DATA_SYMBOLS, NOT_VISIBLE, PALETTE
from sim_render.classes import CLASS_NAMES

FORMAT = "ledcomm-dataset"
FORMAT_VERSION = 1
SCORED_MIN_HEIGHT_PX = 24.0
"""Crops whose tower is at least this tall in the full frame are scored (DESIGN.md)."""
HISTOGRAM_BINS = 10
REQUIRED_KEYS: tuple[str, ...] = ("format", "format_version", "spec", "counts", "files", "run")


def _numeric_histograms(rows: list[dict]) -> dict[str, dict]:
    """`{key: {"edges": [...], "counts": [...]}}` for every key whose values are all numbers."""
    values: dict[str, list[float]] = {}
    for row in rows:
        for key, v in row.items():
            if isinstance(v, (int, float)):
                values.setdefault(key, []).append(float(v))
    out = {}
    for key in sorted(values):
        if len(values[key]) != len(rows):
            continue
        counts, edges = np.histogram(np.asarray(values[key]), bins=HISTOGRAM_BINS)
        out[key] = {"edges": [float(e) for e in edges], "counts": [int(c) for c in counts]}
    return out


def build_manifest(spec: dict, preset: str, records: list[dict], extra_files: dict[str, str], run: dict) -> dict:
    """The dataset card for a finished dataset.

    Args:
        spec: the content-determining identity (see module docstring).
        preset: where the configuration came from.
        records: the per-sample records of `datasets.writer.write_sample`, in index order.
        extra_files: {relative path: sha256} of files assembled at the end (the JSONL files).
        run: the run fields.
    """
    images = Counter(r["split"] for r in records)
    labels = {s: Counter() for s in SPLITS}
    reflected = Counter()
    crops = {s: 0 for s in SPLITS}
    scored = {s: 0 for s in SPLITS}
    valid = {s: 0 for s in SPLITS}
    reflected_towers = 0
    row_symbols = Counter()
    crop_conditions, image_conditions = [], []
    files: dict[str, str] = dict(extra_files)
    for r in records:
        files.update(r["files"])
        labels[r["split"]].update(CLASS_NAMES[int(b[0])] for b in r["labels"])
        reflected.update(o["name"] for o in r["reflections"]["objects"])
        reflected_towers += len(r["reflections"]["towers"])
        image_conditions.append(r["reflections"]["conditions"])
        for c in r["crops"]:
            crops[r["split"]] += 1
            scored[r["split"]] += c["height_px"] >= SCORED_MIN_HEIGHT_PX
            valid[r["split"]] += c["valid_message"]
            row_symbols.update(NOT_VISIBLE if s < 0 else s for s in c["rows"])
            crop_conditions.append({"height_px": c["height_px"], **c["conditions"]})
    symbol_names = [PALETTE[s].name for s in range(N_DATA_SYMBOLS)] + ["not_visible"]
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "spec": spec,
        "preset": preset,
        "classes": list(CLASS_NAMES),
        "counts": {
            "images": {s: images[s] for s in SPLITS},
            "labels": {s: sum(labels[s].values()) for s in SPLITS},
            "crops": crops,
            "crops_scored": scored,
            "crops_valid_message": valid,
            "reflected_objects": sum(reflected.values()),
            "reflected_towers": reflected_towers,
        },
        "histograms": {
            "labels": {s: {name: labels[s][name] for name in CLASS_NAMES} for s in SPLITS},
            "reflected_objects": {name: reflected[name] for name in CLASS_NAMES},
            "crop_rows": {name: row_symbols[i] for i, name in enumerate(symbol_names)},
            "crop_conditions": _numeric_histograms(crop_conditions),
            "image_conditions": _numeric_histograms(image_conditions),
        },
        "files": dict(sorted(files.items())),
        "run": run,
    }


def load_manifest(root: Path) -> dict:
    """Read and sanity-check `root/manifest.json`.

    Raises:
        DatasetError: missing, not JSON, or not a ledcomm dataset card.
    """
    path = DatasetLayout(root).manifest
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
    if data["format_version"] != FORMAT_VERSION:
        raise DatasetError(f"{path}: dataset format version {data['format_version']!r}, this ledcomm reads "
                           f"version {FORMAT_VERSION}; regenerate it")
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
    for rel, digest in manifest["files"].items():
        path = layout.root / rel
        if not path.is_file():
            raise DatasetError(f"{path}: listed in the dataset card but missing")
        if sha256_file(path) != digest:
            raise DatasetError(f"{path}: content differs from the dataset card (hash mismatch)")
    check_yolo_folder(layout.root)
    return manifest
