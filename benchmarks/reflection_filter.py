"""A second look at robot and tower boxes: could a small classifier tell mirror images from robots? (not shipped)

The shipped detector fires on 4.1 % of the reflected robots of the hard evaluation renders
(target 2 %), and no confidence threshold separates them (`benchmarks/detector_threshold.py`).
This trains a small CNN on the detector's own robot and led_tower boxes in renders of its
`--train` folders, each labelled real (IoU >= 0.5 with a real object of its class) or mirror
image (IoU >= 0.5 with a reflected robot or tower and < 0.5 with every real object), the
box cut with a margin and scaled to 32 x 32. On the `--eval` folders it then drops boxes the
classifier calls mirror images with probability >= tau and scores mAP50 and the reflection
false positives as `ledcomm evaluate` does, for each tau. Seeded; nothing is written but the
JSON report.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/reflection_filter.py --train data/refl_hard data/refl_nominal \\
        --eval data/eval_nominal data/eval_hard --out benchmarks/results/reflection_filter.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from sim_render.classes import LED_TOWER as _LED_TOWER
from sim_render.classes import ROBOT as _ROBOT

SIZE = 32
"""Crop side, pixels."""
MARGIN = 0.2
"""Context around a box, as a share of its width and height on each side."""
MIN_SCORE = 0.05
"""Boxes below this score are neither learned from nor filtered (they cannot fool the 0.25 pipeline)."""
TAUS = (0.5, 0.7, 0.9, 0.97)


def box_crops(frame: np.ndarray, boxes: np.ndarray, classes: np.ndarray) -> np.ndarray:
    """float32 (K, 4, SIZE, SIZE): each box with its margin, scaled, RGB in [0, 1] plus a class plane."""
    import cv2

    h, w = frame.shape[:2]
    out = np.zeros((len(boxes), 4, SIZE, SIZE), np.float32)
    for k, ((x0, y0, x1, y1), cls) in enumerate(zip(boxes, classes, strict=True)):
        mx, my = MARGIN * (x1 - x0), MARGIN * (y1 - y0)
        a, b = int(max(0, np.floor(x0 - mx))), int(max(0, np.floor(y0 - my)))
        c, d = int(min(w, np.ceil(x1 + mx))), int(min(h, np.ceil(y1 + my)))
        if c - a < 1 or d - b < 1:
            continue
        patch = cv2.resize(frame[b:d, a:c], (SIZE, SIZE), interpolation=cv2.INTER_AREA)
        out[k, :3] = patch.transpose(2, 0, 1) / 255.0
        out[k, 3] = float(cls == _LED_TOWER)
    return out


def _labels(boxes: np.ndarray, classes: np.ndarray, truth) -> np.ndarray:
    """Per box: 0 real, 1 mirror image, -1 neither (see the module docstring)."""
    from detectors.scoring import IOU_MATCH, box_iou

    out = np.full(len(boxes), -1, np.int64)
    if not len(boxes):
        return out
    real_iou = box_iou(boxes, truth.boxes) if len(truth.boxes) else np.zeros((len(boxes), 0))
    for k, cls in enumerate(classes):
        same = real_iou[k][truth.classes == cls] if real_iou.shape[1] else np.zeros(0)
        mirrored = truth.reflected_towers if cls == _LED_TOWER else truth.reflected_robots
        if same.size and same.max() >= IOU_MATCH:
            out[k] = 0
        elif len(mirrored) and box_iou(boxes[k:k + 1], np.asarray(mirrored).reshape(-1, 4)).max() >= IOU_MATCH and (
                not real_iou.shape[1] or real_iou[k].max() < IOU_MATCH):
            out[k] = 1
    return out


def detect_folder(detector, folder: Path) -> list[tuple]:
    """Per image of both splits: (frame, boxes, scores, classes, truth) at the mAP threshold."""
    from datasets.io import read_png
    from detectors.evaluate import MAP_CONF, load_detection_truth

    out = []
    for split in ("train", "val"):
        paths, truths = load_detection_truth(folder, split)
        for path, truth in zip(paths, truths, strict=True):
            frame = read_png(path)
            boxes, scores, classes = detector.detect_arrays(frame, conf=MAP_CONF)[0]
            out.append((frame, boxes, scores, classes, truth))
    return out


def _candidates(classes: np.ndarray, scores: np.ndarray) -> np.ndarray:
    return ((classes == _ROBOT) | (classes == _LED_TOWER)) & (scores >= MIN_SCORE)


def training_crops(images: list[tuple]) -> tuple[np.ndarray, np.ndarray]:
    xs, ys = [], []
    for frame, boxes, scores, classes, truth in images:
        pick = _candidates(classes, scores)
        labels = _labels(boxes[pick], classes[pick], truth)
        keep = labels >= 0
        if keep.any():
            xs.append(box_crops(frame, boxes[pick][keep], classes[pick][keep]))
            ys.append(labels[keep])
    return np.concatenate(xs), np.concatenate(ys)


def build_net():
    import torch.nn as nn

    def block(i, o):
        return nn.Sequential(nn.Conv2d(i, o, 3, padding=1, bias=False), nn.BatchNorm2d(o), nn.ReLU(), nn.MaxPool2d(2))

    return nn.Sequential(block(4, 16), block(16, 32), block(32, 64), nn.AdaptiveAvgPool2d(1), nn.Flatten(),
                         nn.Linear(64, 2))


def train(x: np.ndarray, y: np.ndarray, seed: int, epochs: int) -> tuple[object, list[float]]:
    """The classifier trained on (x, y), mirror images weighted up by the square root of the class ratio;
    per-epoch loss."""
    import torch

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = build_net()
    weight = torch.tensor([1.0, max(1.0, ((y == 0).sum() / max((y == 1).sum(), 1)) ** 0.5)], dtype=torch.float32)
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    loss_fn = torch.nn.CrossEntropyLoss(weight=weight)
    losses = []
    for _ in range(epochs):
        net.train()
        order = rng.permutation(len(x))
        total = 0.0
        for s in range(0, len(order), 128):
            idx = order[s:s + 128]
            xb = torch.from_numpy(x[idx])
            if rng.random() < 0.5:
                xb = torch.flip(xb, dims=[3])  # a mirror image of a robot is still one
            loss = loss_fn(net(xb), torch.from_numpy(y[idx]))
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        losses.append(total / len(x))
    net.eval()
    return net, losses


def mirror_probability(net, x: np.ndarray) -> np.ndarray:
    import torch

    if not len(x):
        return np.zeros(0)
    with torch.no_grad():
        return torch.softmax(net(torch.from_numpy(x)), dim=1)[:, 1].numpy()


def evaluate(net, images: list[tuple], taus=TAUS) -> list[dict]:
    """mAP50 and reflection false positives without the filter and at each tau."""
    from detectors.scoring import ImageDetections, map50, reflection_false_positives

    probs = []
    for frame, boxes, scores, classes, _ in images:
        pick = _candidates(classes, scores)
        p = np.zeros(len(boxes))
        p[pick] = mirror_probability(net, box_crops(frame, boxes[pick], classes[pick]))
        probs.append(p)
    truths = [t for *_, t in images]
    rows = []
    for tau in (None, *taus):
        dets = []
        for (_, boxes, scores, classes, _), p in zip(images, probs, strict=True):
            keep = np.ones(len(boxes), bool) if tau is None else ~(p >= tau)
            dets.append(ImageDetections(boxes[keep], scores[keep], classes[keep]))
        m = map50(dets, truths)
        rows.append({"tau": tau, "map50": m["map50"], "per_class_ap50": m["per_class"],
                     "reflection_fp": reflection_false_positives(dets, truths)})
    return rows


def main(argv: list[str] | None = None) -> int:
    from detectors.shipped import load_default_detector

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train", type=Path, nargs="+", required=True, metavar="DIR", help="renders to learn from")
    parser.add_argument("--eval", type=Path, nargs="+", required=True, metavar="DIR", help="renders to score on")
    parser.add_argument("--epochs", type=int, default=12)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/reflection_filter.json"))
    args = parser.parse_args(argv)
    detector = load_default_detector()
    t0 = time.perf_counter()
    x, y = training_crops([im for f in args.train for im in detect_folder(detector, f)])
    print(f"{len(y)} boxes to learn from ({int(y.sum())} mirror images), {time.perf_counter() - t0:.0f} s", flush=True)
    net, losses = train(x, y, args.seed, args.epochs)
    train_acc = float(((mirror_probability(net, x) >= 0.5) == (y == 1)).mean())
    print(f"loss {losses[0]:.3f} -> {losses[-1]:.3f}, training accuracy {train_acc:.3f}", flush=True)
    report = {"benchmark": "reflection_filter", "train": [str(f) for f in args.train], "boxes": len(y),
              "mirror_images": int(y.sum()), "losses": losses, "train_accuracy": train_acc, "eval": {}}
    for folder in args.eval:
        rows = evaluate(net, detect_folder(detector, folder))
        report["eval"][folder.name] = rows
        for r in rows:
            tau = "off" if r["tau"] is None else f"{r['tau']:.2f}"
            fp = r["reflection_fp"]
            print(f"{folder.name:14s} tau {tau:>4}: mAP50 {r['map50']:.4f}  reflection FP {100 * fp['value']:.2f} % "
                  f"({fp['fooled']} of {fp['n']})  rat {r['per_class_ap50']['rat']:.3f} robot "
                  f"{r['per_class_ap50']['robot']:.3f} tower {r['per_class_ap50']['led_tower']:.3f}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(f".{args.out.name}.tmp")
    tmp.write_text(json.dumps(report, indent=2) + "\n")
    tmp.replace(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
