"""A second look at robot and tower boxes: could a small classifier tell mirror images from robots? (not shipped)

The shipped detector fires on 4.1 % of the reflected robots of the hard evaluation renders
(target 2 %), and no confidence threshold separates them (`benchmarks/detector_threshold.py`).
This trains a small CNN on the detector's own robot and led_tower boxes in renders of its
`--train` folders, each labelled real (IoU >= 0.5 with a real object of its class) or mirror
image (IoU >= 0.5 with a reflected robot or tower and < 0.5 with every real object), the
box cut with a margin and scaled to 32 x 32. On the `--eval` folders it then drops boxes the
classifier calls mirror images with probability >= tau and scores mAP50 and the reflection
false positives as `ledcomm evaluate` does, for each tau. The filter is
`detectors.mirror_filter`; `--save` keeps it (for `ledcomm evaluate --mirror-filter`). Seeded.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/reflection_filter.py --train data/refl_hard data/refl_nominal \\
        --eval data/eval_nominal data/eval_hard --out benchmarks/results/reflection_filter.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from cli_checks import at_least, check_datasets, check_weights, reports_errors  # beside the script

from ledcomm.atomic import atomic_write_text, check_output_file, output_path

TAUS = (0.5, 0.7, 0.9, 0.97)


def evaluate(mirror, detector, folder: Path, taus=TAUS) -> list[dict]:
    """mAP50 and reflection false positives of `detector` on `folder` (both splits), unfiltered and at each tau."""
    from datasets.io import read_png
    from detectors.evaluate import MAP_CONF, load_detection_truth
    from detectors.mirror_filter import judged
    from detectors.scoring import ImageDetections, map50, reflection_false_positives

    images, truths = [], []
    for split in ("train", "val"):
        paths, t = load_detection_truth(folder, split)
        for path in paths:
            frame = read_png(path)
            boxes, scores, classes = detector.detect_arrays(frame, conf=MAP_CONF)[0]
            p = np.zeros(len(boxes))
            look = judged(classes, scores, mirror.config)
            p[look] = mirror.probability(frame, boxes[look], classes[look])
            images.append((boxes, scores, classes, p))
        truths += t
    rows = []
    for tau in (None, *taus):
        dets = []
        for boxes, scores, classes, p in images:
            keep = np.ones(len(boxes), bool) if tau is None else p < tau
            dets.append(ImageDetections(boxes[keep], scores[keep], classes[keep]))
        m = map50(dets, truths)
        rows.append({"tau": tau, "map50": m["map50"], "per_class_ap50": m["per_class"],
                     "reflection_fp": reflection_false_positives(dets, truths)})
    return rows


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from detectors.mirror_filter import MirrorFilterConfig, train_mirror_filter, training_boxes
    from detectors.shipped import load_default_detector

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=Path, nargs="+", required=True, metavar="DIR", help="renders to learn from")
    parser.add_argument("--eval", type=Path, nargs="+", required=True, metavar="DIR", help="renders to score on")
    parser.add_argument("--epochs", type=at_least(1), default=12)
    parser.add_argument("--seed", type=at_least(0), default=0)
    parser.add_argument("--save", type=output_path, default=None, metavar="PATH.safetensors",
                        help="keep the filter here")
    parser.add_argument("--taus", type=float, nargs="+", default=list(TAUS), metavar="TAU",
                        help=f"thresholds to score (default {' '.join(map(str, TAUS))})")
    parser.add_argument("--detector-weights", type=Path, default=None, metavar="PATH",
                        help="detector .pt or .onnx whose boxes the filter learns and judges (default: shipped)")
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/reflection_filter.json"))
    args = parser.parse_args(argv)
    if not all(0.0 < t <= 1.0 for t in args.taus):
        parser.error(f"--taus must lie in (0, 1], got {args.taus}")
    check_datasets(args.train, "--train")  # everything before the detection and training, not after it
    check_datasets(args.eval, "--eval")
    check_weights(args.detector_weights, "--detector-weights")
    if args.save is not None:
        check_output_file(args.save, "--save", (".safetensors",))
    check_output_file(args.out, "--out", (".json",))
    # the filter learns and judges the detector's own boxes
    detector = load_default_detector(args.detector_weights, mirror_filter=None)
    config = MirrorFilterConfig()
    t0 = time.perf_counter()
    x, y = training_boxes(detector, args.train, config)
    print(f"{len(y)} boxes to learn from ({int(y.sum())} mirror images), {time.perf_counter() - t0:.0f} s", flush=True)
    mirror, losses = train_mirror_filter(x, y, config, epochs=args.epochs, seed=args.seed)
    train_acc = float(((mirror.crop_probability(x) >= 0.5) == (y == 1)).mean())
    print(f"loss {losses[0]:.3f} -> {losses[-1]:.3f}, training accuracy {train_acc:.3f}", flush=True)
    if args.save is not None:
        print(f"saved {mirror.save(args.save)}")
    report = {"benchmark": "reflection_filter", "train": [str(f) for f in args.train], "boxes": len(y),
              "mirror_images": int(y.sum()), "losses": losses, "train_accuracy": train_acc, "eval": {}}
    for folder in args.eval:
        rows = evaluate(mirror, detector, folder, tuple(args.taus))
        report["eval"][folder.name] = rows
        for r in rows:
            tau = "off" if r["tau"] is None else f"{r['tau']:.2f}"
            fp = r["reflection_fp"]
            print(f"{folder.name:14s} tau {tau:>4}: mAP50 {r['map50']:.4f}  reflection FP {100 * fp['value']:.2f} % "
                  f"({fp['fooled']} of {fp['n']})  rat {r['per_class_ap50']['rat']:.3f} robot "
                  f"{r['per_class_ap50']['robot']:.3f} tower {r['per_class_ap50']['led_tower']:.3f}", flush=True)
    atomic_write_text(args.out, json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
