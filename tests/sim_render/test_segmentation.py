"""Tests for sim_render.segmentation: packed (body, link) boxes against a brute-force count."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_render.segmentation import MAX_BODIES, label_boxes


def _brute(seg: np.ndarray) -> dict:
    out = {}
    for value in np.unique(seg[seg >= 0]):
        ys, xs = np.nonzero(seg == value)
        key = (int(value) & 0xFFFFFF, (int(value) >> 24) - 1)
        out[key] = ((xs.min(), ys.min(), xs.max() + 1, ys.max() + 1), len(ys))
    return out


class TestLabelBoxes:
    @settings(max_examples=40, deadline=None)
    @given(st.integers(0, 2**32 - 1))
    def test_matches_brute_force(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        body = rng.integers(0, MAX_BODIES, (12, 17))
        link = rng.integers(-1, 12, (12, 17))
        seg = (body | ((link + 1) << 24)).astype(np.int32)
        seg[rng.random((12, 17)) < 0.3] = -1
        boxes, sizes = label_boxes(seg)
        expected = _brute(seg)
        assert set(boxes) == set(expected)
        for key, (box, count) in expected.items():
            assert boxes[key] == tuple(int(v) for v in box) and sizes[key] == count

    def test_empty(self) -> None:
        assert label_boxes(np.full((4, 5), -1, np.int32)) == ({}, {})
