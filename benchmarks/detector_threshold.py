"""Reflection false positives and recall per class vs the detection confidence threshold.

Runs the detector once over the validation images of the given dataset folders (grouped by
preset: names containing `hard` are hard, the rest nominal), then scores, at each threshold,
the reflection false-positive rate (`detectors.scoring.reflection_false_positives`) and the share
of true boxes of each class that a detection of that class with at least that confidence finds
(IoU >= 0.5, all sizes; one detection may find two true boxes, unlike mAP's one-to-one matching).
The pipeline detects at 0.25 (`Perception(conf=...)`, `detectors.scoring.DETECTION_CONF`).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/detector_threshold.py --data data/train_nominal data/train_hard ... \
        --out benchmarks/results/detector_threshold.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cli_checks import check_datasets, check_weights, reports_errors  # beside the script

THRESHOLDS = (0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6)


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm

    from datasets.io import read_png
    from detectors.evaluate import load_detection_truth
    from detectors.scoring import IOU_MATCH, ImageDetections, box_iou, reflection_false_positives
    from detectors.shipped import load_default_detector
    from ledcomm.atomic import atomic_write_text, check_output_file, output_path
    from ledcomm.values import json_safe
    from sim_render.classes import CLASS_NAMES

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, nargs="+", required=True, metavar="DIR", help="dataset folders")
    parser.add_argument("--split", default="val", choices=("train", "val"), help="which split (default val)")
    parser.add_argument("--weights", type=Path, default=None, help="detector weights (default: shipped)")
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/detector_threshold.json"))
    args = parser.parse_args(argv)
    cards = check_datasets(args.data, "--data", (args.split,))  # before the work, not after it
    check_weights(args.weights, "--weights")
    check_output_file(args.out, "--out", (".json",))

    detector = load_default_detector(args.weights, mirror_filter=None)  # the detector's own confidences
    groups: dict[str, list[Path]] = {}
    for folder, card in zip(args.data, cards, strict=True):
        preset = str(card["preset"])
        groups.setdefault("hard" if "hard" in preset else "nominal", []).append(folder)
    result = {"split": args.split, "thresholds": list(THRESHOLDS), "groups": {}}
    for name, folders in sorted(groups.items()):
        dets, truths = [], []
        for folder in folders:
            paths, t = load_detection_truth(folder, args.split)
            truths += t
            for path in tqdm(paths, desc=f"{name} {folder.name}", leave=False, unit="img"):
                boxes, scores, classes = detector.detect_arrays(read_png(path), conf=min(THRESHOLDS))[0]
                dets.append(ImageDetections(boxes, scores, classes))
        rows = []
        for conf in THRESHOLDS:
            fp = reflection_false_positives(dets, truths, conf)
            recall = {}
            for cls, cls_name in enumerate(CLASS_NAMES):
                total = found = 0
                for d, t in zip(dets, truths, strict=True):
                    true_boxes = t.boxes[t.classes == cls]
                    det_boxes = d.boxes[(d.classes == cls) & (d.scores >= conf)]
                    total += len(true_boxes)
                    if len(true_boxes) and len(det_boxes):
                        found += int((box_iou(true_boxes, det_boxes).max(axis=1) >= IOU_MATCH).sum())
                recall[cls_name] = round(found / total, 4) if total else None
            rows.append({"threshold": conf, "reflection_fp": fp["fooled"], "reflected_robots": fp["n"],
                         "reflection_fp_rate": round(fp["value"], 4), "recall": recall})
            recalls = ", ".join(f"{k} {v:.2f}" for k, v in recall.items() if v is not None)
            print(f"{name:8s} conf {conf:.2f}  reflection FP {fp['fooled']:4d} / {fp['n']} "
                  f"({100 * fp['value']:.1f} %)  recall {recalls}")
        result["groups"][name] = {"folders": [str(f) for f in folders], "images": len(truths), "at": rows}
    atomic_write_text(args.out, json.dumps(json_safe(result), indent=1) + "\n")  # no reflected robot: a null rate
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
