"""Tests for swarm/views.py and channel mode's use of it: one camera view a frame on the turret schedule."""

import math

import numpy as np
import pytest

from ledcomm.channel import default_model
from ledcomm.message import Message, SignalType
from swarm.config import Placement, WorldConfig
from swarm.sensing import GeometricPerception
from swarm.views import MEMORY_S, TURRET_DEG, ViewSchedule
from swarm.world import World2D

MSG = Message(SignalType.PATROLLING, (0.0,) * 8 + (1.0,))


def test_patrol_sweeps_the_turret_and_a_chase_looks_ahead():
    s = ViewSchedule(2)
    frames = [s.turrets(["patrol", "chase"]) for _ in range(5)]
    assert [math.degrees(f[0]) for f in frames] == pytest.approx([*TURRET_DEG, TURRET_DEG[0]])
    assert all(f[1] == 0.0 for f in frames)


def test_memory_keeps_other_directions_for_a_while_and_a_look_ahead_clears_it():
    s = ViewSchedule(1)
    assert s.remember(0, -1.0, 0.0, ["a"]) == ("a",)
    assert s.remember(0, 1.0, 0.5, ["b"]) == ("a", "b")  # by turret direction
    assert s.remember(0, 1.0, 0.5 + MEMORY_S, ["c"]) == ("c",)  # "a" expired, "b" replaced
    assert s.remember(0, 0.0, 2.0, ["d"]) == ("d",)


def world(robots):
    cfg = WorldConfig(robots=len(robots), rats=0, chargers=0, grain_stacks=0,
                      placement=Placement(robots=robots, rats=(), grain=(), battery=(1.0,) * len(robots)))
    return World2D(cfg, np.random.default_rng(0))


def test_channel_mode_sees_through_the_turret_views():
    """A robot 90° to the left is seen when the turret turns there, then remembered for MEMORY_S."""
    w = world(((1.0, 1.0, 0.0), (1.0, 2.0, 0.0)))  # robot 1 straight to robot 0's left
    behaviour = ["patrol", "patrol"]
    p = GeometricPerception(w, "channel", 0.2, default_model(), behaviours=lambda: behaviour)
    rng = np.random.default_rng(0)
    seen = []
    for _ in range(4):  # the turret at -90, -30, +30, +90 degrees
        percepts, stats = p.perceive([MSG, MSG], set(), rng)
        seen.append(([o.track_id for o in percepts[0].of_kind("robot")], [r[0] for r in stats.reads]))
        w.time_s += 0.25
    assert seen[0] == ([], [])  # looking right: nothing
    assert 1 in seen[3][0] and 0 in seen[3][1]  # looking left: robot 1, and its tower read
    bearing = percepts[0].of_kind("robot")[0].bearing_rad
    assert bearing == pytest.approx(math.pi / 2, abs=0.1)  # in the robot's frame, not the camera's
    behaviour[0] = "chase"  # looks ahead: forgets the side view, sees nothing there
    percepts, stats = p.perceive([MSG, MSG], set(), rng)
    assert percepts[0].of_kind("robot") == [] and 0 not in [r[0] for r in stats.reads]
