"""Figures of one bench point from its per-sample records, with 95 % confidence intervals.

A sample record (written by the bench for every rendered sample, see `detectors.bench`)
holds what was shown, the row truth, the measured conditions, and what every decoder read
from the true-box crop (`pred`) and, when a detector runs, whether it found the tower and
what every decoder read from the detected box (`e2e`). Row strings hold one digit per row
(0..5 a colour, 6 not visible), top row first.

The rates reuse `detectors.scoring` (Wilson intervals for per-sample rates, bootstrap over
samples for row rates). Unlike dataset scoring, a bench point is scored over **all** its
samples: the sweep is what shrinks the tower, and its height is reported per point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from detectors.scoring import decode_outcomes, score_rows_and_messages, wilson_interval
from ledcomm.codec import code_to_message, codes_to_symbols, symbols_to_codes
from ledcomm.frame import N_ROWS
from ledcomm.message import Message
from ledcomm.palette import N_CLASSES


def row_string(symbols: Sequence[int]) -> str:
    """8 row classes (0..6) → the compact record form, e.g. `01234560`."""
    return "".join(str(int(s)) for s in symbols)


def parse_rows(text: str) -> list[int]:
    """Inverse of `row_string`."""
    return [int(c) for c in text]


def rows_array(texts: Sequence[str]) -> np.ndarray:
    """Row strings → int64 (N, 8)."""
    if not texts:
        return np.zeros((0, N_ROWS), np.int64)
    return np.frombuffer("".join(texts).encode(), dtype=np.uint8).reshape(-1, N_ROWS).astype(np.int64) - ord("0")


def shown_messages(samples: Sequence[dict]) -> list[Message | None]:
    """The message each sample's tower showed (None where its frame is no valid message)."""
    shown = rows_array([s["shown"] for s in samples])
    codes, status = symbols_to_codes(shown)
    return [code_to_message(int(c)) if st == 0 else None for c, st in zip(codes, status, strict=True)]


def rate(successes: int, n: int) -> dict:
    """A proportion as `{"value", "ci95", "n", "k"}` (value NaN when n = 0)."""
    lo, hi = wilson_interval(int(successes), int(n))
    return {"value": successes / n if n else float("nan"), "ci95": [lo, hi], "n": int(n), "k": int(successes)}


def complement(r: dict) -> dict:
    """1 − a rate, its interval flipped (accuracy → error rate)."""
    lo, hi = r["ci95"]
    out = {"value": 1.0 - r["value"], "ci95": [1.0 - hi, 1.0 - lo], "n": r["n"]}
    if "k" in r:
        out["k"] = r["n"] - r["k"]
    return out


@dataclass(frozen=True)
class FrameOutcomes:
    """Whole-frame outcomes of one decoder at one point (the channel model's raw counts).

    Attributes:
        in_view: samples whose tower was in the frame.
        detected: of those, samples whose tower was found (by the detector, or all in-view
            samples when the bench ran without one).
        correct, detected_wrong, undetected_wrong: of the detected, decode gave the true
            message / failed (check, off row, reserved code) / gave another message.
        confusion: int64 (7, 7) row counts over detected samples, truth × read.
    """

    in_view: int
    detected: int
    correct: int
    detected_wrong: int
    undetected_wrong: int
    confusion: np.ndarray

    @property
    def success(self) -> int:
        """Samples read correctly end to end (detected and decoded right)."""
        return self.correct


def frame_outcomes(samples: Sequence[dict], decoder: str, end_to_end: bool) -> FrameOutcomes:
    """Count whole-frame outcomes of `decoder` over `samples`.

    Args:
        samples: sample records of one point.
        decoder: decoder name (a key of each record's `pred` / `e2e`).
        end_to_end: read the detected-box crops (`e2e`) and count detections; False reads
            the true-box crops and counts every in-view sample as detected.
    """
    view = [s for s in samples if s["in_view"]]
    if end_to_end:
        found = [s for s in view if s["det"]["found"]]
        preds = rows_array([s["e2e"][decoder] for s in found])
    else:
        found = view
        preds = rows_array([s["pred"][decoder] for s in found])
    truth = rows_array([s["truth"] for s in found])
    confusion = np.zeros((N_CLASSES, N_CLASSES), np.int64)
    np.add.at(confusion, (truth.ravel(), preds.ravel()), 1)
    correct, undetected = decode_outcomes(preds, shown_messages(found)) if found else (np.zeros(0, bool),) * 2
    n_correct, n_undetected = int(correct.sum()), int(undetected.sum())
    return FrameOutcomes(len(view), len(found), n_correct, len(found) - n_correct - n_undetected, n_undetected,
                         confusion)


def point_metrics(samples: Sequence[dict], decoders: Sequence[str], end_to_end: bool,
                  rng: np.random.Generator) -> dict:
    """Every figure of one point.

    Args:
        samples: the point's sample records.
        decoders: decoder names that were run.
        end_to_end: whether the records carry detector results.
        rng: generator for the bootstrap intervals.

    Returns:
        JSON-ready dict: `samples`, `tower_height_px` (mean), `occlusion` (mean measured
        share hidden), `reflection_in_view` (share of samples), `decoders` with per decoder
        `row_error_rate`, `message_error_rate`, `undetected_error_rate` (true-box crops) and,
        when `end_to_end`, `end_to_end` with `detection_recall`,
        `reflection_false_positive_rate` (a led_tower detection on the target's mirror image
        and not on the real tower, over samples with the mirror image in view) and per
        decoder `message_success` and `undetected_error_rate` (over in-view samples).
    """
    heights = np.array([s["height_px"] for s in samples], dtype=np.float64)
    out: dict = {
        "samples": len(samples),
        "in_view": int(sum(s["in_view"] for s in samples)),
        "tower_height_px": float(heights.mean()) if len(heights) else float("nan"),
        "occlusion": float(np.mean([s["conditions"]["occlusion"] for s in samples])) if samples else 0.0,
        "reflection_in_view": float(np.mean([s["conditions"]["reflection"] for s in samples])) if samples else 0.0,
        "decoders": {},
    }
    truth = rows_array([s["truth"] for s in samples])
    messages = shown_messages(samples)
    for name in decoders:
        pred = rows_array([s["pred"][name] for s in samples])
        scores = score_rows_and_messages(pred, truth, messages, heights, rng, min_height_px=0.0)["details"]
        out["decoders"][name] = {
            "row_error_rate": complement(scores["row_accuracy"]),
            "message_error_rate": complement(scores["message_accuracy"]),
            "undetected_error_rate": scores["undetected_error_rate"],
        }
    if end_to_end:
        view = [s for s in samples if s["in_view"]]
        mirrored = [s for s in samples if "reflection_fp" in s["det"]]
        e2e: dict = {
            "detection_recall": rate(sum(s["det"]["found"] for s in view), len(view)),
            "reflection_false_positive_rate": rate(sum(s["det"]["reflection_fp"] for s in mirrored), len(mirrored)),
            "decoders": {},
        }
        for name in decoders:
            o = frame_outcomes(samples, name, end_to_end=True)
            e2e["decoders"][name] = {
                "message_success": rate(o.correct, o.in_view),
                "undetected_error_rate": rate(o.undetected_wrong, o.in_view),
            }
        out["end_to_end"] = e2e
    return out


def random_valid_frames(rng: np.random.Generator, n: int) -> np.ndarray:
    """int64 (n, 8) frames of messages drawn uniformly over the used codewords."""
    from ledcomm.codec import N_USED_CODES

    return codes_to_symbols(rng.integers(0, N_USED_CODES, size=n))
