"""Tests of detectors/types.py: what `Detection` and `Observation` accept and refuse."""

import math

import numpy as np
import pytest

from detectors.types import Detection, Observation
from ledcomm.errors import StateError
from ledcomm.frame import LedFrame


class TestDetection:
    def test_numpy_values_are_taken_as_python_ones(self):
        d = Detection(np.int64(4), np.array([1, 2, 3, 4]), np.float32(0.5))
        assert d == Detection(4, (1.0, 2.0, 3.0, 4.0), 0.5) and type(d.cls) is int and d.name == "led_tower"

    @pytest.mark.parametrize("box", [(0, 0, math.inf, 10), (-math.inf, 0, 5, 10), (0, math.nan, 5, 10),
                                     (5, 0, 5, 10), (0, 0, 5), None, "abcd"])
    def test_boxes_must_be_finite_and_ordered(self, box):
        with pytest.raises(StateError, match=r"detection box must be \(x1, y1, x2, y2\), finite, with x1 < x2"):
            Detection(4, box, 0.5)

    @pytest.mark.parametrize("cls", [4.7, 4.0, "led_tower", True, -1, 5])
    def test_the_class_must_be_an_index(self, cls):
        with pytest.raises(StateError, match=rf"detection class {cls!r}: must be an integer class index in 0..4 "
                                             r"\(robot, rat, grain, charger, led_tower\)"):
            Detection(cls, (0, 0, 5, 10), 0.5)

    @pytest.mark.parametrize("confidence", [math.nan, 1.5, "0.5"])
    def test_the_confidence_must_be_a_number_in_0_1(self, confidence):
        with pytest.raises(StateError, match="detection confidence .* out of"):
            Detection(4, (0, 0, 5, 10), confidence)


class TestObservation:
    def test_valid(self):
        ob = Observation("robot", 0.1, 1.0, np.float32(0.5), frame=LedFrame((0,) * 8), box=np.array([1, 2, 3, 4.0]))
        assert ob.confidence == 0.5
        ob = Observation("rat", np.float64(0.2), 1)  # numbers of any kind are kept as plain floats
        assert (type(ob.bearing_rad), type(ob.distance_m), ob.distance_m) == (float, float, 1.0)

    @pytest.mark.parametrize(("kwargs", "message"), [
        ({"distance_m": math.inf}, "distance_m inf: must be a finite number > 0"),
        ({"distance_m": "1.0"}, "distance_m '1.0': must be a finite number > 0"),  # stored as a str, it broke tick
        ({"distance_m": 10**400}, "distance_m 1000.*: must be a finite number > 0"),
        ({"bearing_rad": True}, r"bearing_rad True: must be a number in \[-pi, pi\]"),
        ({"confidence": "0.5"}, "confidence '0.5': must be a number in"),
        ({"confidence": math.nan}, "confidence nan: must be a number in"),
        ({"box": (1, 2)}, r"box must be \(x1, y1, x2, y2\), finite, with x1 < x2, y1 < y2, got \(1, 2\)"),
        ({"box": (1, 2, 3, math.inf)}, "box must be .* got .1, 2, 3, inf."),
        ({"box": (3, 2, 1, 4)}, "box must be"),
        ({"frame": (0,) * 8}, "frame must be an LedFrame or None, got tuple"),
        ({"message": "hello"}, "message must be a Message or None, got str"),
    ])
    def test_bad_fields_are_named(self, kwargs, message):
        fields = {"kind": "robot", "bearing_rad": 0.0, "distance_m": 1.0, **kwargs}
        with pytest.raises(StateError, match=message):
            Observation(**fields)
