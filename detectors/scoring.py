"""Perception scoring, as DESIGN.md "How perception is scored" defines it.

One module for every report: `ledcomm evaluate`, the model cards, the perception bench
and the robustness bench all call these functions.

* Row truth: the row's symbol, or not visible (`NOT_VISIBLE`, -1 on disk) when under
  half of it shows. Scored crops: tower at least `SCORED_MIN_HEIGHT_PX` tall in the frame.
* Row accuracy over all rows of scored crops (bootstrap CI over crops); message accuracy
  and undetected-error rate over scored crops that show a valid message (Wilson CIs).
* Detector: mAP50 over all classes (COCO 101-point interpolation) and per class; the
  reflection false-positive rate per reflected robot in view.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ledcomm.codec import Status, message_to_code, symbols_to_codes
from ledcomm.frame import N_ROWS
from ledcomm.message import Message
from ledcomm.palette import N_CLASSES, NOT_VISIBLE
from ledcomm.values import check_rng
from sim_render.classes import CLASS_NAMES, LED_TOWER, ROBOT

SCORED_MIN_HEIGHT_PX = 24.0
"""Crops whose tower is at least this tall (pixels, full frame) are scored."""

SIZE_BINS_PX: tuple[float, ...] = (0.0, 12.0, 24.0, 48.0, 96.0, math.inf)
"""Edges of the tower-height bins reported beside the scored figures."""

DETECTION_CONF = 0.25
"""Confidence from which a detection counts for the reflection false-positive rate."""

IOU_MATCH = 0.5

CUT_KINDS: tuple[str, ...] = ("uncut", "top_or_bottom", "side", "corner")
"""How the frame edge cuts a tower box, as the error breakdown reports it: not at all; at the top or
bottom only (a box cut at one of them is completed past the edge from its width); at the left or
right only; by a vertical and a horizontal edge at once (a tower right in front of the camera, which
no completion from the box alone fits)."""

VISIBILITY_BINS: tuple[float, ...] = (0.0, 0.3, 0.5, 0.7, 0.9, 1.0)
"""Edges of the row-visibility bins of the error breakdown (the truth flips to not visible at 0.5)."""


def row_truth(rows: Sequence[int]) -> np.ndarray:
    """On-disk row labels (-1 = not visible) → class indices (not visible = `NOT_VISIBLE`)."""
    rows = np.asarray(rows, dtype=np.int64)
    return np.where(rows < 0, NOT_VISIBLE, rows)


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a proportion; (0, 1) when n = 0."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def bootstrap_interval(
    per_item_correct: np.ndarray, rng: np.random.Generator, n_boot: int = 1000, level: float = 0.95
) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean over all entries, resampling items (rows of the array).

    Args:
        per_item_correct: bool or float (N, K) — e.g. crops × rows; one crop is one resampling unit.
        rng: random generator.
    """
    check_rng(rng)
    x = np.asarray(per_item_correct, dtype=np.float64)
    if len(x) == 0:
        return (0.0, 1.0)
    sums = x.reshape(len(x), -1).sum(axis=1)
    counts = np.full(len(x), x.reshape(len(x), -1).shape[1], dtype=np.float64)
    idx = rng.integers(0, len(x), size=(n_boot, len(x)))
    means = sums[idx].sum(axis=1) / counts[idx].sum(axis=1)
    alpha = (1.0 - level) / 2.0
    return (float(np.quantile(means, alpha)), float(np.quantile(means, 1.0 - alpha)))


def paired_difference(a: np.ndarray, b: np.ndarray, rng: np.random.Generator, n_boot: int = 2000) -> dict:
    """Mean of b − a over all entries with a percentile bootstrap 95 % interval, resampling items (rows of
    the arrays: crops, each of one or more rows read) in pairs: `{"value", "ci95"}`."""
    check_rng(rng)
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or not a.size:
        raise ValueError(f"paired_difference needs two non-empty arrays of one shape, got {a.shape} and {b.shape}")
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    diff = (b - a).sum(axis=1)
    per = a.shape[1]
    idx = rng.integers(0, len(diff), size=(n_boot, len(diff)))
    means = diff[idx].sum(axis=1) / (per * len(diff))
    return {"value": float(diff.sum() / (per * len(diff))), "ci95": [float(np.quantile(means, 0.025)),
                                                                      float(np.quantile(means, 0.975))]}


@dataclass(frozen=True)
class Rate:
    """A proportion with its confidence interval."""

    value: float
    low: float
    high: float
    n: int

    def to_json(self) -> dict:
        return {"value": self.value, "ci95": [self.low, self.high], "n": self.n}


def _rate(k: int, n: int) -> Rate:
    lo, hi = wilson_interval(k, n)
    return Rate(k / n if n else float("nan"), lo, hi, n)


def message_in_view(truth_rows: np.ndarray, true_messages: Sequence[Message | None]) -> np.ndarray:
    """Per crop: does it show a valid message, i.e. the tower shows one and all 8 rows are in view.

    A crop whose tower is cut by the frame edge or hidden in part shows only part of its
    message, which no decoder can read; message figures are taken over the other crops.

    Args:
        truth_rows: int (N, 8) true row classes (0..6, see `row_truth`).
        true_messages: N true messages, None where the tower shows no valid message.
    """
    truth = np.asarray(truth_rows, dtype=np.int64).reshape(-1, N_ROWS)
    valid = np.array([m is not None for m in true_messages], dtype=bool).reshape(-1)
    return valid & (truth != NOT_VISIBLE).all(axis=1)


def decode_outcomes(pred_symbols: np.ndarray, true_messages: Sequence[Message | None]) -> tuple[np.ndarray, np.ndarray]:
    """Per crop: did decoding give the true message, and did it give a wrong one that passed the check.

    Args:
        pred_symbols: int (N, 8) predicted row classes.
        true_messages: N messages (None where the tower shows no valid message).

    Returns:
        correct: bool (N,) decode returned the true message.
        undetected: bool (N,) decode returned a message different from the truth (or any
            message where there was none).
    """
    codes, status = symbols_to_codes(np.asarray(pred_symbols).reshape(-1, N_ROWS))
    truth = np.array([-1 if m is None else message_to_code(m) for m in true_messages], dtype=np.int64)
    ok = status == Status.OK
    return ok & (codes == truth), ok & (codes != truth)


def score_rows_and_messages(
    pred_symbols: np.ndarray,
    truth_rows: np.ndarray,
    true_messages: Sequence[Message | None],
    heights_px: np.ndarray,
    rng: np.random.Generator,
    min_height_px: float = SCORED_MIN_HEIGHT_PX,
    decode_symbols: np.ndarray | None = None,
) -> dict:
    """Decoder figures over the scored crops, and per size bin.

    Args:
        pred_symbols: int (N, 8) predicted row classes (0..6).
        truth_rows: int (N, 8) true row classes (0..6, see `row_truth`).
        true_messages: N true messages, None for towers that show no valid message.
        heights_px: float (N,) tower heights in the full frame, pixels.
        rng: generator for the bootstrap.
        min_height_px: scored-crop threshold.
        decode_symbols: int (N, 8) the symbols messages are decoded from, when they differ
            from `pred_symbols` (unsure rows set to not visible, `DecoderOutput.read`);
            None: `pred_symbols`.

    Returns:
        JSON-ready dict: `row_accuracy` (floats, scored crops), `message_accuracy` and
        `undetected_error_rate` (scored crops that show a valid message, see
        `message_in_view`), `details` with CIs and counts, `size_bins` with the same per bin,
        and `per_row_class_confusion` (7×7 counts, truth × prediction) over scored crops.
    """
    pred = np.asarray(pred_symbols, dtype=np.int64).reshape(-1, N_ROWS)
    truth = np.asarray(truth_rows, dtype=np.int64).reshape(-1, N_ROWS)
    heights = np.asarray(heights_px, dtype=np.float64)
    if not (len(pred) == len(truth) == len(true_messages) == len(heights)):
        raise ValueError("pred_symbols, truth_rows, true_messages and heights_px must have the same length")
    if pred.size and not (0 <= pred.min() and pred.max() < N_CLASSES):  # an index past the confusion matrix
        raise ValueError(f"pred_symbols must be row classes 0..{N_CLASSES - 1}, got {pred.min()}..{pred.max()}")
    valid = np.array([m is not None for m in true_messages], dtype=bool)
    in_view = message_in_view(truth, true_messages)
    correct, undetected = decode_outcomes(pred if decode_symbols is None else decode_symbols, true_messages)
    row_ok = pred == truth

    def summary(mask: np.ndarray) -> dict:
        rows = row_ok[mask]
        n_rows = int(rows.size)
        row_acc = float(rows.mean()) if n_rows else float("nan")
        row_ci = bootstrap_interval(rows, rng) if n_rows else (0.0, 1.0)
        vm = mask & in_view
        msg = _rate(int(correct[vm].sum()), int(vm.sum()))
        und = _rate(int(undetected[vm].sum()), int(vm.sum()))
        und_all = _rate(int(undetected[mask].sum()), int(mask.sum()))
        partly = mask & valid & ~in_view
        return {
            "crops": int(mask.sum()),
            "valid_message_crops": int(vm.sum()),
            "row_accuracy": {"value": row_acc, "ci95": list(row_ci), "n": n_rows},
            "message_accuracy": msg.to_json(),
            "undetected_error_rate": und.to_json(),
            "wrong_message_passing_check_per_crop": und_all.to_json(),
            "valid_message_partly_hidden_crops": int(partly.sum()),
            "message_accuracy_partly_hidden": _rate(int(correct[partly].sum()), int(partly.sum())).to_json(),
        }

    scored = heights >= min_height_px
    main = summary(scored)
    bins = []
    for lo, hi in zip(SIZE_BINS_PX[:-1], SIZE_BINS_PX[1:], strict=True):
        b = summary((heights >= lo) & (heights < hi))
        bins.append({"height_px": [lo, None if math.isinf(hi) else hi], **b})
    confusion = np.zeros((NOT_VISIBLE + 1, NOT_VISIBLE + 1), dtype=np.int64)
    np.add.at(confusion, (truth[scored].ravel(), pred[scored].ravel()), 1)
    return {
        "row_accuracy": main["row_accuracy"]["value"],
        "message_accuracy": main["message_accuracy"]["value"],
        "undetected_error_rate": main["undetected_error_rate"]["value"],
        "details": {"min_height_px": min_height_px, **main},
        "size_bins": bins,
        "per_row_class_confusion": confusion.tolist(),
    }


def cut_kinds(cut: np.ndarray) -> np.ndarray:
    """Index into `CUT_KINDS` per tower, from its (N, 4) cut edges (top, bottom, left, right)."""
    cut = np.asarray(cut, dtype=bool).reshape(-1, 4)
    vertical, horizontal = cut[:, 0] | cut[:, 1], cut[:, 2] | cut[:, 3]
    return np.select([vertical & horizontal, horizontal, vertical], [3, 2, 1], default=0)


def row_error_breakdown(pred: np.ndarray, truth: np.ndarray, visibility: np.ndarray,
                        cut: np.ndarray | None, scored: np.ndarray) -> dict:
    """Where a decoder's row errors lie, over the scored crops.

    Args:
        pred, truth: int (N, 8) predicted and true row classes (0..6).
        visibility: float (N, 8) visible share of each row.
        cut: bool (N, 4) frame edges cutting each tower (top, bottom, left, right), or None.
        scored: bool (N,) the crops to count.

    Returns:
        JSON-ready dict: `errors` (wrong rows) split into `colour_as_other_colour` (with
        `of_which_a_neighbours_colour`: the colour of the row above or below, a row read in the
        wrong place), `colour_as_not_visible` and `not_visible_as_colour`; `by_visibility`
        (rows, errors and accuracy per `VISIBILITY_BINS` bin); `by_cut` (crops, rows, errors and
        accuracy per `CUT_KINDS`, absent when `cut` is None).
    """
    pred, truth = (np.asarray(a, dtype=np.int64).reshape(-1, N_ROWS)[scored] for a in (pred, truth))
    vis = np.asarray(visibility, dtype=np.float64).reshape(-1, N_ROWS)[scored]
    wrong = pred != truth
    colour = truth != NOT_VISIBLE
    swapped = wrong & colour & (pred != NOT_VISIBLE)
    prev_row = np.pad(truth, ((0, 0), (1, 0)), constant_values=-1)[:, :-1]
    next_row = np.pad(truth, ((0, 0), (0, 1)), constant_values=-1)[:, 1:]

    def tally(rows: np.ndarray, errors: np.ndarray) -> dict:
        n, k = int(rows.sum()), int((errors & rows).sum())
        return {"rows": n, "errors": k, "row_accuracy": 1.0 - k / n if n else None}

    out = {
        "errors": {
            "rows": int(wrong.sum()),
            "colour_as_other_colour": int(swapped.sum()),
            "of_which_a_neighbours_colour": int((swapped & ((pred == prev_row) | (pred == next_row))).sum()),
            "colour_as_not_visible": int((wrong & colour & (pred == NOT_VISIBLE)).sum()),
            "not_visible_as_colour": int((wrong & ~colour).sum()),
        },
        "by_visibility": [
            {"visibility": [lo, hi], **tally((vis >= lo) & ((vis < hi) | (hi == VISIBILITY_BINS[-1])), wrong)}
            for lo, hi in zip(VISIBILITY_BINS[:-1], VISIBILITY_BINS[1:], strict=True)
        ],
    }
    if cut is not None:
        kinds = cut_kinds(np.asarray(cut)[scored])
        out["by_cut"] = {name: {"crops": int((kinds == i).sum()),
                                **tally(np.broadcast_to((kinds == i)[:, None], wrong.shape), wrong)}
                         for i, name in enumerate(CUT_KINDS)}
    return out


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix of boxes a (N, 4) and b (M, 4), xyxy pixels → (N, M)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.clip(rb - lt, 0, None).prod(axis=2)
    area_a = (a[:, 2:] - a[:, :2]).prod(axis=1)
    area_b = (b[:, 2:] - b[:, :2]).prod(axis=1)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


@dataclass(frozen=True)
class ImageDetections:
    """Detector output on one image: boxes (N, 4) xyxy px, scores (N,), classes (N,) int."""

    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray


@dataclass(frozen=True)
class ImageTruth:
    """Truth of one image: real boxes (M, 4) + classes (M,), and reflected robot / tower boxes."""

    boxes: np.ndarray
    classes: np.ndarray
    reflected_robots: np.ndarray
    reflected_towers: np.ndarray


def _average_precision(tp: np.ndarray, scores: np.ndarray, n_truth: float,
                       weights: np.ndarray | None = None) -> float:
    """101-point interpolated AP of detections `tp` (hit or not) ranked by `scores` against `n_truth`
    true boxes; `weights` count each detection that many times (a bootstrap resample of images)."""
    if n_truth == 0:
        return float("nan")
    if len(tp) == 0:
        return 0.0
    order = np.argsort(-scores, kind="stable")
    tp = tp[order].astype(np.float64)
    if weights is None:
        ctp, cfp = np.cumsum(tp), np.cumsum(1.0 - tp)
    else:
        w = np.asarray(weights, np.float64)[order]
        ctp, cfp = np.cumsum(w * tp), np.cumsum(w * (1.0 - tp))
    recall = ctp / n_truth
    precision = ctp / np.maximum(ctp + cfp, 1e-12)
    envelope = np.maximum.accumulate(precision[::-1])[::-1]
    points = np.linspace(0, 1, 101)
    idx = np.searchsorted(recall, points, side="left")
    return float(np.mean(np.where(idx < len(envelope), envelope[np.minimum(idx, len(envelope) - 1)], 0.0)))


@dataclass(frozen=True)
class ClassMatches:
    """One class's detections over a set of images, each matched to the truth of its own image.

    Attributes:
        tp: (D,) bool, the detection hit a true box of the class (IoU ≥ 0.5, each box once, in score order).
        scores: (D,) its confidence.
        image: (D,) the index of its image.
        n_truth: (I,) true boxes of the class per image.
    """

    tp: np.ndarray
    scores: np.ndarray
    image: np.ndarray
    n_truth: np.ndarray

    def average_precision(self, counts: np.ndarray | None = None) -> float:
        """AP50 over the images, each taken `counts[i]` times (default once); NaN without true boxes."""
        if counts is None:
            return _average_precision(self.tp, self.scores, int(self.n_truth.sum()))
        counts = np.asarray(counts, np.float64)
        return _average_precision(self.tp, self.scores, float((counts * self.n_truth).sum()), counts[self.image])


def match_classes(detections: Sequence[ImageDetections], truths: Sequence[ImageTruth],
                  n_classes: int = len(CLASS_NAMES)) -> list[ClassMatches]:
    """Every class's detections matched to their image's truth (the work `map50` does before ranking)."""
    out = []
    for c in range(n_classes):
        tps, scores, images, n_truth = [], [], [], []
        for i, (det, gt) in enumerate(zip(detections, truths, strict=True)):
            g = gt.boxes[gt.classes == c]
            n_truth.append(len(g))
            d_mask = det.classes == c
            d_boxes, d_scores = det.boxes[d_mask], det.scores[d_mask]
            order = np.argsort(-d_scores, kind="stable")
            taken = np.zeros(len(g), dtype=bool)
            ious = box_iou(d_boxes[order], g) if len(g) else np.zeros((len(order), 0))
            for k in range(len(order)):
                hit = False
                if len(g):
                    cand = np.where(~taken, ious[k], -1.0)
                    j = int(np.argmax(cand))
                    if cand[j] >= IOU_MATCH:
                        taken[j] = hit = True
                tps.append(hit)
                scores.append(d_scores[order[k]])
                images.append(i)
        out.append(ClassMatches(np.array(tps, dtype=bool), np.array(scores, dtype=np.float64),
                                np.array(images, dtype=np.int64), np.array(n_truth, dtype=np.int64)))
    return out


def map50_of(matches: Sequence[ClassMatches], counts: np.ndarray | None = None) -> dict:
    """`map50`'s result from matched detections, the images taken `counts` times (default once)."""
    per_class: dict[str, float | None] = {}
    for c, m in enumerate(matches):
        ap = m.average_precision(counts)
        per_class[CLASS_NAMES[c]] = None if math.isnan(ap) else ap
    present = [v for v in per_class.values() if v is not None]
    return {"map50": float(np.mean(present)) if present else float("nan"), "per_class": per_class}


def map50(
    detections: Sequence[ImageDetections], truths: Sequence[ImageTruth], n_classes: int = len(CLASS_NAMES)
) -> dict:
    """Mean average precision at IoU 0.5, over classes that occur in the truth.

    Returns:
        `{"map50": float, "per_class": {name: AP or None}}`.
    """
    return map50_of(match_classes(detections, truths, n_classes))


def reflection_false_positives(detections: Sequence[ImageDetections], truths: Sequence[ImageTruth],
                               conf: float = DETECTION_CONF) -> dict:
    """Reflection false-positive rate, per reflected robot in view.

    A reflected robot is fooling the detector when a robot detection (confidence ≥ `conf`,
    the pipeline's `DETECTION_CONF` by default) overlaps its box with IoU ≥ 0.5, or a led_tower
    detection overlaps its reflected tower (a reflected tower whose centre lies inside the robot's box), and that
    detection overlaps no real object (IoU < 0.5 with every real box).

    Returns:
        JSON-ready `{"value", "ci95", "n", "fooled"}`.
    """
    fooled = total = 0
    for det, gt in zip(detections, truths, strict=True):
        robots = np.asarray(gt.reflected_robots, dtype=np.float64).reshape(-1, 4)
        towers = np.asarray(gt.reflected_towers, dtype=np.float64).reshape(-1, 4)
        total += len(robots)
        if not len(robots):
            continue
        keep = det.scores >= conf
        boxes, classes = det.boxes[keep], det.classes[keep]
        if len(gt.boxes):
            spurious = box_iou(boxes, gt.boxes).max(axis=1) < IOU_MATCH
        else:
            spurious = np.ones(len(boxes), dtype=bool)
        robot_dets = boxes[spurious & (classes == ROBOT)]
        tower_dets = boxes[spurious & (classes == LED_TOWER)]
        hit_robot = np.zeros(len(robots), dtype=bool)
        if len(robot_dets):
            hit_robot = box_iou(robots, robot_dets).max(axis=1) >= IOU_MATCH
        hit_tower = np.zeros(len(robots), dtype=bool)
        if len(towers) and len(tower_dets):
            tower_hit = box_iou(towers, tower_dets).max(axis=1) >= IOU_MATCH
            cx, cy = (towers[:, 0] + towers[:, 2]) / 2, (towers[:, 1] + towers[:, 3]) / 2
            inside = (
                (cx[None] >= robots[:, None, 0]) & (cx[None] <= robots[:, None, 2])
                & (cy[None] >= robots[:, None, 1]) & (cy[None] <= robots[:, None, 3])
            )
            hit_tower = (inside & tower_hit[None]).any(axis=1)
        fooled += int((hit_robot | hit_tower).sum())
    rate = _rate(fooled, total)
    return {**rate.to_json(), "fooled": fooled}
