"""Tests of detectors/scoring.py: intervals, decoder figures, mAP50, reflection false positives."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from detectors.scoring import (
    CUT_KINDS,
    ImageDetections,
    ImageTruth,
    bootstrap_interval,
    box_iou,
    cut_kinds,
    map50,
    map50_of,
    match_classes,
    reflection_false_positives,
    row_error_breakdown,
    row_truth,
    score_rows_and_messages,
    wilson_interval,
)
from ledcomm.codec import encode, random_message
from ledcomm.palette import NOT_VISIBLE
from sim_render.classes import LED_TOWER, RAT, ROBOT


def _messages(n, seed=0):
    rng = np.random.default_rng(seed)
    return [random_message(rng) for _ in range(n)]


class TestWilson:
    def test_known_value(self):
        lo, hi = wilson_interval(50, 100)
        assert lo == pytest.approx(0.4038, abs=1e-3) and hi == pytest.approx(0.5962, abs=1e-3)

    def test_empty(self):
        assert wilson_interval(0, 0) == (0.0, 1.0)

    @given(st.integers(0, 500), st.integers(1, 500))
    def test_contains_estimate(self, k, n):
        k = min(k, n)
        lo, hi = wilson_interval(k, n)
        assert 0.0 <= lo <= k / n + 1e-9 and k / n <= hi + 1e-9 and hi <= 1.0


class TestBootstrap:
    def test_interval_brackets_mean(self):
        rng = np.random.default_rng(0)
        x = rng.random((200, 8)) < 0.9
        lo, hi = bootstrap_interval(x, np.random.default_rng(1))
        assert lo < x.mean() < hi and hi - lo < 0.1

    @pytest.mark.parametrize("rng", [0, None, np.random.RandomState(0)])
    def test_draws_only_from_a_seeded_generator(self, rng):
        from detectors.scoring import paired_difference

        with pytest.raises(TypeError, match="numpy.random.Generator"):
            bootstrap_interval(np.ones((4, 8)), rng)
        with pytest.raises(TypeError, match="numpy.random.Generator"):
            paired_difference(np.ones((4, 8)), np.ones((4, 8)), rng)

    @pytest.mark.parametrize("a, b", [(np.zeros((0, 8)), np.zeros((0, 8))), (np.ones((4, 8)), np.ones((3, 8)))])
    def test_a_paired_difference_needs_pairs(self, a, b):
        from detectors.scoring import paired_difference

        with pytest.raises(ValueError, match="two non-empty arrays of one shape"):
            paired_difference(a, b, np.random.default_rng(0))


class TestRowTruth:
    def test_minus_one_is_not_visible(self):
        assert row_truth([0, -1, 5]).tolist() == [0, NOT_VISIBLE, 5]


class TestScoreRowsAndMessages:
    def test_perfect(self):
        msgs = _messages(20)
        sym = np.array([encode(m).symbols for m in msgs])
        out = score_rows_and_messages(sym, sym, msgs, np.full(20, 30.0), np.random.default_rng(0))
        assert out["row_accuracy"] == 1.0 and out["message_accuracy"] == 1.0
        assert out["undetected_error_rate"] == 0.0

    def test_single_row_error_is_detected(self):
        msgs = _messages(10)
        truth = np.array([encode(m).symbols for m in msgs])
        pred = truth.copy()
        pred[:, 3] = (pred[:, 3] + 1) % 6
        out = score_rows_and_messages(pred, truth, msgs, np.full(10, 30.0), np.random.default_rng(0))
        assert out["row_accuracy"] == pytest.approx(7 / 8)
        assert out["message_accuracy"] == 0.0 and out["undetected_error_rate"] == 0.0

    def test_cancelling_double_error_is_undetected(self):
        msgs = _messages(10)
        truth = np.array([encode(m).symbols for m in msgs])
        pred = truth.copy()
        pred[:, 0] = (pred[:, 0] + 1) % 6
        pred[:, 1] = (pred[:, 1] + 5) % 6  # sum unchanged mod 6: the check passes
        out = score_rows_and_messages(pred, truth, msgs, np.full(10, 30.0), np.random.default_rng(0))
        assert out["message_accuracy"] == 0.0
        assert out["undetected_error_rate"] > 0.0

    def test_small_towers_are_not_scored_but_binned(self):
        msgs = _messages(4)
        truth = np.array([encode(m).symbols for m in msgs])
        pred = truth.copy()
        pred[:2] = NOT_VISIBLE
        out = score_rows_and_messages(pred, truth, msgs, np.array([10.0, 10.0, 50.0, 50.0]), np.random.default_rng(0))
        assert out["row_accuracy"] == 1.0 and out["details"]["crops"] == 2
        small = out["size_bins"][0]
        assert small["crops"] == 2 and small["row_accuracy"]["value"] == 0.0

    def test_no_message_crops_are_left_out_of_message_rates(self):
        msgs = [None, None]
        truth = np.full((2, 8), NOT_VISIBLE)
        out = score_rows_and_messages(truth, truth, msgs, np.full(2, 30.0), np.random.default_rng(0))
        assert out["row_accuracy"] == 1.0 and math.isnan(out["message_accuracy"])

    def test_partly_hidden_messages_are_left_out_of_message_rates(self):
        # two towers show valid messages; the second has a row cut off by the frame edge, so
        # its crop cannot show the message: it counts for rows but not for messages
        msgs = _messages(2)
        truth = np.array([encode(m).symbols for m in msgs])
        truth[1, 7] = NOT_VISIBLE
        out = score_rows_and_messages(truth, truth, msgs, np.full(2, 30.0), np.random.default_rng(0))
        assert out["row_accuracy"] == 1.0 and out["message_accuracy"] == 1.0
        assert out["details"]["valid_message_crops"] == 1
        assert out["details"]["valid_message_partly_hidden_crops"] == 1
        assert out["details"]["message_accuracy_partly_hidden"]["value"] == 0.0

    def test_messages_use_the_decode_symbols(self):
        msgs = _messages(10)
        truth = np.array([encode(m).symbols for m in msgs])
        pred = truth.copy()
        pred[:, 0] = (pred[:, 0] + 1) % 6
        pred[:, 1] = (pred[:, 1] + 5) % 6  # a cancelling double error: passes the check
        unsure = pred.copy()
        unsure[:, 1] = NOT_VISIBLE  # the second wrong row was unsure: the frame is rejected
        plain = score_rows_and_messages(pred, truth, msgs, np.full(10, 30.0), np.random.default_rng(0))
        out = score_rows_and_messages(pred, truth, msgs, np.full(10, 30.0), np.random.default_rng(0),
                                      decode_symbols=unsure)
        assert out["row_accuracy"] == plain["row_accuracy"] == pytest.approx(6 / 8)
        assert plain["undetected_error_rate"] > 0.0 and out["undetected_error_rate"] == 0.0

    def test_length_mismatch(self):
        with pytest.raises(ValueError, match="same length"):
            score_rows_and_messages(np.zeros((2, 8)), np.zeros((3, 8)), [None] * 2, np.ones(2),
                                    np.random.default_rng(0))

    @pytest.mark.parametrize("bad", [9, -1])
    def test_a_predicted_class_past_the_seven_is_named(self, bad):
        """It indexed past the 7x7 confusion matrix (a raw IndexError)."""
        pred = np.zeros((2, 8), np.int64)
        pred[1, 3] = bad
        with pytest.raises(ValueError, match="pred_symbols must be row classes 0..6"):
            score_rows_and_messages(pred, np.zeros((2, 8)), [None] * 2, np.ones(2), np.random.default_rng(0))


class TestRowErrorBreakdown:
    def _case(self):
        truth = np.array([[0, 1, 2, 3, 4, 5, 0, 1], [0, 1, 2, 3, 4, 5, NOT_VISIBLE, NOT_VISIBLE]] * 2)
        pred = truth.copy()
        pred[0, 2] = 1  # a colour read as the row below's colour
        pred[0, 4] = 0  # a colour read as a colour no neighbour shows
        pred[1, 0] = NOT_VISIBLE  # a colour read as not visible
        pred[1, 6] = 2  # not visible read as a colour
        pred[3, 1] = 5  # in a crop that is not scored
        vis = np.ones((4, 8))
        vis[1, 0] = 0.6
        vis[1, 6] = 0.4
        cut = np.zeros((4, 4), dtype=bool)
        cut[1, [1, 2]] = True  # the second crop: bottom and left (a corner)
        return pred, truth, vis, cut, np.array([True, True, True, False])

    def test_kinds_of_error(self):
        out = row_error_breakdown(*self._case())
        assert out["errors"] == {"rows": 4, "colour_as_other_colour": 2, "of_which_a_neighbours_colour": 1,
                                 "colour_as_not_visible": 1, "not_visible_as_colour": 1}

    def test_bins_add_up(self):
        out = row_error_breakdown(*self._case())
        vis = {tuple(b["visibility"]): b for b in out["by_visibility"]}
        assert vis[(0.3, 0.5)]["errors"] == 1 and vis[(0.5, 0.7)]["errors"] == 1 and vis[(0.9, 1.0)]["errors"] == 2
        assert sum(b["rows"] for b in out["by_visibility"]) == 24
        cut = out["by_cut"]
        assert list(cut) == list(CUT_KINDS)
        assert cut["corner"] == {"crops": 1, "rows": 8, "errors": 2, "row_accuracy": 0.75}
        assert cut["uncut"]["crops"] == 2 and cut["uncut"]["errors"] == 2 and cut["side"]["rows"] == 0
        assert cut["side"]["row_accuracy"] is None

    def test_without_cut_edges(self):
        pred, truth, vis, _cut, scored = self._case()
        assert "by_cut" not in row_error_breakdown(pred, truth, vis, None, scored)

    def test_cut_kinds(self):
        cut = np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 1]], bool)
        assert [CUT_KINDS[k] for k in cut_kinds(cut)] == ["uncut", "top_or_bottom", "top_or_bottom", "side", "side",
                                                         "corner"]


class TestBoxIou:
    def test_values(self):
        iou = box_iou([[0, 0, 10, 10]], [[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 30, 30]])
        np.testing.assert_allclose(iou, [[1.0, 1 / 3, 0.0]])


def _det(boxes, scores, classes):
    return ImageDetections(np.array(boxes, float).reshape(-1, 4), np.array(scores, float), np.array(classes, int))


def _truth(boxes, classes, robots=(), towers=()):
    return ImageTruth(np.array(boxes, float).reshape(-1, 4), np.array(classes, int),
                      np.array(robots, float).reshape(-1, 4), np.array(towers, float).reshape(-1, 4))


class TestMap50:
    def test_perfect_and_missing(self):
        truth = [_truth([[0, 0, 10, 10], [20, 20, 40, 40]], [ROBOT, RAT])]
        perfect = map50([_det([[0, 0, 10, 10], [20, 20, 40, 40]], [0.9, 0.8], [ROBOT, RAT])], truth)
        assert perfect["map50"] == pytest.approx(1.0)
        half = map50([_det([[0, 0, 10, 10]], [0.9], [ROBOT])], truth)
        assert half["per_class"]["robot"] == pytest.approx(1.0) and half["per_class"]["rat"] == 0.0
        assert half["map50"] == pytest.approx(0.5) and half["per_class"]["grain"] is None

    def test_false_positive_ranked_first_lowers_ap(self):
        truth = [_truth([[0, 0, 10, 10]], [ROBOT])]
        out = map50([_det([[50, 50, 60, 60], [0, 0, 10, 10]], [0.9, 0.5], [ROBOT, ROBOT])], truth)
        assert 0.4 < out["map50"] < 0.6


class TestResampledMap50:
    @staticmethod
    def _images(seed):
        rng = np.random.default_rng(seed)
        dets, truths = [], []
        for _ in range(12):
            n = int(rng.integers(0, 4))
            xy = rng.uniform(0, 200, (n, 2))
            boxes = np.concatenate([xy, xy + rng.uniform(10, 30, (n, 2))], axis=1)
            cls = rng.choice([ROBOT, RAT, LED_TOWER], n)
            keep = rng.random(n) < 0.7  # some truth missed
            jitter = boxes[keep] + rng.normal(0, 3, (int(keep.sum()), 4))
            fp = rng.uniform(0, 200, (2, 2))
            det_boxes = np.concatenate([jitter, np.concatenate([fp, fp + 15], axis=1)])
            det_cls = np.concatenate([cls[keep], rng.choice([ROBOT, RAT], 2)])
            dets.append(_det(det_boxes, rng.random(len(det_boxes)), det_cls))
            truths.append(_truth(boxes, cls))
        return dets, truths

    def test_counts_of_one_give_map50_and_counts_act_as_copies_of_images(self):
        dets, truths = self._images(3)
        matches = match_classes(dets, truths)
        def same(a, b):
            assert a["map50"] == pytest.approx(b["map50"]) and a["per_class"].keys() == b["per_class"].keys()
            for k, v in b["per_class"].items():
                got = a["per_class"][k]
                assert (got is None) == (v is None) and (v is None or got == pytest.approx(v))

        plain = map50(dets, truths)
        assert map50_of(matches) == plain
        same(map50_of(matches, np.ones(12)), plain)
        counts = np.array([2, 0, 1, 3, 0, 1, 1, 0, 2, 1, 1, 0])
        copies = [i for i, c in enumerate(counts) for _ in range(c)]
        resampled = map50_of(matches, counts)
        same(resampled, map50([dets[i] for i in copies], [truths[i] for i in copies]))
        assert resampled["map50"] != pytest.approx(plain["map50"])  # the resample does change it

    def test_paired_difference_of_a_detector_with_itself_is_zero_and_a_worse_one_is_below(self, benchmark_script):
        bench = benchmark_script("detector_compare")
        dets, truths = self._images(5)
        base = match_classes(dets, truths)
        same = bench.paired_differences(base, base, 12, np.random.default_rng(0), 50)
        assert same["map50"] == {"diff": 0.0, "ci95": [0.0, 0.0]}
        worse_dets = [_det(d.boxes + 40.0, d.scores, d.classes) for d in dets]  # every box off its object
        worse = bench.paired_differences(base, match_classes(worse_dets, truths), 12, np.random.default_rng(0), 50)
        assert worse["map50"]["diff"] < 0 and worse["map50"]["ci95"][1] < 0


class TestReflectionFalsePositives:
    def test_counts_reflected_robot_detected_as_robot(self):
        truth = [_truth([[0, 0, 10, 10]], [ROBOT], robots=[[50, 0, 60, 10], [80, 0, 90, 10]])]
        out = reflection_false_positives([_det([[50, 0, 60, 10], [0, 0, 10, 10]], [0.9, 0.9], [ROBOT, ROBOT])], truth)
        assert out["n"] == 2 and out["fooled"] == 1 and out["value"] == 0.5

    def test_tower_of_reflection_counts_and_low_confidence_does_not(self):
        truth = [_truth([], [], robots=[[50, 0, 60, 20]], towers=[[53, 0, 57, 8]])]
        fooled = reflection_false_positives([_det([[53, 0, 57, 8]], [0.5], [LED_TOWER])], truth)
        assert fooled["fooled"] == 1
        weak = reflection_false_positives([_det([[53, 0, 57, 8]], [0.1], [LED_TOWER])], truth)
        assert weak["fooled"] == 0
        assert reflection_false_positives([_det([[53, 0, 57, 8]], [0.5], [LED_TOWER])], truth, conf=0.6)["fooled"] == 0
        assert reflection_false_positives([_det([[53, 0, 57, 8]], [0.1], [LED_TOWER])], truth, conf=0.05)["fooled"] == 1

    def test_detection_on_real_object_is_not_a_reflection_fp(self):
        truth = [_truth([[50, 0, 60, 10]], [ROBOT], robots=[[50, 0, 60, 10]])]
        out = reflection_false_positives([_det([[50, 0, 60, 10]], [0.9], [ROBOT])], truth)
        assert out["fooled"] == 0
