"""Choosing the row-confidence threshold (`detectors.led_decoder.MIN_ROW_CONFIDENCE`) on validation crops.

A row the decoder reads with less confidence than the threshold counts as not visible (unless
it is its frame's only unsure colour row, `detectors.led_decoder.read_symbols`), so the frame
fails to decode instead of, now and then, giving a wrong message that the check symbol lets
through. A higher threshold lets fewer wrong messages through and decodes fewer right
ones. `sweep` scores a decoder's messages at several thresholds on the crops of a split of
groups of dataset folders (one group a preset: the robot does not know the light it sees, so one
threshold must serve them all); `choose` names the smallest threshold at which every group lets
at most `target` of its scored crops through with a wrong message (0.1 %, the perception target;
a group needs well over 1,000 scored crops to tell). Choose it on validation splits, never on the
evaluation renders:

    python -m detectors.row_confidence --data data/train_nominal ... --data data/train_hard ... --out OUT.json
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ledcomm.atomic import output_path
from ledcomm.errors import ConfigError, DatasetError, LedcommError

DEFAULT_THRESHOLDS: tuple[float, ...] = tuple(round(0.05 * k, 2) for k in range(6, 19))
"""0.30, 0.35, ..., 0.90."""

TARGET_WRONG_PASSING = 0.001
"""Wrong messages that pass the check, per scored crop: at most 0.1 % (the perception target)."""


def group_name(folders: Sequence[Path]) -> str:
    """A group's name: the presets on its folders' cards (a config file by its stem), joined by `+`."""
    from datasets.manifest import load_manifest

    presets = (str(load_manifest(Path(f))["preset"]) for f in folders)
    return "+".join(sorted({Path(p).stem if p.endswith((".yaml", ".yml")) else p for p in presets}))


def sweep(decoder, groups: Sequence[Sequence[Path]], thresholds: Sequence[float] = DEFAULT_THRESHOLDS,
          split: str = "val") -> dict:
    """Message figures of `decoder` at each threshold, per group of dataset folders.

    Args:
        decoder: a `LedDecoder` (its crop geometry is used; datasets cut otherwise are cut again).
        groups: lists of dataset folders, each scored together (a preset); named by `group_name`.
        thresholds: values in [0, 1] to score (sorted, repeats dropped).
        split: `val`, `train` or `all`.

    Returns:
        `{"split", "thresholds", "presets": {name: {"folders", "scored_crops", "valid_message_crops",
        "at": [{"threshold", "message_accuracy", "wrong_passing", "wrong_passing_per_crop"}, ...]}}}`.

    Raises:
        ConfigError: a threshold outside [0, 1], no thresholds, no or an empty group, two groups of
            one name, an unknown split.
        DatasetError: a folder is no finished dataset or a group holds no scored crops in the split.
    """
    from detectors.led_decoder import read_symbols
    from detectors.scoring import SCORED_MIN_HEIGHT_PX, score_rows_and_messages
    from detectors.train_decoder import concat_crops, load_crops

    thresholds = sorted({float(t) for t in thresholds})
    if not thresholds or not all(0.0 <= t <= 1.0 for t in thresholds):
        raise ConfigError(f"thresholds must be a non-empty list of numbers in [0, 1], got {thresholds}")
    if not groups or not all(groups):
        raise ConfigError("sweep needs at least one group of dataset folders, none empty")
    splits = {"val": ("val",), "train": ("train",), "all": ("train", "val")}
    if split not in splits:
        raise ConfigError(f"split {split!r}; allowed: {', '.join(splits)}")
    named = {}
    for members in groups:
        members = [Path(f) for f in members]
        name = group_name(members)
        if name in named:
            raise ConfigError(f"two groups are both {name!r}; put a preset's folders in one group")
        named[name] = members
    presets = {}
    for preset, members in named.items():
        crops = concat_crops([load_crops(f, s, geometry=decoder.geometry) for f in members for s in splits[split]])
        if not (crops.heights_px >= SCORED_MIN_HEIGHT_PX).any():
            raise DatasetError(f"{', '.join(map(str, members))}: no scored crops (tower >= "
                               f"{SCORED_MIN_HEIGHT_PX:.0f} px) in split {split!r}")
        probs = decoder.predict_proba(crops.images)
        rows = probs.argmax(axis=-1)
        at = []
        for t in thresholds:
            scores = score_rows_and_messages(rows, crops.rows, crops.messages, crops.heights_px,
                                             np.random.default_rng(0), decode_symbols=read_symbols(probs, t))
            wrong = scores["details"]["wrong_message_passing_check_per_crop"]
            at.append({"threshold": t, "message_accuracy": scores["message_accuracy"],
                       "wrong_passing": round(wrong["value"] * wrong["n"]), "wrong_passing_per_crop": wrong["value"]})
        details = scores["details"]
        presets[preset] = {"folders": [str(f) for f in members], "scored_crops": details["crops"],
                           "valid_message_crops": details["valid_message_crops"], "at": at}
    return {"split": split, "thresholds": thresholds, "presets": presets}


def choose(result: dict, target: float = TARGET_WRONG_PASSING) -> float | None:
    """The smallest threshold of a `sweep` at which every group lets at most `target` of its
    scored crops through with a wrong message; None when none does."""
    for k, t in enumerate(result["thresholds"]):
        if all(p["at"][k]["wrong_passing_per_crop"] <= target for p in result["presets"].values()):
            return t
    return None


def table(result: dict) -> str:
    """The sweep as a text table: per threshold and group, message accuracy and wrong messages let through."""
    names = list(result["presets"])
    head = "threshold | " + " | ".join(f"{n}: messages, wrong passing" for n in names)
    lines = [head, "-" * len(head)]
    for k, t in enumerate(result["thresholds"]):
        cells = []
        for n in names:
            p = result["presets"][n]
            a = p["at"][k]
            cells.append(f"{a['message_accuracy']:.4f}, {a['wrong_passing']} of {p['scored_crops']} "
                         f"({100 * a['wrong_passing_per_crop']:.3f} %)")
        lines.append(f"{t:9.2f} | " + " | ".join(cells))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m detectors.row_confidence`: print the sweep, name the threshold, optionally write JSON."""
    from detectors.led_decoder import DECODER_NAMES, MIN_ROW_CONFIDENCE

    parser = argparse.ArgumentParser(
        prog="python -m detectors.row_confidence",
        description="Score a decoder's messages at several row-confidence thresholds on the validation "
                    "crops of groups of dataset folders (one group a preset), and name the smallest threshold "
                    "that lets at most "
                    f"--target of the crops through with a wrong message (the shipped pipeline uses "
                    f"{MIN_ROW_CONFIDENCE}).")
    parser.add_argument("--data", type=Path, nargs="+", action="append", required=True, metavar="DIR",
                        help="a group of dataset folders (ledcomm render) scored together, e.g. one preset's; "
                             "repeat --data for each group")
    parser.add_argument("--decoder", choices=DECODER_NAMES, default="cnn", help="decoder (default cnn)")
    parser.add_argument("--weights", type=Path, default=None, help="decoder weights (default: shipped)")
    parser.add_argument("--split", choices=("val", "train", "all"), default="val", help="which split (default val)")
    parser.add_argument("--thresholds", type=float, nargs="+", default=list(DEFAULT_THRESHOLDS), metavar="P",
                        help="thresholds to score (default 0.30 to 0.90 in steps of 0.05)")
    parser.add_argument("--target", type=float, default=TARGET_WRONG_PASSING,
                        help="most wrong messages passing the check per scored crop (default 0.001)")
    parser.add_argument("--out", type=output_path, default=None, help="also write the sweep as JSON (atomically)")
    args = parser.parse_args(argv)
    if not 0.0 <= args.target <= 1.0:
        parser.error(f"--target {args.target}: must be in [0, 1]")
    from detectors.shipped import load_decoder
    from ledcomm.atomic import atomic_write_text

    try:
        result = sweep(load_decoder(args.decoder, args.weights), args.data, args.thresholds, args.split)
    except LedcommError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    best = choose(result, args.target)
    result.update(target=args.target, chosen=best)
    print(table(result))
    print(f"smallest threshold meeting {100 * args.target:.2f} % in every group: "
          f"{'none of those scored' if best is None else best}")
    if args.out is not None:
        atomic_write_text(args.out, json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
