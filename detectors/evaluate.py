"""`evaluate`: score a decoder and the detector on a dataset folder (see `detectors.scoring`).

Decoder figures come from the dataset's tower crops (true boxes, the same crops the
decoder trains on); detector figures from its full frames, YOLO labels and the
reflections sidecar.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from detectors.scoring import (
    SCORED_MIN_HEIGHT_PX,
    ImageDetections,
    ImageTruth,
    map50,
    reflection_false_positives,
    row_error_breakdown,
    score_rows_and_messages,
)
from ledcomm.errors import ConfigError, DatasetError
from sim_render.classes import ROBOT

SPLIT_CHOICES: tuple[str, ...] = ("all", "train", "val")
MAP_CONF = 0.001
"""Detections kept for mAP (low, as for any precision–recall curve)."""


def _splits(split: str) -> tuple[str, ...]:
    if split not in SPLIT_CHOICES:
        raise ConfigError(f"split {split!r}; allowed: {', '.join(SPLIT_CHOICES)}")
    return ("train", "val") if split == "all" else (split,)


def load_split_crops(data: Path, split: str = "all", geometry=None):
    """The labelled tower crops of `split` of one dataset, together (`train_decoder.CropSet`), cut with
    `geometry` (default: as the dataset cut them).

    Raises:
        DatasetError: the split holds no crops.
    """
    from detectors.train_decoder import concat_crops, load_crops

    sets = [c for c in (load_crops(data, s, geometry=geometry) for s in _splits(split)) if len(c)]
    if not sets:
        raise DatasetError(f"{data}: no crops to evaluate the decoder on")
    return concat_crops(sets)


def read_yolo_labels(path: Path, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """YOLO label file → boxes (M, 4) xyxy pixels and classes (M,).

    Raises:
        DatasetError: missing file or a malformed line (`datasets.yolo.read_label_file`).
    """
    from datasets.yolo import read_label_file

    rows = read_label_file(path)
    boxes = [[(cx - w / 2) * width, (cy - h / 2) * height, (cx + w / 2) * width, (cy + h / 2) * height]
             for _, cx, cy, w, h in rows]
    return np.array(boxes, dtype=np.float64).reshape(-1, 4), np.array([r[0] for r in rows], dtype=np.int64)


def load_detection_truth(data: Path, split: str) -> tuple[list[Path], list[ImageTruth]]:
    """Image paths and truths (real labels + reflected robots and towers) of one split.

    Raises:
        DatasetError: missing labels, images or reflections sidecar.
    """
    from datasets.layout import DatasetLayout
    from datasets.records import reflection_records

    layout = DatasetLayout(data)
    paths, truths = [], []
    for rec in reflection_records(layout.root, split):
        image = layout.images(split) / rec["image"]
        if not image.is_file():
            raise DatasetError(f"{image}: image missing")
        boxes, classes = read_yolo_labels(layout.labels(split) / (Path(rec["image"]).stem + ".txt"),
                                          int(rec["width"]), int(rec["height"]))
        robots = [o["box"] for o in rec["objects"] if int(o["cls"]) == ROBOT]
        towers = [t["box"] for t in rec["towers"]]
        truths.append(ImageTruth(boxes, classes, np.array(robots, np.float64).reshape(-1, 4),
                                 np.array(towers, np.float64).reshape(-1, 4)))
        paths.append(image)
    return paths, truths


def detect_dataset(detector, data: Path, split: str = "all", progress: bool = True, desc: str = "detector"):
    """The detector's boxes (down to `MAP_CONF`) on every image of `split` and the images' truth:
    `(list[ImageDetections], list[ImageTruth])`, in the same order.

    Raises:
        DatasetError: no images, or an image the detector cannot read.
    """
    from tqdm import tqdm

    from datasets.io import read_png
    from detectors.types import ImageError

    dets, truths = [], []
    for s in _splits(split):
        paths, t = load_detection_truth(data, s)
        truths += t
        for p in tqdm(paths, desc=f"{desc} {s}", file=sys.stderr, disable=not progress, unit="img"):
            try:
                boxes, scores, classes = detector.detect_arrays(read_png(p), conf=MAP_CONF)[0]
            except ImageError as err:
                raise DatasetError(f"{p}: the detector cannot read this image ({err})") from None
            dets.append(ImageDetections(boxes, scores, classes))
    if not truths:
        raise DatasetError(f"{data}: no images to evaluate the detector on")
    return dets, truths


def evaluate_detector(detector, data: Path, split: str = "all", progress: bool = True) -> dict:
    """mAP50 (all classes and per class) and reflection false-positive rate of a detector on a dataset."""
    dets, truths = detect_dataset(detector, data, split, progress)
    result = map50(dets, truths)
    return {"map50": result["map50"], "per_class_ap50": result["per_class"],
            "reflection_fp": reflection_false_positives(dets, truths), "images": len(truths)}


def evaluate_decoder(decoder, data: Path, split: str = "all", seed: int = 0,
                     min_row_confidence: float | None = None) -> dict:
    """Row accuracy, message accuracy and undetected-error rate (with CIs and size bins) of a decoder.

    Rows are scored as the decoder reads them; messages as the pipeline decodes them, with
    rows under `min_row_confidence` (default `MIN_ROW_CONFIDENCE`) set to not visible (`read_symbols`).
    `error_breakdown` says where the wrong rows are (`detectors.scoring.row_error_breakdown`).
    """
    from detectors.led_decoder import MIN_ROW_CONFIDENCE

    threshold = MIN_ROW_CONFIDENCE if min_row_confidence is None else min_row_confidence
    if not 0.0 <= threshold <= 1.0:
        raise ConfigError(f"min_row_confidence {threshold} out of [0, 1]")

    t0 = time.perf_counter()
    crops = load_split_crops(data, split, decoder.geometry)
    out = decoder.decode(crops.images)
    seconds = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    scored = crops.heights_px >= SCORED_MIN_HEIGHT_PX
    result = score_rows_and_messages(out.symbols, crops.rows, crops.messages, crops.heights_px, rng,
                                     decode_symbols=out.read(threshold))
    result["error_breakdown"] = row_error_breakdown(out.symbols, crops.rows, crops.visibility, crops.cut, scored)
    result["details"]["decoder"] = decoder.name
    result["details"]["crop_geometry"] = decoder.geometry.to_dict()  # the data cut again this way if it differs
    result["details"]["min_row_confidence"] = threshold
    result["details"]["seconds_per_crop"] = seconds / len(crops)
    return result


def weights_record(weights: Path | None) -> dict | str:
    """Which weights a figure is of: `{"path", "sha256"}` of a file given, "shipped" (or the defaults) for None."""
    if weights is None:
        return "shipped"
    from datasets.io import sha256_file

    path = Path(weights).absolute()
    return {"path": str(path), "sha256": sha256_file(path)}


def evaluate(data: Path, decoder: str = "cnn", weights: Path | None = None, detector_weights: Path | None = None,
             split: str = "all", seed: int = 0, with_detector: bool = True, progress: bool = True,
             min_row_confidence: float | None = None, mirror_filter: Path | str | None = "shipped",
             detector_imgsz: int | None = None) -> dict:
    """Everything `ledcomm evaluate` reports.

    `detector_imgsz`: the detector's input size (None: the size its weights were trained at).

    `mirror_filter`: the mirror-image filter the detector's robot and tower boxes pass before they
    are scored, as `detectors.shipped.load_default_detector` takes it (default: the shipped one
    behind the shipped detector; None: the detector alone).

    Returns:
        JSON-ready dict with `row_accuracy`, `message_accuracy`, `undetected_error_rate`,
        `map50`, `reflection_fp_rate` at the top level (scored crops), details beside them.
    """
    from datasets.manifest import verify_dataset
    from detectors.shipped import load_decoder, load_default_detector

    data = Path(data)
    verify_dataset(data)  # a finished dataset, every file as its card lists it: the figures are of that dataset
    # bad weights fail before the long part
    detector = (load_default_detector(detector_weights, mirror_filter=mirror_filter, imgsz=detector_imgsz)
                if with_detector else None)
    dec = load_decoder(decoder, weights)
    out = evaluate_decoder(dec, data, split, seed, min_row_confidence)
    result = {
        "row_accuracy": out["row_accuracy"],
        "message_accuracy": out["message_accuracy"],
        "undetected_error_rate": out["undetected_error_rate"],
        "map50": None,
        "reflection_fp_rate": None,
        "decoder": out,
        "decoder_weights": weights_record(weights),
        "dataset": str(data.absolute()),
        "split": split,
    }
    if detector is not None:
        from detectors.mirror_filter import FilteredDetector

        det = evaluate_detector(detector, data, split, progress)
        det["imgsz"] = detector.imgsz
        det["mirror_filter"] = ({"weights": str(detector.mirror.path), "tau": detector.mirror.config.tau}
                                if isinstance(detector, FilteredDetector) else None)
        result["map50"] = det["map50"]
        result["reflection_fp_rate"] = det["reflection_fp"]["value"]
        result["detector"] = det
    return result
