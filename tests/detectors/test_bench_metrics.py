"""Tests of detectors/bench_metrics.py: record strings, whole-frame outcomes, point figures."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from detectors.bench_metrics import (
    complement,
    frame_outcomes,
    parse_rows,
    point_metrics,
    random_valid_frames,
    rate,
    row_string,
    rows_array,
    shown_messages,
)
from ledcomm.codec import decode, encode, random_message, symbols_to_codes
from ledcomm.errors import DecodeError


def undetected_variant(symbols: list[int]) -> list[int]:
    """Two data rows moved in opposite directions: passes the check (a different message if not reserved)."""
    for d in range(1, 6):
        out = list(symbols)
        out[0] = (out[0] + d) % 6
        out[1] = (out[1] - d) % 6
        try:
            decode(out)
            return out
        except DecodeError:
            continue
    raise AssertionError("no undetected variant")


def make_record(rng, kind: str, found: bool = True, in_view: bool = True) -> dict:
    """A sample record whose decoder read is correct / detected_wrong / undetected_wrong / blank."""
    shown = list(encode(random_message(rng)).symbols)
    if kind == "correct":
        read = shown
    elif kind == "detected_wrong":
        read = list(shown)
        read[3] = (read[3] + 1) % 6
    elif kind == "undetected_wrong":
        read = undetected_variant(shown)
    else:
        read = [6] * 8
    rows = row_string(read)
    return {"shown": row_string(shown), "truth": row_string(shown), "height_px": 20.0, "in_view": in_view,
            "conditions": {"occlusion": 0.0, "reflection": 0.0}, "pred": {"d": rows},
            "det": {"found": found and in_view}, "e2e": {"d": rows} if found and in_view else {}}


class TestRowStrings:
    @given(st.lists(st.integers(0, 6), min_size=8, max_size=8))
    def test_round_trip(self, rows):
        assert parse_rows(row_string(rows)) == rows
        assert rows_array([row_string(rows)]).tolist() == [rows]

    def test_empty(self):
        assert rows_array([]).shape == (0, 8)

    def test_shown_messages(self, rng):
        m = random_message(rng)
        recs = [{"shown": row_string(encode(m).symbols)}, {"shown": "66666666"}]
        assert shown_messages(recs) == [m, None]


class TestRates:
    def test_rate_and_complement(self):
        r = rate(3, 10)
        assert r["value"] == 0.3 and r["n"] == 10 and r["k"] == 3
        assert r["ci95"][0] < 0.3 < r["ci95"][1]
        c = complement(r)
        assert c["value"] == pytest.approx(0.7) and c["k"] == 7
        assert c["ci95"] == pytest.approx([1 - r["ci95"][1], 1 - r["ci95"][0]])

    def test_empty_rate(self):
        r = rate(0, 0)
        assert np.isnan(r["value"]) and r["ci95"] == [0.0, 1.0]

    def test_random_valid_frames_decode(self, rng):
        frames = random_valid_frames(rng, 200)
        assert frames.shape == (200, 8)
        assert (symbols_to_codes(frames)[1] == 0).all()


class TestFrameOutcomes:
    def test_counts(self, rng):
        kinds = ["correct"] * 5 + ["detected_wrong"] * 3 + ["undetected_wrong"] * 2
        recs = [make_record(rng, k) for k in kinds]
        recs += [make_record(rng, "correct", found=False)] * 4 + [make_record(rng, "blank", in_view=False)]
        e2e = frame_outcomes(recs, "d", end_to_end=True)
        assert (e2e.in_view, e2e.detected, e2e.correct, e2e.detected_wrong, e2e.undetected_wrong) == (14, 10, 5, 3, 2)
        true_box = frame_outcomes(recs, "d", end_to_end=False)
        assert (true_box.detected, true_box.correct) == (14, 9)
        assert e2e.confusion.sum() == 10 * 8
        assert e2e.confusion.trace() == 10 * 8 - 3 - 2 * 2

    def test_no_sample(self):
        o = frame_outcomes([], "d", end_to_end=True)
        assert o.in_view == o.detected == o.correct == 0


class TestPointMetrics:
    def test_figures(self, rng):
        kinds = ["correct"] * 6 + ["detected_wrong"] * 2 + ["undetected_wrong"] * 2
        recs = [make_record(rng, k) for k in kinds]
        m = point_metrics(recs, ["d"], end_to_end=True, rng=rng)
        d = m["decoders"]["d"]
        assert d["message_error_rate"]["value"] == pytest.approx(0.4)
        assert d["undetected_error_rate"]["value"] == pytest.approx(0.2)
        assert d["row_error_rate"]["value"] == pytest.approx((2 + 4) / 80)
        lo, hi = d["message_error_rate"]["ci95"]
        assert lo < 0.4 < hi
        assert m["end_to_end"]["detection_recall"]["value"] == 1.0
        assert m["end_to_end"]["decoders"]["d"]["message_success"]["value"] == pytest.approx(0.6)
        assert m["samples"] == 10 and m["tower_height_px"] == 20.0

    def test_without_detector(self, rng):
        m = point_metrics([make_record(rng, "correct")], ["d"], end_to_end=False, rng=rng)
        assert "end_to_end" not in m
        assert m["decoders"]["d"]["message_error_rate"]["value"] == 0.0
