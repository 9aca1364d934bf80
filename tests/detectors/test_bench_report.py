"""Tests of detectors/bench_report.py: breaking points, JSON sanitising, the summary."""

import math

import numpy as np
import pytest

from detectors.bench_report import breaking_points, finite


class TestBreakingPoints:
    def test_both_sides_linear(self):
        bp = breaking_points([0.0, 1.0, 2.0, 3.0, 4.0], [0.2, 0.8, 1.0, 0.6, 0.0], nominal=2.0, log=False)
        assert bp["below"] == pytest.approx(0.5)  # 0.8 → 0.2 crosses 0.5 halfway
        assert bp["above"] == pytest.approx(3 + 0.1 / 0.6)
        assert bp["at_nominal"] == 1.0

    def test_log_interpolation(self):
        bp = breaking_points([1.0, 4.0], [1.0, 0.0], nominal=1.0, log=True)
        assert bp["above"] == pytest.approx(2.0)  # halfway in log space
        assert bp["below"] is None

    def test_holds_over_range(self):
        bp = breaking_points([0.1, 1.0, 10.0], [0.9, 0.95, 0.7], nominal=1.0, log=True)
        assert bp["below"] is None and bp["above"] is None

    def test_fails_at_nominal(self):
        bp = breaking_points([1.0, 2.0], [0.1, 0.0], nominal=1.0, log=False)
        assert bp["below"] == bp["above"] == 1.0

    def test_unsorted_and_nan(self):
        bp = breaking_points([3.0, 1.0, 2.0], [0.0, 1.0, float("nan")], nominal=1.0, log=False)
        assert bp["above"] == pytest.approx(2.0)

    def test_empty(self):
        assert breaking_points([], [], nominal=1.0, log=False)["at_nominal"] is None


class TestFinite:
    def test_replaces_nan_and_inf(self):
        out = finite({"a": [1.0, math.nan, {"b": math.inf}], "c": np.float64(2.5), "d": "x"})
        assert out == {"a": [1.0, None, {"b": None}], "c": 2.5, "d": "x"}
