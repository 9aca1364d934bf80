"""Tests for swarm/sensing.py: visibility, oracle reads, channel reads, grain colour."""

import math

import numpy as np
import pytest

from ledcomm.channel import default_model
from ledcomm.codec import decode
from ledcomm.errors import ConfigError
from ledcomm.message import Message, SignalType
from swarm.config import Anomaly, Placement, WorldConfig
from swarm.sensing import COLOUR_RANGE_M, GeometricPerception, grain_reading, visible_table
from swarm.world import World2D

MSG = Message(SignalType.PATROLLING, (0.0,) * 8 + (1.0,))


def world(robots, rats=(), grain=(), **kw):
    cfg = WorldConfig(robots=len(robots), rats=len(rats), chargers=0,
                      placement=Placement(robots=robots, rats=rats, grain=grain, battery=(1.0,) * len(robots)), **kw)
    return World2D(cfg, np.random.default_rng(0))


class TestVisibility:
    def test_in_front_is_seen_with_bearing_and_distance(self):
        w = world(((1.0, 1.0, 0.0), (2.0, 1.5, 0.0)))
        (kind, j, bearing, dist, occ), = visible_table(w, 240.0, 3.5)[0]
        assert (kind, j) == ("robot", 1) and occ == 0.0
        assert bearing == pytest.approx(math.atan2(0.5, 1.0)) and dist == pytest.approx(math.hypot(1.0, 0.5))

    def test_behind_is_not_seen(self):
        w = world(((1.0, 1.0, 0.0), (0.3, 1.0, 0.0)))
        assert visible_table(w, 240.0, 3.5)[0] == []
        assert visible_table(w, 360.0, 3.5)[0][0][:2] == ("robot", 1)

    def test_heading_turns_the_camera(self):
        w = world(((1.0, 1.0, 0.0), (0.3, 1.0, 0.0), (2.0, 1.0, 0.0)))
        assert [j for _, j, *_ in visible_table(w, 60.0, 3.5)[0]] == [2]
        behind = visible_table(w, 60.0, 3.5, heading=w.robot_yaw + math.pi)[0]
        assert [(j, round(b, 6)) for _, j, b, *_ in behind] == [(1, 0.0)]

    def test_out_of_range(self):
        w = world(((0.2, 0.2, math.pi / 4), (2.8, 2.8, 0.0)))
        assert visible_table(w, 240.0, 3.0)[0] == []

    def test_grain_occludes(self):
        w = world(((0.5, 1.0, 0.0), (2.5, 1.0, 0.0)), grain=((1.5, 1.0, 0.2),))
        seen = visible_table(w, 240.0, 3.5)[0]
        assert [s[0] for s in seen] == ["grain"]
        assert seen[0][3] == pytest.approx(0.8)  # grain distance is to its surface

    def test_kinds_lists_only_those_but_all_still_hide(self):
        w = world(((0.5, 1.0, 0.0), (1.5, 1.0, 0.0), (2.5, 1.0, 0.0)), rats=((1.0, 0.5),),
                  grain=((1.5, 2.2, 0.2), (2.8, 1.0, 0.1)))
        everything = visible_table(w, 240.0, 3.5)[0]
        assert sorted(s[:2] for s in everything) == [("grain", 0), ("rat", 0), ("robot", 1)]  # robot 1 hides the rest
        grain_only = visible_table(w, 240.0, 3.5, kinds=("grain",))[0]
        assert grain_only == [s for s in everything if s[0] == "grain"]
        assert [s[:2] for s in visible_table(w, 240.0, 3.5, kinds=("robot", "rat"))[0]] == [("robot", 1), ("rat", 0)]

    def test_heading_of_the_wrong_length_is_refused(self):
        w = world(((1.0, 1.0, 0.0), (2.0, 1.0, 0.0)))
        with pytest.raises(ConfigError, match=r"heading: shape \(3,\), expected \(2,\)"):
            visible_table(w, 60.0, 3.5, heading=np.zeros(3))

    def test_dead_robot_sees_nothing(self):
        w = world(((1.0, 1.0, 0.0), (2.0, 1.0, 0.0)))
        w.alive[0] = False
        assert visible_table(w, 240.0, 3.5)[0] == []


class TestOracle:
    def test_reads_every_tower_right(self):
        w = world(((1.0, 1.0, 0.0), (2.0, 1.0, math.pi)))
        percepts, stats = GeometricPerception(w, "oracle", 0.2).perceive([MSG, MSG], set(), np.random.default_rng(0))
        (obs,) = percepts[0].observations
        assert obs.message == MSG and obs.track_id == 1 and decode(obs.frame) == MSG
        assert len(stats.reads) == 2 and all(read == shown for _, shown, read, _ in stats.reads)

    def test_dark_tower_has_no_message(self):
        w = world(((1.0, 1.0, 0.0), (2.0, 1.0, math.pi)))
        percepts, _ = GeometricPerception(w, "oracle", 0.2).perceive([MSG, None], set(), np.random.default_rng(0))
        (obs,) = percepts[0].observations
        assert obs.message is None and obs.decode_error == "tower dark"

    def test_neutralised_flag(self):
        w = world(((1.0, 1.0, 0.0),))
        percepts, _ = GeometricPerception(w, "oracle", 0.2).perceive([MSG], {0}, np.random.default_rng(0))
        assert percepts[0].neutralised


class TestChannel:
    def test_far_towers_are_misread_sometimes(self):
        w = world(((0.4, 0.4, math.pi / 4), (2.2, 2.2, -3 * math.pi / 4)))
        p = GeometricPerception(w, "channel", 0.2, default_model())
        rng = np.random.default_rng(3)
        outcomes = {"ok": 0, "undecoded": 0, "missed": 0, "wrong": 0}
        for _ in range(300):
            _, stats = p.perceive([MSG, MSG], set(), rng)
            for _, shown, read, err in stats.reads:
                key = "missed" if err == "tower not detected" else "undecoded" if read is None else (
                    "ok" if read == shown else "wrong")
                outcomes[key] += 1
        assert sum(outcomes.values()) == 600  # both see each other every frame
        assert outcomes["ok"] > 300 and outcomes["undecoded"] > 20 and outcomes["missed"] > 10

    @pytest.mark.parametrize(("ahead", "channel_sees"), [(0.2, False), (0.4, True)])
    def test_a_rat_below_the_picture_is_not_seen(self, ahead, channel_sees):
        """Channel mode's cameras have the rendered camera's blind zone; the oracle sees every rat."""
        w = world(((1.0, 1.0, 0.0),), rats=((1.0 + ahead, 1.0),))
        assert w.config.rat_near_m == pytest.approx(0.27)
        rng = np.random.default_rng(0)
        kinds = {mode: [o.kind for o in GeometricPerception(w, mode, 0.2, default_model()).perceive(
            [MSG], set(), rng)[0][0].observations] for mode in ("channel", "oracle")}
        assert kinds["oracle"] == ["rat"] and kinds["channel"] == (["rat"] if channel_sees else [])

    def test_seeded(self):
        w = world(((0.2, 0.2, math.pi / 4), (2.6, 2.6, 0.0)))
        p = GeometricPerception(w, "channel", 0.2, default_model())
        a = [p.perceive([MSG, MSG], set(), np.random.default_rng(8))[1].reads for _ in range(2)]
        assert a[0] == a[1]


class TestGrain:
    @pytest.mark.parametrize(
        ("kind", "far", "near"),
        [("certain", 1.0, 1.0), ("subtle", 0.5, 1.0), ("false_alarm", 0.5, 0.0)],
    )
    def test_readings(self, kind, far, near):
        w = world(((0.5, 0.5, 0.0),), grain=((1.5, 1.5, 0.2),), anomalies=(Anomaly(0.0, 0, kind),))
        w.step(0.05, np.zeros((1, 2)), np.random.default_rng(0))
        assert grain_reading(w, 0, 0.0, 0.8, 0.2).anomaly == far
        assert grain_reading(w, 0, 0.0, 0.1, 0.2).anomaly == near
        assert grain_reading(w, 0, 0.0, COLOUR_RANGE_M + 0.1, 0.2).anomaly == 0.0

    def test_no_anomaly_reads_zero(self):
        w = world(((0.5, 0.5, 0.0),), grain=((1.5, 1.5, 0.2),))
        assert grain_reading(w, 0, 0.0, 0.1, 0.2).anomaly == 0.0
