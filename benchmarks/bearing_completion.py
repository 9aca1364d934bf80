"""Would completing frame-cut towers to the width the bearing gives them read their rows better?

`datasets.crops.complete_clipped_box` completes a tower box cut by a side of the frame to the
upright tower's aspect (0.56); off-axis the pinhole widens towers (about as cos(bearing)^-1.5),
so a tower cut at a side, always off-axis, is completed too narrow and its rows' visible share
in the crop is not the label's. This fits the aspect of uncut, fully visible towers to
`log(w / h) = c0 + c1 log cos(bearing) + c2 h / H`, the bearing from the box centre and an
assumed field of view (what a robot knows), on the `--fit` renders; completes towers cut at one
side (not at the top or bottom too) with that aspect, the others as before; and measures:

* the `--init` decoder reading the `--eval` renders cut the new way, not retrained;
* two decoders fine-tuned from `--init` on the `--train` renders with the same schedule, one on
  crops completed as before (the control), one on crops completed the new way; each reads the
  `--eval` renders cut its own way, paired by crop against the control.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bearing_completion.py --init detectors/weights/cnn.safetensors \\
        --fit data/val_nominal7 --train data/train_nominal data/train_hard data/train_nominal2 data/train_hard2 \\
        data/train_nominal3 data/train_hard3 --eval data/val_nominal7 data/val_hard9 --workdir data/weights/bearing \\
        --out benchmarks/results/bearing_completion.json
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from pathlib import Path

import numpy as np
from cli_checks import check_datasets, check_weights, reports_errors  # beside the script

import datasets.crops as crop_module
from ledcomm.atomic import atomic_write_text, check_output_file, output_folder, output_path

DEFAULT_COMPLETION = crop_module.complete_clipped_box


def box_bearing(x_centre: float, frame_width: int, hfov_deg: float) -> float:
    """The horizontal bearing (radians) of a pixel column seen by a pinhole of `hfov_deg`."""
    focal = 0.5 * frame_width / math.tan(math.radians(hfov_deg) / 2.0)
    return math.atan((x_centre - 0.5 * frame_width) / focal)


def fit_aspect(folders: list[Path], hfov_deg: float) -> list[float]:
    """`[c0, c1, c2]` of the module docstring, least squares over the uncut, fully visible,
    unoccluded towers >= 24 px tall of `folders` (both splits)."""
    from datasets.manifest import frame_size
    from datasets.records import crop_records
    from detectors.scoring import SCORED_MIN_HEIGHT_PX
    from ledcomm.errors import DatasetError

    features, targets = [], []
    for folder in folders:
        size = frame_size(folder)
        if size is None:
            raise DatasetError(f"{folder}: its dataset card names no camera frame size")
        width, height = size
        for split in ("train", "val"):
            for r in crop_records(folder, split):
                x1, y1, x2, y2 = r["box"]
                if (any(crop_module.cut_edges(r["box"], width, height)) or min(r["row_visibility"]) < 1.0
                        or r["conditions"].get("occlusion", 0.0) > 0 or y2 - y1 < SCORED_MIN_HEIGHT_PX):
                    continue
                bearing = box_bearing(0.5 * (x1 + x2), width, hfov_deg)
                features.append([1.0, math.log(math.cos(bearing)), (y2 - y1) / height])
                targets.append(math.log((x2 - x1) / (y2 - y1)))
    if len(targets) < 3:
        raise DatasetError(f"{', '.join(map(str, folders))}: too few whole, uncut towers to fit the aspect to")
    coefficients, *_ = np.linalg.lstsq(np.array(features), np.array(targets), rcond=None)
    return [float(c) for c in coefficients]


def bearing_completion(coefficients: list[float], hfov_deg: float):
    """A `complete_clipped_box` that completes a tower cut at one side (only) to the fitted aspect."""
    c0, c1, c2 = coefficients

    def aspect(x_centre: float, box_height: float, width: int, height: int) -> float:
        bearing = box_bearing(x_centre, width, hfov_deg)
        return math.exp(c0 + c1 * math.log(math.cos(bearing)) + c2 * box_height / height)

    def complete(box, frame_width: int, frame_height: int, geometry=crop_module.DEFAULT_GEOMETRY):
        x1, y1, x2, y2 = (float(v) for v in box)
        top, bottom, left, right = crop_module.cut_edges(box, frame_width, frame_height)
        if geometry.tower_aspect is not None and (left != right) and not (top or bottom):
            full = (y2 - y1) * geometry.tower_aspect
            for _ in range(4):  # the bearing depends on where the completed centre falls
                centre = x2 - 0.5 * full if left else x1 + 0.5 * full
                full = (y2 - y1) * aspect(centre, y2 - y1, frame_width, frame_height)
            if full > x2 - x1:
                x1, x2 = (x2 - full, x2) if left else (x1, x1 + full)
            return x1, y1, x2, y2
        return DEFAULT_COMPLETION(box, frame_width, frame_height, geometry)

    return complete


@contextlib.contextmanager
def completion(function):
    """Cut every crop with `function` for `datasets.crops.complete_clipped_box` inside the block."""
    crop_module.complete_clipped_box = function
    try:
        yield
    finally:
        crop_module.complete_clipped_box = DEFAULT_COMPLETION


def read(weights: Path, folder: Path, function) -> dict:
    """Per scored crop (tower >= 24 px) of `folder`: rows read right (share), message right where one is in view."""
    from detectors.evaluate import load_split_crops
    from detectors.led_decoder import MIN_ROW_CONFIDENCE, read_symbols
    from detectors.network_decoder import TorchDecoder
    from detectors.scoring import CUT_KINDS, SCORED_MIN_HEIGHT_PX, cut_kinds, decode_outcomes, message_in_view

    decoder = TorchDecoder.load(weights)
    with completion(function):
        crops = load_split_crops(folder, "all", decoder.geometry)
    probs = decoder.decode(crops.images).probs
    scored = crops.heights_px >= SCORED_MIN_HEIGHT_PX
    in_view = scored & message_in_view(crops.rows, crops.messages)
    correct, _ = decode_outcomes(read_symbols(probs, MIN_ROW_CONFIDENCE), crops.messages)
    rows = (probs.argmax(axis=-1) == crops.rows)[scored].mean(axis=1)
    kinds = cut_kinds(crops.cut)[scored]
    return {"rows": rows, "messages": correct[in_view],
            "by_cut": {name: float(rows[kinds == k].mean()) for k, name in enumerate(CUT_KINDS) if (kinds == k).any()}}


def summary(arm: dict, control: dict | None, rng: np.random.Generator) -> dict:
    """Row and message accuracy of one arm on one set, and its paired row gain over `control` (95 % bootstrap)."""
    from detectors.scoring import paired_difference

    out = {"row_accuracy": float(arm["rows"].mean()), "message_accuracy": float(arm["messages"].mean()),
           "row_accuracy_by_cut": arm["by_cut"]}
    if control is not None:
        out["row_accuracy_minus_control"] = paired_difference(control["rows"], arm["rows"], rng)
    return out


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from detectors.train_decoder import TrainConfig, train_decoder

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--init", type=Path, required=True, help="decoder weights to read with and fine-tune from")
    parser.add_argument("--fit", type=Path, nargs="+", required=True, help="renders to fit the aspect on")
    parser.add_argument("--train", type=Path, nargs="+", required=True, help="renders to fine-tune both arms on")
    parser.add_argument("--eval", type=Path, nargs="+", required=True, help="renders to read")
    parser.add_argument("--workdir", type=Path, required=True, help="folder for the two fine-tuned decoders")
    parser.add_argument("--hfov", type=float, default=60.0, help="field of view assumed, degrees (default 60)")
    parser.add_argument("--epochs", type=int, default=6, help="fine-tuning epochs (default 6)")
    parser.add_argument("--lr", type=float, default=5e-4, help="peak learning rate (default 5e-4)")
    parser.add_argument("--seed", type=int, default=12, help="training and bootstrap seed (default 12)")
    parser.add_argument("--out", type=output_path, default=None, help="write the figures here as JSON (atomically)")
    args = parser.parse_args(argv)
    if not 0.0 < args.hfov < 170.0:
        parser.error(f"--hfov {args.hfov}: must be in (0, 170)")
    if not (args.epochs >= 1 and math.isfinite(args.lr) and args.lr > 0 and 0 <= args.seed < 2**32):
        parser.error("--epochs must be >= 1, --lr a finite number > 0, --seed in [0, 2^32)")
    check_weights(args.init, "--init")  # everything before the training, not after it
    check_datasets(args.fit, "--fit", holding="crops")
    check_datasets(args.train, "--train", holding="crops")
    check_datasets(args.eval, "--eval", holding="crops")
    if args.out is not None:
        check_output_file(args.out, "--out", (".json",))
    with output_folder(args.workdir, "--workdir"):  # a run that fails before training leaves no empty folder
        coefficients = fit_aspect(args.fit, args.hfov)
        new = bearing_completion(coefficients, args.hfov)
        config = TrainConfig(epochs=args.epochs, lr=args.lr, patience=args.epochs, seed=args.seed, crops="corners",
                             init=args.init)
        arms = {"control": (args.workdir / "control.safetensors", DEFAULT_COMPLETION),
                "bearing": (args.workdir / "bearing.safetensors", new)}
        for weights, function in arms.values():
            with completion(function):
                train_decoder(args.train, weights, config)
    arms = {"init, not retrained": (args.init, DEFAULT_COMPLETION),
            "init, not retrained, cut the new way": (args.init, new), **arms}
    rng = np.random.default_rng(args.seed)
    result = {"hfov_deg": args.hfov, "aspect_coefficients": coefficients, "sets": {}}
    for folder in args.eval:
        reads = {name: read(w, folder, f) for name, (w, f) in arms.items()}
        result["sets"][str(folder)] = {name: summary(r, reads["control"] if name != "control" else None, rng)
                                       for name, r in reads.items()}
    report(result)
    if args.out is not None:
        atomic_write_text(args.out, json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


def report(result: dict) -> None:
    """Print the fit and each arm's figures per set."""
    coefficients = result["aspect_coefficients"]
    print("aspect fit: log(w/h) = {:.4f} {:+.4f} log cos(bearing) {:+.4f} h/H".format(*coefficients))
    for folder, arms_read in result["sets"].items():
        print(folder)
        for name, s in arms_read.items():
            gain = s.get("row_accuracy_minus_control")
            vs = "" if gain is None else (f", rows vs control {100 * gain['value']:+.2f} pts "
                                          f"[{100 * gain['ci95'][0]:+.2f}, {100 * gain['ci95'][1]:+.2f}]")
            cuts = ", ".join(f"{k} {100 * v:.2f} %" for k, v in s["row_accuracy_by_cut"].items())
            print(f"  {name}: rows {100 * s['row_accuracy']:.2f} %, messages {100 * s['message_accuracy']:.2f} %"
                  f"{vs} ({cuts})")


if __name__ == "__main__":
    sys.exit(main())
