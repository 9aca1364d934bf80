"""Tests for firmware/runtime.py: one robot's loop on simulated devices."""

import math

import numpy as np
import pytest

from agent.agent import Agent, AgentConfig
from detectors.types import Observation
from firmware.behaviours import Behaviour
from firmware.config import RuntimeConfig
from firmware.percept import GrainReading, Percept
from firmware.runtime import OFF_FRAME, Runtime, bearing_to
from ledcomm.codec import decode
from ledcomm.errors import ConfigError, StateError
from ledcomm.message import Message, SignalType
from swarm.backends import sim_hardware
from swarm.config import Placement, WorldConfig
from swarm.world import World2D


def robot(battery=1.0, policy="empathetic", robots=((1.0, 1.5, 0.0), (2.5, 2.5, 0.0)), **runtime):
    placement = Placement(robots=robots, battery=(battery,) * len(robots))
    world = World2D(WorldConfig(robots=len(robots), rats=0, placement=placement), np.random.default_rng(0))
    commands = np.zeros((len(robots), 2))
    hw = sim_hardware(world, 0, commands)
    rt = Runtime(0, hw, world.map, 0, RuntimeConfig(**runtime), policy,
                 Agent(AgentConfig(empathy=policy == "empathetic")))
    return rt, world, hw, commands


def caller(signal=SignalType.CALL_FOR_HELP, bearing=0.3, distance=1.0):
    msg = Message(signal, (0.0, 0.0, 0.5, 1.0, 0.0, 0.5, 0.0, 1.0, 0.0))
    return Observation("robot", bearing, distance, message=msg)


class TestTick:
    def test_shows_its_state_on_the_tower(self):
        rt, _, hw, commands = robot()
        rec = rt.tick(Percept())
        assert rec.behaviour == Behaviour.PATROL
        assert decode(hw.tower.frame) == rec.shown and rec.shown.signal == SignalType.PATROLLING
        assert np.abs(commands[0]).max() > 0  # it drives to its first waypoint

    def test_chases_a_rat_in_its_zone(self):
        rt, _, hw, _ = robot()
        rec = rt.tick(Percept((Observation("rat", 0.1, 0.3),)))
        assert rec.behaviour == Behaviour.CHASE
        assert decode(hw.tower.frame).signal == SignalType.CHASING
        assert [e["event"] for e in rec.events][:2] == ["rat_spotted", "behaviour"]

    def test_hands_over_a_rat_in_another_zone(self):
        rt, _, hw, _ = robot()  # at (1.0, 1.5) in zone 0; a rat 1 m ahead is at x = 2.0, zone 1
        owner = Observation("robot", 0.5, 1.5, message=Message(SignalType.PATROLLING, (0.0,) * 9))
        rec = rt.tick(Percept((Observation("rat", 0.0, 1.0), owner)))
        assert rec.behaviour == Behaviour.HANDOVER
        assert decode(hw.tower.frame) == Message(SignalType.RAT_SPOTTED_YOUR_AREA, arg=1)

    def test_chases_itself_when_the_owner_is_not_in_view(self):
        rt, *_ = robot()
        assert rt.tick(Percept((Observation("rat", 0.0, 1.0),))).behaviour == Behaviour.CHASE

    def test_egoistic_chases_any_rat(self):
        rt, *_ = robot(policy="egoistic")
        assert rt.tick(Percept((Observation("rat", 0.0, 1.0),))).behaviour == Behaviour.CHASE

    def test_none_percept_reuses_last(self):
        rt, *_ = robot()
        rt.tick(Percept((Observation("rat", 0.1, 0.3),)))
        assert rt.tick(None).behaviour == Behaviour.CHASE

    def test_dead_battery_goes_dark(self):
        rt, _, hw, commands = robot(battery=0.0)
        rec = rt.tick(Percept())
        assert rec.behaviour == Behaviour.DEAD and rec.shown is None
        assert hw.tower.frame == OFF_FRAME and rec.events == [{"event": "battery_depleted"}]
        assert not commands.any()
        assert rt.tick(Percept()).events == []  # logged once

    def test_low_battery_asks_then_recharges_when_granted(self):
        rt, _, hw, _ = robot(battery=0.2)
        rt.tick(Percept())
        assert decode(hw.tower.frame).signal == SignalType.LOW_BATTERY
        grant = Observation("robot", 0.2, 0.8, message=Message(SignalType.RECHARGE_GRANTED, arg=0))
        rec = rt.tick(Percept((grant,)))
        assert rec.behaviour == Behaviour.RECHARGE
        assert "recharge_granted" in [e["event"] for e in rec.events]

    def test_critical_battery_recharges_at_once(self):
        rt, *_ = robot(battery=0.05)
        assert rt.tick(Percept()).behaviour == Behaviour.RECHARGE

    def test_certain_grain_anomaly_is_reported(self):
        rt, *_ = robot()
        rec = rt.tick(Percept((Observation("grain", 0.0, 0.3),), (GrainReading(0.0, 0.3, 1.0),)))
        assert [e["how"] for e in rec.events if e["event"] == "grain_report"] == ["certain"]
        assert rec.behaviour == Behaviour.PATROL


class TestDecisions:
    def test_empathetic_helps_a_caller(self):
        rt, *_ = robot()
        rec = rt.tick(Percept((caller(),)))
        assert rec.decision is not None and rec.decision.mode == "empathetic"
        assert rec.decision.r_signals[0] > rec.decision.r_own
        assert rec.behaviour == Behaviour.HELP

    def test_egoistic_weighs_nothing(self):
        rt, *_ = robot(policy="egoistic")
        rec = rt.tick(Percept((caller(),)))
        assert rec.decision.mode == "egoistic" and rec.decision.r_signals == (None,)
        assert rec.behaviour == Behaviour.PATROL

    def test_decision_event_has_rewards(self):
        rt, *_ = robot()
        ev = next(e for e in rt.tick(Percept((caller(),))).events if e["event"] == "decision")
        assert set(ev) >= {"mode", "r_a", "r_b", "signals"} and isinstance(ev["r_a"], float)

    def test_grants_recharge_to_a_weak_neighbour(self):
        rt, _, hw, _ = robot()
        weak = Observation("robot", 0.0, 1.0, message=Message(SignalType.LOW_BATTERY, (0,) * 3 + (1.0,) + (0,) * 5))
        rec = rt.tick(Percept((weak,)))
        assert decode(hw.tower.frame) == Message(SignalType.RECHARGE_GRANTED, arg=1)
        assert 1 in rt.extra_zones and rec.decision.mode == "empathetic"


class TestErrors:
    def test_unknown_policy(self):
        rt, world, hw, _ = robot()
        with pytest.raises(ConfigError, match="policy 'lazy' unknown"):
            Runtime(0, hw, world.map, 0, RuntimeConfig(), "lazy", None)

    def test_unknown_zone(self):
        rt, world, hw, _ = robot()
        with pytest.raises(ConfigError, match="no zone with id 9"):
            Runtime(0, hw, world.map, 9, RuntimeConfig(), "egoistic", None)

    def test_step_needs_a_camera(self):
        rt, *_ = robot()
        with pytest.raises(ConfigError, match="no camera"):
            rt.step(lambda img: Percept())

    def test_bad_grain_reading(self):
        with pytest.raises(StateError, match="anomaly 2.0 out of"):
            GrainReading(0.0, 1.0, 2.0)


class TestHelpers:
    def test_bearing_to(self):
        assert bearing_to((0.0, 0.0, math.pi / 2), (0.0, 1.0)) == pytest.approx(0.0)
        assert bearing_to((0.0, 0.0, 0.0), (0.0, 1.0)) == pytest.approx(math.pi / 2)
