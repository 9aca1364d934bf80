"""How much placing the rows right is worth for towers the frame cuts at a corner.

For every scored crop (tower >= 24 px) whose box a vertical and a horizontal frame edge cut at
once, a decoder reads the tower cut four ways: the box as it is, the least completion
(`complete_corners` with the decoder's own aspect, as `datasets.crops.CORNER_GEOMETRY` for the
shipped one: as tall as the visible width implies, as wide as the visible height implies), that
completion with the tapered aspect (`TAPERED_GEOMETRY`), and the true box — grown past the cut
edges to the tower's true height from the labels (`height_px`) and the width the tapered aspect
gives it, scaled by the median width / tapered width of the set's uncut towers. The true box is
not available at run time; it bounds what any completion can give a decoder that is not
retrained. `--scales` adds the least completion grown further by each factor on its cut axes
(what a larger completion at inference would give). Also reports each completion's height as a
share of the true one, and the rows read over all sets together.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/corner_completion.py --weights data/weights/cnn_stage9.safetensors \\
        --data data/eval_nominal data/eval_hard --out benchmarks/results/corner_completion.json
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from cli_checks import check_datasets, check_weights, reports_errors  # beside the script


def corner_crops(folder: Path, decoder, splits: tuple[str, ...] = ("train", "val"),
                 scales: tuple[float, ...] = ()) -> dict:
    """Row accuracy of `decoder` on one dataset's scored corner-cut crops, cut four ways (and per scale)."""
    from datasets.crops import TAPERED_GEOMETRY, complete_clipped_box, crop_tower, cut_edges, grow_past_cut
    from datasets.io import read_png
    from datasets.layout import DatasetLayout
    from datasets.manifest import frame_size
    from datasets.records import crop_records, row_labels
    from detectors.scoring import CUT_KINDS, SCORED_MIN_HEIGHT_PX, cut_kinds

    layout = DatasetLayout(folder)
    width, height = frame_size(folder)
    records = [(s, r) for s in splits for r in crop_records(folder, s)]
    edges = np.array([cut_edges(r["box"], width, height) for _, r in records], dtype=bool).reshape(-1, 4)
    kinds = cut_kinds(edges)
    width_scale = float(np.median([(r["box"][2] - r["box"][0]) / TAPERED_GEOMETRY.tower_width(r["height_px"], height)
                                   for (_, r), kind in zip(records, kinds, strict=True) if kind == 0]))
    geometry = replace(decoder.geometry, complete_corners=False)  # the crop around a given box, as the decoder cuts
    least = replace(geometry, complete_corners=True)
    tapered = replace(least, tower_aspect=TAPERED_GEOMETRY.tower_aspect, aspect_taper=TAPERED_GEOMETRY.aspect_taper)
    ways = {"as_cut": [], "least": [], "least_tapered": [], "true_box": [], **{f"least_x{k:g}": [] for k in scales}}
    heights = {"as_cut": [], "least": [], "least_tapered": []}
    truth, frames = [], {}
    for (split, r), (top, _bottom, left, _right), kind in zip(records, edges, kinds, strict=True):
        if r["height_px"] < SCORED_MIN_HEIGHT_PX or CUT_KINDS[kind] != "corner":
            continue
        key = (split, r["image"])
        if key not in frames:
            frames = {key: read_png(layout.images(split) / r["image"])}
        frame = frames[key]
        x1, y1, x2, y2 = r["box"]
        tall = max(y2 - y1, r["height_px"])
        wide = max(x2 - x1, width_scale * TAPERED_GEOMETRY.tower_width(r["height_px"], height))
        true_box = grow_past_cut(r["box"], tall, wide, top, left)
        ways["as_cut"].append(crop_tower(frame, r["box"], geometry))
        ways["least"].append(crop_tower(frame, r["box"], least))
        ways["least_tapered"].append(crop_tower(frame, r["box"], tapered))
        ways["true_box"].append(crop_tower(frame, true_box, geometry))
        lx1, ly1, lx2, ly2 = complete_clipped_box(r["box"], width, height, least)
        for k in scales:
            grown = grow_past_cut(r["box"], k * (ly2 - ly1), k * (lx2 - lx1), top, left)
            ways[f"least_x{k:g}"].append(crop_tower(frame, grown, geometry))
        for name, g in (("as_cut", geometry), ("least", least), ("least_tapered", tapered)):
            b = complete_clipped_box(r["box"], width, height, g)
            heights[name].append((b[3] - b[1]) / r["height_px"])
        truth.append(row_labels(r["rows"]))
    truth = np.array(truth, dtype=np.int64).reshape(-1, 8)
    out = {"crops": len(truth), "rows": int(truth.size), "row_accuracy": {}, "height_share_median": {}}
    for name, crops in ways.items():
        if crops:
            pred = decoder.predict_proba(np.stack(crops)).argmax(axis=-1)
            out["row_accuracy"][name] = float((pred == truth).mean())
    for name, share in heights.items():
        out["height_share_median"][name] = float(np.median(share)) if share else None
    return out


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from detectors.shipped import load_decoder
    from ledcomm.atomic import atomic_write_text, check_output_file, output_path
    from ledcomm.values import json_safe

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, nargs="+", required=True, metavar="DIR", help="dataset folders")
    parser.add_argument("--weights", type=Path, default=None, help="cnn decoder weights (default: shipped)")
    parser.add_argument("--split", choices=("all", "train", "val"), default="all", help="which split (default all)")
    parser.add_argument("--scales", type=float, nargs="*", default=[], metavar="K",
                        help="also the least completion grown by these factors, e.g. 1.05 1.1")
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/corner_completion.json"))
    args = parser.parse_args(argv)
    splits = ("train", "val") if args.split == "all" else (args.split,)
    check_datasets(args.data, "--data", splits, holding="crops")  # before the work, not after it
    check_weights(args.weights, "--weights")
    check_output_file(args.out, "--out", (".json",))
    decoder = load_decoder("cnn", args.weights)
    result = {"weights": str(args.weights or "shipped"), "split": args.split, "sets": {}}
    for folder in args.data:
        r = corner_crops(folder, decoder, splits, tuple(args.scales))
        result["sets"][folder.name] = r
        acc = ", ".join(f"{k} {100 * v:.1f} %" for k, v in r["row_accuracy"].items())
        share = ", ".join(f"{k} {v:.2f}" for k, v in r["height_share_median"].items() if v is not None)
        print(f"{folder.name}: {r['crops']} corner crops; rows read: {acc}; height / true (median): {share}")
    rows = sum(r["rows"] for r in result["sets"].values())
    if rows and len(args.data) > 1:
        names = next(iter(result["sets"].values()))["row_accuracy"]
        result["all"] = {"rows": rows, "row_accuracy": {
            k: sum(r["row_accuracy"][k] * r["rows"] for r in result["sets"].values() if k in r["row_accuracy"]) / rows
            for k in names}}
        print(f"all {rows // 8} corner crops: " + ", ".join(
            f"{k} {100 * v:.1f} %" for k, v in result["all"]["row_accuracy"].items()))
    atomic_write_text(args.out, json.dumps(json_safe(result), indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
