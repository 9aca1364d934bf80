"""Soft-decision reading: what repairing the frames that fail to decode would give (not shipped).

The check symbol detects every single-row error but corrects none. With the decoder's row
probabilities it can do more: a frame that fails to decode under the reading rule
(`detectors.led_decoder.read_symbols`) is replaced by the most likely frame that does decode,
among each row's best colour and every change of one row to another colour, the likelihood
being the product of the rows' probabilities. The repair is taken only when that frame's
probability is at least `--joint` (the decoder must believe every row of it, so a tower that
shows no whole message is not "repaired" into one). Per preset group, reading-rule threshold
and joint floor: message accuracy and the wrong messages let through, as
`detectors.row_confidence` scores them (the 0.1 % rule applies per group). Run it on
validation renders, never on the evaluation ones:

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/check_repair.py --data data/val_nominal7 data/val_nominal8 \\
        --data data/val_hard9 data/val_hard10 --out benchmarks/results/check_repair.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from cli_checks import check_datasets, check_weights, reports_errors  # beside the script

from ledcomm.atomic import atomic_write_text, check_output_file, output_path
from ledcomm.values import json_safe

THRESHOLDS = (0.75, 0.8, 0.85, 0.9)
JOINT_FLOORS = (0.05, 0.1, 0.2, 0.3)


def repair(probs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame the most likely frame that decodes, within one row of each row's best colour, and its probability.

    Args:
        probs: (N, 8, 7) row probabilities.

    Returns:
        frames: int64 (N, 8) (each row's best colour where no candidate decodes) and their
        probabilities (N,) (0 where none decodes).
    """
    from ledcomm.codec import Status, symbols_to_codes
    from ledcomm.frame import N_ROWS
    from ledcomm.palette import N_DATA_SYMBOLS

    n = len(probs)
    logp = np.log(np.clip(np.asarray(probs, np.float64)[:, :, :N_DATA_SYMBOLS], 1e-12, 1.0))
    best = logp.argmax(axis=-1)
    candidates = [best]
    for row in range(N_ROWS):
        for symbol in range(N_DATA_SYMBOLS):
            changed = best.copy()
            changed[:, row] = symbol
            candidates.append(changed)
    cand = np.stack(candidates, axis=1)  # (N, K, 8)
    loglik = np.take_along_axis(logp, cand.transpose(0, 2, 1), axis=-1).sum(axis=1)  # (N, K)
    _, status = symbols_to_codes(cand.reshape(-1, N_ROWS))
    loglik = np.where((status == Status.OK).reshape(n, -1), loglik, -np.inf)
    k = loglik.argmax(axis=1)
    return cand[np.arange(n), k], np.exp(loglik[np.arange(n), k])


def score_group(decoder, folders: list[Path], thresholds=THRESHOLDS, floors=JOINT_FLOORS) -> dict:
    """Messages and wrong messages let through, per threshold, without repair and with each joint floor."""
    from detectors.led_decoder import read_symbols
    from detectors.scoring import SCORED_MIN_HEIGHT_PX, decode_outcomes, message_in_view
    from detectors.train_decoder import concat_crops, load_crops
    from ledcomm.codec import Status, symbols_to_codes

    sets = [load_crops(f, s, geometry=decoder.geometry) for f in folders for s in ("train", "val")]
    crops = concat_crops([c for c in sets if len(c)])
    probs = decoder.predict_proba(crops.images)
    scored = crops.heights_px >= SCORED_MIN_HEIGHT_PX
    in_view = message_in_view(crops.rows, crops.messages) & scored
    fixed, joint = repair(probs)
    fixed_right, fixed_wrong = decode_outcomes(fixed, crops.messages)
    rows = []
    for t in thresholds:
        read = read_symbols(probs, t)
        right, wrong = decode_outcomes(read, crops.messages)
        _, status = symbols_to_codes(read)
        failed = status != Status.OK
        for floor in (None, *floors):
            use = np.zeros_like(failed) if floor is None else failed & (joint >= floor)
            r, w = np.where(use, fixed_right, right), np.where(use, fixed_wrong, wrong)
            rows.append({"threshold": t, "joint_floor": floor, "message_accuracy": float(r[in_view].mean()),
                         "wrong_passing": int(w[scored].sum()), "wrong_passing_per_crop": float(w[scored].mean()),
                         "repaired": int(use[scored].sum())})
    return {"folders": [str(f) for f in folders], "scored_crops": int(scored.sum()),
            "valid_message_crops": int(in_view.sum()), "at": rows}


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from detectors.row_confidence import TARGET_WRONG_PASSING, group_name
    from detectors.shipped import load_decoder

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, nargs="+", action="append", required=True, metavar="DIR",
                        help="a group of dataset folders scored together (one preset's); repeat per group")
    parser.add_argument("--weights", type=Path, default=None, help="cnn weights (default: the shipped decoder)")
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/check_repair.json"))
    args = parser.parse_args(argv)
    check_datasets([f for group in args.data for f in group], "--data", holding="crops")  # before the work
    check_weights(args.weights, "--weights")
    check_output_file(args.out, "--out", (".json",))
    decoder = load_decoder("cnn", weights=args.weights)
    groups = {group_name(g): score_group(decoder, g) for g in args.data}
    names = list(groups)
    print("threshold  joint | " + " | ".join(f"{n}: messages, wrong passing" for n in names))
    for k, row in enumerate(groups[names[0]]["at"]):
        cells = [groups[n]["at"][k] for n in names]
        ok = all(c["wrong_passing_per_crop"] <= TARGET_WRONG_PASSING for c in cells)
        floor = "-" if row["joint_floor"] is None else f"{row['joint_floor']:.2f}"
        print(f"{row['threshold']:9.2f} {floor:>6} | " + " | ".join(
            f"{c['message_accuracy']:.4f}, {c['wrong_passing']} ({100 * c['wrong_passing_per_crop']:.3f} %)"
            for c in cells) + ("   <= 0.1 % in every group" if ok else ""))
    atomic_write_text(args.out, json.dumps(json_safe({"benchmark": "check_repair", "groups": groups}), indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
