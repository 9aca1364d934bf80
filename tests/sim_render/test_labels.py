"""Tests for sim_render.labels: `TowerLabel` and `ObjectLabel` refuse malformed fields with a named `StateError`."""

import math

import numpy as np
import pytest

from ledcomm.errors import StateError
from ledcomm.frame import LedFrame
from sim_render.labels import TOWER_CONDITIONS, ObjectLabel, TowerLabel


def _fields(**changes) -> dict:
    fields = {
        "box": (0.0, 0.0, 1.0, 1.0),
        "rows": (0, 1, 2, 3, 4, 5, -1, 0),
        "row_visibility": (1.0,) * 8,
        "frame": LedFrame((0,) * 8),
        "message": None,
        "height_px": 10.0,
        "reflected": False,
        "robot_index": 0,
        "conditions": dict.fromkeys(TOWER_CONDITIONS, 0.0),
    }
    return fields | changes


class TestTowerLabel:
    def test_valid(self) -> None:
        label = TowerLabel(**_fields(rows=np.array([0, 1, 2, 3, 4, 5, -1, 0]), robot_index=np.int64(3)))
        assert label.rows == (0, 1, 2, 3, 4, 5, -1, 0) and all(type(r) is int for r in label.rows)
        assert type(label.robot_index) is int and label.robot_index == 3

    @pytest.mark.parametrize(
        ("changes", "message"),
        [
            ({"rows": (2.7,) * 8}, r"TowerLabel\.rows must be 8 labels in -1\.\.5 \(integers\), got \(2\.7,"),
            ({"rows": "01234501"}, r"TowerLabel\.rows must be 8 labels in -1\.\.5 \(integers\), got '01234501'"),
            ({"rows": None}, r"TowerLabel\.rows must be 8 labels in -1\.\.5 \(integers\), got None"),
            ({"rows": (True,) * 8}, r"TowerLabel\.rows must be 8 labels"),
            ({"rows": (0,) * 7}, r"TowerLabel\.rows must be 8 labels"),
            ({"row_visibility": None}, r"TowerLabel\.row_visibility must be 8 shares in \[0, 1\], got None"),
            ({"row_visibility": ("1",) * 8}, r"TowerLabel\.row_visibility must be 8 shares in \[0, 1\]"),
            ({"row_visibility": (math.nan,) * 8}, r"TowerLabel\.row_visibility must be 8 shares in \[0, 1\]"),
            ({"height_px": "5"}, r"TowerLabel\.height_px must be a finite number >= 0, got '5'"),
            ({"height_px": math.inf}, r"TowerLabel\.height_px must be a finite number >= 0, got inf"),
            ({"reflected": "no"}, r"TowerLabel\.reflected must be True or False, got 'no'"),
            ({"robot_index": 1.9}, r"TowerLabel\.robot_index must be an integer >= 0, got 1\.9"),
            ({"robot_index": -1}, r"TowerLabel\.robot_index must be an integer >= 0, got -1"),
            ({"conditions": None}, r"TowerLabel\.conditions must be a dict, got NoneType"),
            ({"box": None}, r"TowerLabel\.box must be 4 finite numbers \(x0, y0, x1, y1\), got None"),
            ({"box": ("0", "0", "1", "1")}, r"TowerLabel\.box must be 4 finite numbers"),
            ({"box": (0.0, 0.0, math.nan, 1.0)}, r"TowerLabel\.box must be 4 finite numbers"),
        ],
    )
    def test_invalid(self, changes: dict, message: str) -> None:
        with pytest.raises(StateError, match=message):
            TowerLabel(**_fields(**changes))


class TestObjectLabel:
    def test_box_of_strings_is_refused(self) -> None:
        with pytest.raises(StateError, match=r"ObjectLabel\.box must be 4 finite numbers"):
            ObjectLabel(0, "0011")
