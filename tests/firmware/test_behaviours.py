"""Tests for firmware/behaviours.py: waypoints, encircling, wheel speeds with collision avoidance."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.behaviours import Behaviour, encircle_point, patrol_waypoints, wheel_speeds, wrap
from firmware.config import ArenaMap, RuntimeConfig, grid_zones

ARENA = ArenaMap(3.0, 3.0, grid_zones(3.0, 3.0, 2), ((1.5, 0.2),))
CFG = RuntimeConfig()
NONE = np.zeros((0, 3))


class TestWaypoints:
    def test_loop_inside_zone(self):
        pts = patrol_waypoints(ARENA.zone(0), ARENA, 0.3)
        assert pts == [(0.3, 0.3), (1.2, 0.3), (1.2, 2.7), (0.3, 2.7)]

    def test_narrow_zone_collapses(self):
        from firmware.config import Zone

        pts = patrol_waypoints(Zone(0, 0.0, 0.0, 0.4, 3.0), ARENA, 0.3)
        assert {p[0] for p in pts} == {0.2}


class TestEncircle:
    def test_opposite_partner(self):
        p = encircle_point((1.0, 1.0), (0.8, 1.0), (1.0, 2.0), 0.1)
        assert p == pytest.approx((1.1, 1.0))

    def test_alone_stays_on_own_side(self):
        p = encircle_point((1.0, 1.0), None, (1.0, 2.0), 0.1)
        assert p == pytest.approx((1.0, 1.1))


class TestWheelSpeeds:
    def test_drives_straight_to_goal_ahead(self):
        left, right = wheel_speeds((1.0, 1.5, 0.0), (2.0, 1.5), NONE, ARENA, CFG)
        assert left == pytest.approx(right) and left > 0.2

    def test_turns_towards_goal_on_the_left(self):
        left, right = wheel_speeds((1.0, 1.5, 0.0), (1.0, 2.5), NONE, ARENA, CFG)
        assert right > left

    def test_stops_at_goal(self):
        assert wheel_speeds((1.0, 1.5, 0.0), (1.01, 1.5), NONE, ARENA, CFG) == (0.0, 0.0)

    def test_steers_away_from_obstacle_in_the_way(self):
        obstacle = np.array([[1.3, 1.5, 0.15]])
        left, right = wheel_speeds((1.0, 1.5, 0.0), (2.5, 1.5), obstacle, ARENA, CFG)
        assert abs(left - right) > 0.01  # it turns instead of ramming

    def test_wall_pushes_back(self):
        left, right = wheel_speeds((0.09, 1.5, math.pi), None, NONE, ARENA, CFG)
        assert (left, right) != (0.0, 0.0)

    @settings(max_examples=80, deadline=None)
    @given(x=st.floats(0.1, 2.9), y=st.floats(0.1, 2.9), yaw=st.floats(-3.1, 3.1),
           gx=st.floats(0.1, 2.9), gy=st.floats(0.1, 2.9))
    def test_never_exceeds_top_speed(self, x, y, yaw, gx, gy):
        left, right = wheel_speeds((x, y, yaw), (gx, gy), np.array([[1.5, 1.5, 0.2]]), ARENA, CFG)
        assert abs(left) <= CFG.max_speed_mps + 1e-9 and abs(right) <= CFG.max_speed_mps + 1e-9


class TestMisc:
    def test_wrap(self):
        assert wrap(3 * math.pi) == pytest.approx(-math.pi)
        assert wrap(0.5) == pytest.approx(0.5)

    def test_behaviour_names(self):
        assert Behaviour("encircle") is Behaviour.ENCIRCLE and len(Behaviour) == 11
