"""Detectors side by side on the same images: mAP50, per-class AP50, reflections, paired differences.

Every detector sees every image of each dataset (both splits, as `ledcomm evaluate` scores the
detector: mAP50 at IoU 0.5 over the classes present, detections down to confidence 0.001).
Per class, the recall at the pipeline's confidence 0.25 by
the true box's shorter side (small objects are what a 320-px detector misses). Against the first
detector, paired by image, the difference in mAP50 and in each class's AP50
with a 95 % percentile bootstrap interval: the images are resampled with replacement and both
detectors are scored on the same resample, so the interval holds only the difference's own
noise, not the noise the two share. Also the reflection false-positive rate (`ledcomm
evaluate`'s rule, confidence ≥ 0.25) and the wall time per image.

Each `--weights` is a YOLO `.pt` or `.onnx`; `--mirror-filter` names one filter per detector
(`none` for the bare detector; default: the shipped filter behind the shipped detector, none
behind others, as `ledcomm evaluate`); `--imgsz` one input size per detector (default: each
one's trained size), so one set of weights can be set against itself at other sizes.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/detector_compare.py \\
        --weights detectors/weights/yolo.onnx data/weights/yolo_stage6.onnx \\
        --mirror-filter detectors/weights/mirror.onnx detectors/weights/mirror.onnx \\
        --data data/eval_nominal_big data/eval_hard_big --out benchmarks/results/detector_compare.json
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/detector_compare.py \\
        --weights detectors/weights/yolo.onnx detectors/weights/yolo.onnx --imgsz 320 480 \\
        --data data/val_nominal7 --out benchmarks/results/detector_imgsz.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from cli_checks import at_least, check_datasets, check_weights, reports_errors  # beside the script

SIZE_EDGES_PX = (0, 4, 8, 12, 16, 24, 48)
"""Bins of a true box's shorter side, px, for the recall by size."""


def recall_by_size(dets, truths, conf: float = 0.25) -> dict:
    """Per class and bin of the true box's shorter side (`SIZE_EDGES_PX`): true boxes, and the share a
    detection of the class (confidence ≥ `conf`, the pipeline's) overlaps with IoU ≥ 0.5."""
    from detectors.scoring import IOU_MATCH, box_iou
    from sim_render.classes import CLASS_NAMES

    edges = np.array(SIZE_EDGES_PX, np.float64)
    hit = np.zeros((len(CLASS_NAMES), len(edges)))
    total = np.zeros_like(hit)
    for d, t in zip(dets, truths, strict=True):
        keep = d.scores >= conf
        for c in np.unique(t.classes).tolist():
            g = t.boxes[t.classes == c]
            side = np.minimum(g[:, 2] - g[:, 0], g[:, 3] - g[:, 1])
            b = np.searchsorted(edges, side, side="right") - 1
            mine = d.boxes[keep & (d.classes == c)]
            found = box_iou(g, mine).max(axis=1) >= IOU_MATCH if len(mine) else np.zeros(len(g), bool)
            np.add.at(total[c], b, 1)
            np.add.at(hit[c], b, found)
    bounds = zip(SIZE_EDGES_PX[:-1], SIZE_EDGES_PX[1:], strict=True)
    labels = [f"{a}-{b}" for a, b in bounds] + [f">={SIZE_EDGES_PX[-1]}"]
    return {name: {lab: {"boxes": int(n), "recall": round(float(h / n), 4) if n else None}
                   for lab, h, n in zip(labels, hit[c], total[c], strict=True)}
            for c, name in enumerate(CLASS_NAMES)}


def paired_differences(base, other, n_images: int, rng: np.random.Generator, n_boot: int) -> dict:
    """mAP50 and per-class AP50 of `other` less `base` (`ClassMatches` lists on the same images),
    with 95 % intervals from `n_boot` resamples of the images."""
    from detectors.scoring import map50_of

    a, b = map50_of(base), map50_of(other)
    keys = ["map50"] + [k for k, v in a["per_class"].items() if v is not None]

    def diff(ra: dict, rb: dict) -> list[float]:
        def ap(r, k):  # a class whose boxes a resample happens to leave out has no AP there: NaN, skipped
            v = r["per_class"][k]
            return float("nan") if v is None else v

        return [rb["map50"] - ra["map50"]] + [ap(rb, k) - ap(ra, k) for k in keys[1:]]

    point = diff(a, b)
    boots = np.empty((n_boot, len(keys)))
    for k in range(n_boot):
        counts = np.bincount(rng.integers(0, n_images, n_images), minlength=n_images)
        boots[k] = diff(map50_of(base, counts), map50_of(other, counts))
    lo, hi = np.nanquantile(boots, 0.025, axis=0), np.nanquantile(boots, 0.975, axis=0)
    return {key: {"diff": round(float(point[i]), 4), "ci95": [round(float(lo[i]), 4), round(float(hi[i]), 4)]}
            for i, key in enumerate(keys)}


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from ledcomm.atomic import output_path

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--weights", nargs="+", required=True, help="detectors (.pt or .onnx); the first is the base")
    parser.add_argument("--mirror-filter", nargs="+", default=None,
                        help="one per detector: a filter (.safetensors, .onnx) or none (default: as ledcomm evaluate)")
    parser.add_argument("--imgsz", nargs="+", type=int, default=None, metavar="PX",
                        help="one input size per detector, a multiple of 32 (default: each one's trained size)")
    parser.add_argument("--data", nargs="+", required=True, help="rendered dataset folders")
    parser.add_argument("--boots", type=at_least(1), default=1000, help="bootstrap resamples (default 1000)")
    parser.add_argument("--seed", type=at_least(0), default=0, help="seed of the resamples (default 0)")
    parser.add_argument("--out", type=output_path, default=None, help="write the figures as JSON here")
    args = parser.parse_args(argv)
    from detectors.detector import check_imgsz
    from detectors.evaluate import detect_dataset
    from detectors.scoring import map50_of, match_classes, reflection_false_positives
    from detectors.shipped import SHIPPED, load_default_detector
    from ledcomm.atomic import atomic_write_text, check_output_file
    from ledcomm.values import json_safe

    filters = args.mirror_filter or [SHIPPED] * len(args.weights)
    if len(filters) != len(args.weights):
        parser.error(f"--mirror-filter names {len(filters)} filters for {len(args.weights)} detectors")
    filters = [None if f == "none" else f for f in filters]
    sizes = args.imgsz or [None] * len(args.weights)
    if len(sizes) != len(args.weights):
        parser.error(f"--imgsz gives {len(sizes)} sizes for {len(args.weights)} detectors")
    for w, f, s in zip(args.weights, filters, sizes, strict=True):  # everything before the work, not after it
        check_weights(w, "--weights")
        check_weights(None if f == SHIPPED else f, "--mirror-filter")
        if s is not None:
            check_imgsz(s)
    check_datasets(args.data, "--data")
    if args.out is not None:
        check_output_file(args.out, "--out", (".json",))
    detectors = [load_default_detector(Path(w), mirror_filter=f, imgsz=s)
                 for w, f, s in zip(args.weights, filters, sizes, strict=True)]
    rng = np.random.default_rng(args.seed)
    out: dict = {"weights": args.weights, "mirror_filters": [str(f) for f in filters],
                 "imgsz": [d.imgsz for d in detectors], "boots": args.boots, "seed": args.seed, "datasets": {}}
    for folder in map(Path, args.data):
        entry: dict = {"detectors": [], "vs_first": []}
        matched = []
        for w, det in zip(args.weights, detectors, strict=True):
            t0 = time.perf_counter()
            dets, truths = detect_dataset(det, folder, desc=folder.name)
            ms = 1000.0 * (time.perf_counter() - t0) / len(truths)
            m = match_classes(dets, truths)
            matched.append(m)
            score = map50_of(m)
            refl = reflection_false_positives(dets, truths)
            entry["detectors"].append({
                "weights": w, "imgsz": det.imgsz, "images": len(truths), "map50": round(score["map50"], 4),
                "per_class_ap50": {k: None if v is None else round(v, 4) for k, v in score["per_class"].items()},
                "reflection_fp_rate": refl["value"], "reflection_fp_ci95": refl["ci95"],
                "reflection_fp": refl["fooled"], "reflected_robots": refl["n"], "ms_per_image": round(ms, 1),
                "recall_by_size": recall_by_size(dets, truths)})
        for m in matched[1:]:
            entry["vs_first"].append(paired_differences(matched[0], m, len(truths), rng, args.boots))
        out["datasets"][folder.name] = entry
        print(f"\n{folder.name} ({len(truths)} images)")
        for k, d in enumerate(entry["detectors"]):
            per = " ".join(f"{c} {v:.3f}" for c, v in d["per_class_ap50"].items() if v is not None)
            line = (f"  {d['weights']} at {d['imgsz']} px: mAP50 {d['map50']:.4f} ({per}); "
                    f"reflections {d['reflection_fp_rate']:.2%} ({d['reflection_fp']}/{d['reflected_robots']}); "
                    f"{d['ms_per_image']} ms/img")
            if k:
                v = entry["vs_first"][k - 1]["map50"]
                line += f"\n    vs first: mAP50 {v['diff']:+.4f} [{v['ci95'][0]:+.4f}, {v['ci95'][1]:+.4f}]"
            print(line)
            for c, bins in d["recall_by_size"].items():
                print(f"    {c:9s} recall by shorter side (px): "
                      + "  ".join(f"{lab} {v['recall']:.2f} ({v['boxes']})" for lab, v in bins.items() if v["boxes"]))
    if args.out is not None:  # a class no resample holds has a NaN interval: null
        atomic_write_text(args.out, json.dumps(json_safe(out), indent=1) + "\n")
        print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
