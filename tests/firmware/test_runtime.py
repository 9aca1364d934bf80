"""Tests for firmware/runtime.py: one robot's loop on simulated devices."""

import dataclasses
import math

import numpy as np
import pytest

from agent.agent import Agent, AgentConfig
from detectors.types import Observation
from firmware.behaviours import Behaviour
from firmware.config import RuntimeConfig
from firmware.percept import GrainReading, Percept
from firmware.runtime import FAULT_EVENTS, OFF_FRAME, STALL_S, Runtime, bearing_to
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


class Sensors:
    """Battery, clock and odometry that read whatever a test sets (a faulty real robot)."""

    def __init__(self, battery=0.8, t=0.0, at=(1.0, 1.5, 0.0)) -> None:
        self.battery, self.t, self.at = battery, t, at

    def level(self):
        return self.battery

    def charging(self) -> bool:
        return False

    def now(self):
        return self.t

    def pose(self):
        return self.at


def faulty(camera=None, **readings):
    """A robot whose battery, clock and odometry are `Sensors(**readings)`."""
    _, world, hw, commands = robot()
    sensors = Sensors(**readings)
    hw = dataclasses.replace(hw, battery=sensors, clock=sensors, odometry=sensors, camera=camera)
    rt = Runtime(0, hw, world.map, 0, RuntimeConfig(), "empathetic", Agent(AgentConfig()))
    return rt, sensors, commands


def faults(record) -> list[dict]:
    return [e for e in record.events if e["event"] in FAULT_EVENTS]


class Broken:
    """A device whose every call raises, as a serial motor board or an LED strip that stopped answering."""

    def __init__(self, error: Exception) -> None:
        self.error = error

    def __getattr__(self, name):
        def call(*args):
            raise self.error

        return call


class Camera:
    def capture(self):
        return np.zeros((8, 8, 3), np.uint8)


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

    def test_none_percept_sees_nothing_and_a_chase_ends_when_the_rat_stays_unseen(self):
        rt, sensors, _ = faulty()
        rt.tick(Percept((Observation("rat", 0.1, 0.3),), neutralised=False))
        target = rt.task.target
        sensors.t, sensors.at = 0.25, (1.1, 1.5, 0.0)  # it moved: an old percept placed around it would be a ghost
        rec = rt.tick(None)
        assert rec.behaviour == Behaviour.CHASE and rt.task.target == target  # the rat where it was last seen
        assert rt.last_percept == Percept()
        events = []
        for k in range(2, 14):  # perception keeps failing past lost_target_s
            sensors.t = 0.25 * k
            events += [e["event"] for e in rt.tick(None).events]
        assert "target_lost" in events and rt.task.behaviour == Behaviour.SEARCH

    def test_a_search_at_its_place_turns_on_the_spot_and_is_no_stall(self):
        rt, sensors, _ = faulty()
        rt.tick(Percept((Observation("rat", 0.0, 0.25),)))  # 0.25 m ahead: the search place is within reach
        records, k = [], 1
        while rt.task.behaviour != Behaviour.SEARCH:
            sensors.t, k = 0.25 * k, k + 1
            rt.tick(Percept())
        searching_since = sensors.t
        while sensors.t - searching_since < STALL_S + 2.0:  # it stands where it is: no progress, on purpose
            sensors.t, k = 0.25 * k, k + 1
            records.append(rt.tick(Percept()))
        assert all(r.behaviour == Behaviour.SEARCH for r in records)
        assert all(r.wheels[0] < 0 < r.wheels[1] and r.wheels[0] == -r.wheels[1] for r in records)
        assert "stalled" not in [e["event"] for r in records for e in r.events]

    def test_a_search_far_from_its_place_drives_there(self):
        rt, sensors, _ = faulty()
        rt.tick(Percept((Observation("rat", 0.0, 1.0),)))
        k = 1
        while rt.task.behaviour != Behaviour.SEARCH:
            sensors.t, k = 0.25 * k, k + 1
            rec = rt.tick(Percept())
        left, right = rec.wheels
        assert left > 0 and right > 0  # the rat was lost 1 m ahead: it drives on towards that place

    def test_a_failed_tick_does_not_replay_a_catch(self):
        rt, sensors, _ = faulty()
        rt.tick(Percept(neutralised=True))
        sensors.t = 0.25
        assert "catch" not in [e["event"] for e in rt.tick(None).events]

    def test_dead_battery_goes_dark(self):
        rt, _, hw, commands = robot(battery=0.0)
        assert rt.tick(Percept()).behaviour != Behaviour.DEAD  # one zero reading may be a sag
        assert not commands.any()  # no level known yet: it waits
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

    def test_on_a_wall_charger_it_stands_still(self):
        rt, world, _, commands = robot(battery=0.05, robots=((1.5, 0.2, 0.0), (2.5, 2.5, 0.0)))  # on (1.5, 0.2)
        for _ in range(4):
            rec = rt.tick(Percept())
            world.time_s += 0.25
            assert rec.behaviour == Behaviour.RECHARGE and rec.wheels == (0.0, 0.0) and not commands[0].any()

    @pytest.mark.parametrize("taken, turn", [(False, "right"), (True, "left")])
    def test_a_taken_charger_sends_it_to_the_free_one(self, taken, turn):
        """At (1.5, 1.0) facing +x: the charger at (1.5, 0.2) is nearest (on its right), (1.5, 2.8) on its left."""
        rt, *_ = robot(battery=0.05, robots=((1.5, 1.0, 0.0), (2.5, 2.5, 0.0)))
        on_it = Observation("robot", -math.pi / 2, 0.8, message=Message(SignalType.PATROLLING, (0.0,) * 9))
        left, right = rt.tick(Percept((on_it,) if taken else ())).wheels
        assert (right > left) == (turn == "left") and left != right

    @pytest.mark.parametrize("taken", [False, True])
    def test_with_every_charger_taken_it_waits_its_turn_off_the_charger(self, taken):
        placement = Placement(robots=((1.5, 0.66, math.pi / 2), (2.5, 2.5, 0.0)), battery=(0.05, 1.0))
        world = World2D(WorldConfig(robots=2, rats=0, chargers=1, placement=placement), np.random.default_rng(0))
        rt = Runtime(0, sim_hardware(world, 0, np.zeros((2, 2))), world.map, 0, RuntimeConfig(), "empathetic",
                     Agent(AgentConfig()))
        on_it = Observation("robot", math.pi, 0.46, message=Message(SignalType.PATROLLING, (0.0,) * 9))  # behind it
        wheels = rt.tick(Percept((on_it,) if taken else ())).wheels
        assert (wheels == (0.0, 0.0)) == taken  # 0.45 m off a taken charger it stands; a free one it drives to

    def test_a_rat_whose_owner_was_seen_chasing_it_is_left_to_the_owner_a_while(self):
        rt, sensors, _ = faulty()  # at (1.0, 1.5) in zone 0, facing +x
        rat = Observation("rat", 0.0, 1.0)  # at (2.0, 1.5): zone 1
        owner = Observation("robot", 0.1, 1.3, message=Message(SignalType.CHASING, (0.0,) * 9))
        assert rt.tick(Percept((rat, owner))).behaviour == Behaviour.PATROL  # its owner has it
        behaviours = []
        for k in range(1, 30):  # the owner out of view now (it looked away): the rat alone
            sensors.t = 0.25 * k
            behaviours.append(rt.tick(Percept((rat,))).behaviour)
        assert set(behaviours[:19]) == {Behaviour.PATROL}  # within handover_timeout_s (5 s) of the last sighting
        assert Behaviour.CHASE in behaviours[19:]  # nobody seen on it for longer: it chases itself

    def test_a_rat_left_to_its_owner_does_not_hide_one_in_its_own_zone(self):
        rt, sensors, _ = faulty()  # at (1.0, 1.5) in zone 0 (x < 1.5), facing +x
        theirs, mine = Observation("rat", 0.0, 0.8), Observation("rat", math.pi / 2, 1.0)  # (1.8, 1.5), (1.0, 2.5)
        owner = Observation("robot", 0.1, 1.1, message=Message(SignalType.CHASING, (0.0,) * 9))
        assert rt.tick(Percept((theirs, owner))).behaviour == Behaviour.PATROL
        sensors.t = 0.25
        rec = rt.tick(Percept((theirs, mine)))
        assert rec.behaviour == Behaviour.CHASE and rt.task.target == pytest.approx((1.0, 2.5))

    def test_a_robot_beside_a_charger_but_not_on_it_leaves_it_free(self):
        placement = Placement(robots=((1.5, 0.9, -math.pi / 2), (2.5, 2.5, 0.0)), battery=(0.05, 1.0))
        world = World2D(WorldConfig(robots=2, rats=0, chargers=1, placement=placement), np.random.default_rng(0))
        rt = Runtime(0, sim_hardware(world, 0, np.zeros((2, 2))), world.map, 0, RuntimeConfig(), "empathetic",
                     Agent(AgentConfig()))
        beside = Observation("robot", 0.25, 0.72, message=Message(SignalType.PATROLLING, (0.0,) * 9))  # ~0.18 m off
        assert rt.tick(Percept((beside,))).wheels != (0.0, 0.0) and rt.queue_since is None

    def test_after_wait_s_in_the_queue_it_goes_to_the_charger_anyway(self):
        placement = Placement(robots=((1.5, 0.66, math.pi / 2), (2.5, 2.5, 0.0)), battery=(0.05, 1.0))
        world = World2D(WorldConfig(robots=2, rats=0, chargers=1, placement=placement), np.random.default_rng(0))
        rt = Runtime(0, sim_hardware(world, 0, np.zeros((2, 2))), world.map, 0, RuntimeConfig(), "empathetic",
                     Agent(AgentConfig()))
        on_it = Observation("robot", math.pi, 0.46, message=Message(SignalType.PATROLLING, (0.0,) * 9))
        waited = []
        while world.time_s < rt.config.wait_s + 0.5:  # its robot never leaves: dead, perhaps
            waited.append(rt.tick(Percept((on_it,))).wheels == (0.0, 0.0))
            world.time_s += 0.25
        assert all(waited[:-2]) and rt.tick(Percept((on_it,))).wheels != (0.0, 0.0)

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


    def test_two_robots_asking_each_other_to_swap_zones_swap_once(self):
        rt, world, hw, _ = robot()
        rt.request = (SignalType.ZONE_EXCHANGE_REQUEST, 0.0)  # it asks too
        asking = caller(SignalType.ZONE_EXCHANGE_REQUEST, bearing=0.0, distance=1.0)  # at (2, 1.5): zone 1
        rec = rt.tick(Percept((asking,)))
        assert rec.decision is not None and rec.decision.mode == "empathetic"
        assert [e["event"] for e in rec.events if e["event"].startswith("zone")] == ["zone_exchange_accept",
                                                                                   "zone_change"]
        assert rt.zone_id == 1 and rt.request is None  # its own request is answered by the same swap
        accept = Message(SignalType.ZONE_EXCHANGE_ACCEPT, arg=0)
        assert decode(hw.tower.frame) == accept
        world.time_s += 2 * rt.config.announce_s  # on its way to zone 1: its state again
        assert rt.tick(Percept()).behaviour == Behaviour.EXCHANGE_ZONES and decode(hw.tower.frame) != accept
        world.robot_pos[0] = (1.6, 0.3)  # in zone 1, but 1.3 m from where the asker stood: it goes on
        world.time_s += 0.25
        assert rt.tick(Percept()).behaviour == Behaviour.EXCHANGE_ZONES and decode(hw.tower.frame) != accept
        world.robot_pos[0] = (2.2, 1.5)  # arrived, next to the asker: the accept once more
        world.time_s += 0.25
        assert rt.tick(Percept()).behaviour == Behaviour.PATROL and decode(hw.tower.frame) == accept

    @pytest.mark.parametrize("bearing, distance, zone, taken", [
        (0.0, 1.2, 1, True),  # shown in zone 1, the zone it names, next to zone 0
        (0.0, 2.5, 2, False),  # zone 2 is not next to zone 0
        (0.896, 1.92, 1, False),  # names zone 1 but stands in zone 4: another swap's accept
    ])
    def test_an_accept_is_taken_only_from_a_neighbour_zone(self, bearing, distance, zone, taken):
        six = tuple((0.6 + 1.333 * (k % 3), 1.0 + 2.0 * (k // 3), 0.0) for k in range(6))  # 3 x 2 zones, 4 m
        rt, *_ = robot(robots=six)
        rt.request = (SignalType.ZONE_EXCHANGE_REQUEST, 0.0)
        accept = Observation("robot", bearing, distance, message=Message(SignalType.ZONE_EXCHANGE_ACCEPT, arg=zone))
        rt.tick(Percept((accept,)))
        assert (rt.zone_id == zone) == taken and (rt.request is None) == taken

    def test_a_robot_asking_for_itself_weighs_no_other_request(self):
        rt, *_ = robot()
        rt.request = (SignalType.ZONE_EXCHANGE_REQUEST, 0.0)
        rec = rt.tick(Percept((caller(),)))  # a call for help
        assert rec.decision is None and rec.behaviour == Behaviour.PATROL and rt.request is not None


class TestDeviceFailures:
    def test_a_sensor_that_raises_is_a_fault_and_the_last_good_reading_stands_in(self):
        rt, sensors, commands = faulty(battery=0.8)
        good = rt.tick(Percept())
        rt.hw = dataclasses.replace(rt.hw, battery=Broken(OSError("i2c timeout")))
        rec = rt.tick(Percept())
        assert faults(rec) == [{"event": "sensor_fault", "sensor": "battery", "value": "<raised OSError: i2c timeout>"}]
        assert rec.state == good.state and not rt.dead and commands.any()

    def test_a_drive_that_raises_is_a_fault_and_the_robot_goes_on(self):
        rt, sensors, _ = faulty()
        working = rt.hw.drive
        rt.hw = dataclasses.replace(rt.hw, drive=Broken(OSError("serial timeout")))
        recs = []
        for k in range(4):
            sensors.t = 0.25 * k
            recs.append(rt.tick(Percept()))
        assert faults(recs[0]) == [{"event": "drive_fault", "error": "OSError: serial timeout"}]
        assert [faults(r) for r in recs[1:]] == [[], [], []]  # one fault for the run, not one a tick
        rt.hw = dataclasses.replace(rt.hw, drive=working)
        sensors.t = 1.0
        rec = rt.tick(Percept())
        assert [e for e in rec.events if e["event"] == "drive_back"] == [{"event": "drive_back", "failed_calls": 4}]
        rt.hw = dataclasses.replace(rt.hw, drive=Broken(OSError("serial timeout")))
        sensors.t = 1.25
        assert [e["event"] for e in faults(rt.tick(Percept()))] == ["drive_fault"]  # a new run is logged again

    def test_a_sensor_that_stays_broken_is_one_fault_until_it_reads_again(self):
        rt, sensors, _ = faulty(battery=0.8)
        rt.tick(Percept())
        sensors.battery = math.nan
        events = []
        for k in range(1, 11):
            sensors.t = 0.25 * k
            events += rt.tick(Percept()).events
        assert [e for e in events if e["event"] in FAULT_EVENTS] == [
            {"event": "sensor_fault", "sensor": "battery", "value": "nan"}]
        sensors.battery, sensors.t = 0.7, 3.0
        rec = rt.tick(Percept())
        assert [e for e in rec.events if e["event"] == "sensor_back"] == [
            {"event": "sensor_back", "sensor": "battery", "bad_readings": 10}]
        assert rt.failing == {}

    def test_a_tower_that_raises_keeps_what_it_showed_and_tries_again(self):
        rt, _, _ = faulty()
        working = rt.hw.tower
        rt.hw = dataclasses.replace(rt.hw, tower=Broken(RuntimeError("strip not answering")))
        rec = rt.tick(Percept())
        assert faults(rec) == [{"event": "tower_fault", "error": "RuntimeError: strip not answering"}]
        assert rec.shown is None and rt.shown is None
        rt.hw = dataclasses.replace(rt.hw, tower=working)
        rec = rt.tick(Percept())
        assert rec.shown is not None and not faults(rec)

    def test_a_dead_robot_whose_stop_failed_tries_it_again(self):
        """The battery empties while the motor board does not answer: the robot must not drive on, dead."""
        rt, sensors, commands = faulty(battery=0.8)
        rt.tick(Percept((Observation("rat", 0.1, 0.5),)))  # chasing: the wheels turn
        working = rt.hw.drive
        rt.hw = dataclasses.replace(rt.hw, drive=Broken(OSError("serial timeout")))
        sensors.battery = 0.0
        for k in range(1, 4):
            sensors.t = 0.25 * k
            rt.tick(Percept())
        assert rt.dead and commands[0].any()  # the stop has not gone through
        rt.hw = dataclasses.replace(rt.hw, drive=working)
        sensors.t = 1.0
        rec = rt.tick(Percept())
        assert not commands[0].any() and {"event": "drive_back", "failed_calls": 3} in rec.events
        assert rt.failing == {}

    def test_wheel_speeds_that_are_not_finite_stop_the_wheels_and_are_one_fault(self):
        rt, sensors, commands = faulty()
        working = rt._drive
        rt._drive = lambda *args: (math.nan, 0.1)  # a controller bug: the last guard must hold
        events = []
        for k in range(6):
            sensors.t = 0.25 * k
            rec = rt.tick(Percept())
            assert rec.wheels == (0.0, 0.0) and not commands[0].any()
            events += faults(rec)
        assert events == [{"event": "drive_fault", "wheels": "(nan, 0.1)"}]  # was one a tick
        rt._drive = working
        sensors.t = 2.0
        assert {"event": "wheels_back", "bad_ticks": 6} in rt.tick(Percept()).events

    def test_a_bumper_that_raises_is_a_fault(self):
        rt, sensors, _ = faulty()
        rt.hw = dataclasses.replace(rt.hw, contact=Broken(OSError("gpio")))
        events = []
        for k in range(12):  # standing still long enough that the dead-end check reads the bumper
            rt.task.behaviour = Behaviour.PATROL
            sensors.t = 0.25 * k
            events += faults(rt.tick(Percept()))
        assert {"event": "sensor_fault", "sensor": "contact", "value": "<raised OSError: gpio>"} in events

    def test_a_bumper_reading_that_is_no_bool_is_a_fault_not_a_touch(self):
        class Garbled:
            def touching(self):
                return "no"  # truthy: it was taken for a touch

        rt, sensors, _ = faulty()
        rt.hw = dataclasses.replace(rt.hw, contact=Garbled())
        events = []
        for k in range(12):
            rt.task.behaviour = Behaviour.PATROL
            sensors.t = 0.25 * k
            events += rt.tick(Percept()).events
        assert [e for e in events if e["event"] in FAULT_EVENTS] == [
            {"event": "sensor_fault", "sensor": "contact", "value": "'no'"}]
        assert not any(e["event"] == "stalled" and e.get("bumped") for e in events)


class TestSensorFaults:
    @pytest.mark.parametrize("bad", [(math.nan, 1.5, 0.0), (math.inf, 1.5, 0.0), (1.0, 1.5, math.nan), (1.0, 1.5),
                                     None, ("1", 1.5, 0.0), np.zeros(3)])
    def test_bad_pose_reuses_the_last_good_one(self, bad):
        rt, sensors, commands = faulty()
        good = rt.tick(Percept())
        sensors.at = bad
        rec = rt.tick(Percept())
        assert faults(rec) == [{"event": "sensor_fault", "sensor": "odometry", "value": repr(bad)}]
        assert rec.wheels == good.wheels and np.isfinite(commands).all() and commands.any()

    def test_bad_pose_with_no_good_one_stops_the_wheels(self):
        rt, _, commands = faulty(at=(math.inf, 1.5, 0.0))
        rec = rt.tick(Percept((Observation("rat", 0.1, 0.3),)))
        assert rec.wheels == (0.0, 0.0) and not commands.any() and rec.state is None
        assert faults(rec) == [{"event": "sensor_fault", "sensor": "odometry", "value": "(inf, 1.5, 0.0)"}]
        assert rt.tick(None).wheels == (0.0, 0.0)  # every tick until odometry recovers

    @pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1.5, -0.1, None, "0.5", True])
    def test_bad_battery_reuses_the_last_good_level(self, bad):
        rt, sensors, _ = faulty(battery=0.8)
        good = rt.tick(Percept())
        sensors.battery, sensors.t = bad, 0.25
        rec = rt.tick(Percept())
        assert faults(rec) == [{"event": "sensor_fault", "sensor": "battery", "value": repr(bad)}]
        assert rec.state == good.state and rec.behaviour == Behaviour.PATROL and not rt.dead

    def test_a_gauge_lost_for_long_sends_the_robot_to_charge_until_it_reads_again(self):
        rt, sensors, _ = faulty(battery=0.8, t=0.0)
        rt.tick(Percept())
        sensors.battery = math.nan  # the gauge stops answering: the last level (0.8) stands in for a while
        events = []
        for k in range(1, 90):  # 0.25 s ticks, 22 s
            sensors.t = 0.25 * k
            rec = rt.tick(Percept())
            events += rec.events
            if sensors.t < rt.config.gauge_lost_s:
                assert rec.behaviour == Behaviour.PATROL and not rt.gauge_lost
        lost = [e for e in events if e["event"] == "gauge_lost"]
        assert lost == [{"event": "gauge_lost", "last_level": 0.8, "since_s": rt.config.gauge_lost_s}]
        assert rec.behaviour == Behaviour.RECHARGE and not rt.dead
        sensors.battery, sensors.t = 0.0, sensors.t + 0.25  # one zero is no reading (a sag): still lost
        rec = rt.tick(Percept())
        assert rt.gauge_lost and not [e for e in rec.events if e["event"] == "gauge_back"]
        sensors.battery, sensors.t = 0.8, sensors.t + 0.25  # it reads again: the robot believes it
        rec = rt.tick(Percept())
        assert [e for e in rec.events if e["event"] == "gauge_back"] == [{"event": "gauge_back", "level": 0.8}]
        assert not rt.gauge_lost

    def test_bad_battery_with_no_good_level_stops_the_wheels(self):
        rt, _, commands = faulty(battery=math.nan)
        rec = rt.tick(Percept())
        assert rec.wheels == (0.0, 0.0) and not commands.any()
        assert [e["sensor"] for e in faults(rec)] == ["battery"]

    @pytest.mark.parametrize("bad", [math.nan, math.inf, 4.0, None, "5"])
    def test_bad_or_backward_clock_reuses_the_last_good_time(self, bad):
        rt, sensors, _ = faulty(t=5.0)
        rt.tick(Percept())
        sensors.t = bad
        rec = rt.tick(Percept())
        assert rec.t == 5.0 and faults(rec) == [{"event": "sensor_fault", "sensor": "clock", "value": repr(bad)}]

    @pytest.mark.parametrize("glitch, back", [
        (1e6, 5.25),  # a spike, then the clock as it was
        (15.1, 5.25),  # a jump past clock_jump_s, then as it was
        (4.0, 5.25),  # a step back, then as it was (the runtime's time must not leap ahead)
        (-100.0, -99.75),  # a reset: the clock runs on from its new zero
        (1e300, 5.25),
    ])
    def test_a_clock_glitch_counts_as_no_time_and_time_goes_on(self, glitch, back):
        rt, sensors, _ = faulty(t=5.0)
        rt.tick(Percept())
        sensors.t = glitch
        rec = rt.tick(Percept())
        assert rec.t == 5.0 and faults(rec) == [{"event": "sensor_fault", "sensor": "clock", "value": repr(glitch)}]
        sensors.t = back
        rec = rt.tick(Percept())
        assert faults(rec) == [] and rec.t == pytest.approx(5.25)
        rt.escape_until = rec.t + 1.0  # timers set from the runtime's time expire as they should
        sensors.t += 1.5
        t = rt.tick(Percept()).t
        assert t == pytest.approx(6.75) and t > rt.escape_until

    def test_clock_readings_are_the_runtime_time_while_it_does_not_glitch(self):
        rt, sensors, _ = faulty(t=0.0)
        for t in (0.0, 0.25, 0.5, 7.0, 7.25):  # 6.5 s is a slow tick, not a glitch (clock_jump_s 10)
            sensors.t = t
            rec = rt.tick(Percept())
            assert rec.t == t and faults(rec) == []

    def test_good_readings_raise_no_fault(self):
        rt, sensors, _ = faulty(t=np.float64(1.0), battery=np.float32(0.5), at=(np.float64(1.0), 1.5, 0))
        assert faults(rt.tick(Percept())) == []

    def test_one_empty_reading_is_not_death(self):
        rt, sensors, _ = faulty(battery=0.6)
        good = rt.tick(Percept())
        sensors.battery = 0.0
        rec = rt.tick(Percept())
        assert not rt.dead and rec.state == good.state  # the last level is kept
        sensors.battery = 0.6
        rt.tick(Percept())
        sensors.battery = 0.0
        rt.tick(Percept())
        assert not rt.dead  # the two zeros were not in a row
        rec = rt.tick(Percept())
        assert rt.dead and rec.events == [{"event": "battery_depleted"}]

    def test_never_drives_on_a_non_finite_speed(self):
        rt, _, commands = faulty()
        rat = Observation("rat", 0.1, 1.0)
        object.__setattr__(rat, "distance_m", math.inf)  # a percept that slipped past validation
        rec = rt.tick(Percept((rat,)))
        assert rec.wheels == (0.0, 0.0) and not commands.any()
        assert [e["event"] for e in faults(rec)] == ["drive_fault"]

    def test_non_finite_grain_distance_is_refused(self):
        with pytest.raises(StateError, match="distance_m inf must be finite"):
            GrainReading(0.0, math.inf, 0.5)


class TestStep:
    def test_ticks_on_a_percept(self):
        rt, *_ = faulty(camera=Camera())
        rec = rt.step(lambda img: Percept((Observation("rat", 0.1, 0.3),)))
        assert rec.behaviour == Behaviour.CHASE and faults(rec) == []

    def test_perception_that_throws_ticks_on_seeing_nothing(self):
        rt, *_ = faulty(camera=Camera())
        rt.step(lambda img: Percept((Observation("rat", 0.1, 0.3),)))

        def broken(img):
            raise RuntimeError("camera unplugged")

        rec = rt.step(broken)
        assert rec.events[0] == {"event": "perception_error", "error": "RuntimeError: camera unplugged"}
        assert rec.behaviour == Behaviour.CHASE and rt.last_percept == Percept()  # the chase holds a while

    def test_capture_that_throws_is_a_perception_error(self):
        class Unplugged:
            def capture(self):
                raise OSError("no camera")

        rt, *_ = faulty(camera=Unplugged())
        rec = rt.step(lambda img: Percept())
        assert faults(rec) == [{"event": "perception_error", "error": "OSError: no camera"}]
        assert rec.behaviour == Behaviour.PATROL

    def test_perceive_returning_no_percept_is_a_perception_error(self):
        rt, *_ = faulty(camera=Camera())
        rec = rt.step(lambda img: [1, 2])
        error = "TypeError: perceive returned list, not a Percept"
        assert faults(rec) == [{"event": "perception_error", "error": error}]

    def test_a_camera_that_stays_broken_is_one_fault_until_it_sees_again(self):
        class Unplugged:
            def capture(self):
                raise OSError("no camera")

        rt, sensors, _ = faulty(camera=Unplugged())
        events = []
        for k in range(10):
            sensors.t = 0.25 * k
            events += rt.step(lambda img: Percept()).events
        assert [e for e in events if e["event"] in FAULT_EVENTS] == [
            {"event": "perception_error", "error": "OSError: no camera"}]  # was one a tick
        rt.hw = dataclasses.replace(rt.hw, camera=Camera())
        sensors.t = 3.0
        assert {"event": "perception_back", "failed_frames": 10} in rt.step(lambda img: Percept()).events


class TestUnknownZones:
    @pytest.mark.parametrize("signal", [SignalType.ZONE_EXCHANGE_ACCEPT, SignalType.RECHARGE_GRANTED,
                                        SignalType.RAT_SPOTTED_YOUR_AREA, SignalType.GRAIN_CHECK_CONFIRM])
    def test_a_zone_the_map_lacks_is_logged_and_ignored(self, signal):
        rt, *_ = robot()  # two zones: 0 and 1
        rt.request = (SignalType.ZONE_EXCHANGE_REQUEST, 0.0)
        misread = Observation("robot", 0.0, 1.0, message=Message(signal, arg=7))
        rec = rt.tick(Percept((misread,)))
        assert {"event": "unknown_zone", "signal": signal.cli_name, "zone": 7} in rec.events
        assert rt.zone_id == 0 and rt.request is not None and rec.behaviour == Behaviour.PATROL


class TestErrors:
    def test_unknown_policy(self):
        rt, world, hw, _ = robot()
        with pytest.raises(ConfigError, match="policy 'lazy' unknown"):
            Runtime(0, hw, world.map, 0, RuntimeConfig(), "lazy", None)

    @pytest.mark.parametrize(("change", "message"), [
        ({"zone_id": True}, "zone_id must be an integer, got True"),
        ({"zone_id": 1.0}, "zone_id must be an integer, got 1.0"),
        ({"config": {}}, "config must be a RuntimeConfig .RuntimeConfig.from_dict for a mapping., got dict"),
        ({"hardware": None}, "hardware must be a Hardware of devices, got NoneType"),
    ])
    def test_arguments_of_the_wrong_kind_are_named(self, change, message):
        rt, world, hw, _ = robot()
        args = {"hardware": hw, "zone_id": 0, "config": RuntimeConfig(), **change}
        with pytest.raises(ConfigError, match=message):
            Runtime(0, args["hardware"], world.map, args["zone_id"], args["config"], "egoistic", None)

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
        with pytest.raises(StateError, match="bearing_rad '0.1' out of"):
            GrainReading("0.1", 1.0, 0.0)

    @pytest.mark.parametrize(("kwargs", "message"), [
        ({"observations": None}, "percept observations must be a tuple of Observation, got NoneType"),
        ({"observations": (1, 2)}, "percept observations must hold Observations, got a int"),
        ({"grain": ("g",)}, "percept grain must hold GrainReadings, got a str"),
        ({"neutralised": "no"}, "percept neutralised must be True or False, got 'no'"),  # was a catch every tick
    ])
    def test_a_malformed_percept_is_named(self, kwargs, message):
        with pytest.raises(StateError, match=message):
            Percept(**kwargs)
        assert Percept(observations=[caller()]).observations == (caller(),)  # a list is taken as its tuple

    def test_tick_takes_a_percept(self):
        rt, *_ = robot()
        with pytest.raises(TypeError, match="tick takes a Percept or None, got dict"):
            rt.tick({})


class TestHelpers:
    def test_bearing_to(self):
        assert bearing_to((0.0, 0.0, math.pi / 2), (0.0, 1.0)) == pytest.approx(0.0)
        assert bearing_to((0.0, 0.0, 0.0), (0.0, 1.0)) == pytest.approx(math.pi / 2)
