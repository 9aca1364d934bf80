"""Would reading the likeliest message, where the rows as read give none, decode more messages safely?

The pipeline decodes a frame from its rows as `detectors.led_decoder.read_symbols` reads them
(rows under the row-confidence threshold count as not visible). This measures a fallback for
the frames that then give no message: take the likeliest frame that passes the check symbol —
each row's likeliest colour, or that frame with the one row changed that costs least to make
the check pass — and accept it when the rows' probabilities of showing exactly it multiply to
at least `--fallbacks P`. Per group of dataset folders (one group a preset, as
`detectors.row_confidence` takes them) and per fallback: message accuracy over the scored
crops that show a whole message, and the wrong messages that pass the check per scored crop,
beside the rule alone. Choose on validation renders (seeds 1019-1022), then read the
evaluation renders:

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/message_fallback.py --data data/val_nominal7 data/val_nominal8 \\
        --data data/val_hard9 data/val_hard10 --out benchmarks/results/message_fallback_val.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from cli_checks import check_datasets, check_weights, reports_errors  # beside the script

from ledcomm.atomic import atomic_write_text, check_output_file, output_path
from ledcomm.palette import N_DATA_SYMBOLS


def likeliest_codeword(probs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For probabilities (N, 8, 7): the likeliest frame of colours that passes the check symbol,
    among each row's likeliest colour and the frames one row away from it, and its probability
    (the product of its rows' probabilities, so a row likely not visible makes it unlikely).

    Returns:
        int64 (N, 8) frames, float64 (N,) probabilities.
    """
    logp = np.log(np.asarray(probs, dtype=np.float64)[..., :N_DATA_SYMBOLS] + 1e-12)
    best = logp.argmax(axis=-1)
    data_sum = best[:, :-1].sum(axis=1)
    needed = np.empty_like(best)  # the colour each row must show for the check to pass, the others kept
    needed[:, :-1] = (best[:, -1:] - 1 - (data_sum[:, None] - best[:, :-1])) % N_DATA_SYMBOLS
    needed[:, -1] = (data_sum + 1) % N_DATA_SYMBOLS
    at = np.arange(len(best))
    cost = (np.take_along_axis(logp, best[..., None], -1) - np.take_along_axis(logp, needed[..., None], -1))[..., 0]
    change = cost.argmin(axis=1)
    frames = best.copy()
    fails = needed[:, -1] != best[:, -1]
    frames[at[fails], change[fails]] = needed[at[fails], change[fails]]
    return frames, np.exp(np.take_along_axis(logp, frames[..., None], -1)[..., 0].sum(axis=1))


def fallback_read(probs: np.ndarray, min_confidence: float, min_message_probability: float) -> np.ndarray:
    """`read_symbols(probs, min_confidence)`, and where that frame gives no message, the likeliest
    codeword when its probability is at least `min_message_probability` (else the frame as read)."""
    from detectors.led_decoder import read_symbols
    from ledcomm.codec import Status, symbols_to_codes

    read = read_symbols(probs, min_confidence)
    _, status = symbols_to_codes(read)
    frames, probability = likeliest_codeword(probs)
    take = (status != Status.OK) & (probability >= min_message_probability)
    return np.where(take[:, None], frames, read)


def _figures(symbols: np.ndarray, messages, scored: np.ndarray, in_view: np.ndarray) -> dict:
    """Messages read from `symbols` over the crops `in_view`, wrong ones passing the check over the `scored`."""
    from detectors.scoring import decode_outcomes

    correct, undetected = decode_outcomes(symbols, messages)
    return {"message_accuracy": float(correct[in_view].mean()) if in_view.any() else None,
            "wrong_messages": int((~correct[in_view]).sum()),
            "wrong_passing": int(undetected[scored].sum()),
            "wrong_passing_per_crop": float(undetected[scored].mean()) if scored.any() else None}


def measure(decoder, groups: list[list[Path]], min_confidence: float, fallbacks: list[float], split: str) -> dict:
    """The module docstring's figures per group: `{"presets": {name: {..., "rule": {...}, "fallbacks": [...]}}}`."""
    from detectors.evaluate import load_split_crops
    from detectors.row_confidence import group_name
    from detectors.scoring import SCORED_MIN_HEIGHT_PX, message_in_view
    from detectors.train_decoder import concat_crops

    out = {"split": split, "min_row_confidence": min_confidence, "presets": {}}
    for members in groups:
        crops = concat_crops([load_split_crops(f, split, decoder.geometry) for f in members])
        scored = crops.heights_px >= SCORED_MIN_HEIGHT_PX
        in_view = scored & message_in_view(crops.rows, crops.messages)
        probs = decoder.predict_proba(crops.images)

        out["presets"][group_name(members)] = {
            "folders": [str(f) for f in members], "scored_crops": int(scored.sum()),
            "valid_message_crops": int(in_view.sum()),
            "rule": _figures(fallback_read(probs, min_confidence, np.inf), crops.messages, scored, in_view),
            "fallbacks": [{"min_message_probability": p,
                           **_figures(fallback_read(probs, min_confidence, p), crops.messages, scored, in_view)}
                          for p in fallbacks]}
    return out


def table(result: dict) -> str:
    """Per preset: the rule alone, then each fallback (messages, wrong ones, wrong ones passing the check)."""
    lines = []
    for name, p in result["presets"].items():
        lines.append(f"{name}: {p['scored_crops']} scored crops, {p['valid_message_crops']} show a whole message")
        for label, f in [("rule alone", p["rule"])] + [(f"fallback {f['min_message_probability']:.2f}", f)
                                                        for f in p["fallbacks"]]:
            acc = "n/a" if f["message_accuracy"] is None else f"{100 * f['message_accuracy']:.2f} %"
            lines.append(f"  {label:14s} messages {acc} ({f['wrong_messages']} not read right), "
                         f"wrong passing the check {f['wrong_passing']}")
    return "\n".join(lines)


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from detectors.led_decoder import DECODER_NAMES, MIN_ROW_CONFIDENCE
    from detectors.shipped import load_decoder

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, nargs="+", action="append", required=True, metavar="DIR",
                        help="a group of dataset folders scored together (one preset); repeat for each group")
    parser.add_argument("--decoder", choices=DECODER_NAMES, default="cnn", help="decoder (default cnn)")
    parser.add_argument("--weights", type=Path, default=None, help="decoder weights (default: shipped)")
    parser.add_argument("--split", choices=("val", "train", "all"), default="all", help="which split (default all)")
    parser.add_argument("--row-confidence", type=float, default=MIN_ROW_CONFIDENCE,
                        help=f"the rule's row-confidence threshold (default {MIN_ROW_CONFIDENCE})")
    parser.add_argument("--fallbacks", type=float, nargs="+", default=[0.3, 0.35, 0.4, 0.45, 0.5], metavar="P",
                        help="least probability of the likeliest message to take it (default 0.3 to 0.5)")
    parser.add_argument("--out", type=output_path, default=None, help="write the figures here as JSON (atomically)")
    args = parser.parse_args(argv)
    if not all(0.0 <= p <= 1.0 for p in [args.row_confidence, *args.fallbacks]):
        parser.error("--row-confidence and --fallbacks must be in [0, 1]")
    splits = ("train", "val") if args.split == "all" else (args.split,)
    check_datasets([f for group in args.data for f in group], "--data", splits, holding="crops")  # before the work
    check_weights(args.weights, "--weights")
    if args.out is not None:
        check_output_file(args.out, "--out", (".json",))
    result = measure(load_decoder(args.decoder, args.weights), args.data, args.row_confidence,
                     args.fallbacks, args.split)
    print(table(result))
    if args.out is not None:
        atomic_write_text(args.out, json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
