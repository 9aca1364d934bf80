"""Tests for swarm/episode.py: lockstep runner, metrics, determinism, faults."""

import numpy as np
import pytest

from ledcomm.errors import ConfigError
from swarm.config import EpisodeConfig, WorldConfig
from swarm.episode import Episode, run_episode
from swarm.report import METRIC_KEYS
from swarm.sensing import GeometricPerception

SMALL = EpisodeConfig(world=WorldConfig(robots=3, rats=2), duration_s=25.0)


class TestRun:
    def test_metrics_keys_and_types(self):
        m = run_episode(SMALL).metrics
        assert set(METRIC_KEYS) <= set(m)
        assert m["robots"] == 3 and m["rats"] == 2 and m["mode"] == "oracle"
        assert set(m["decisions"]) == {"egoistic", "empathetic"}
        assert m["messages_shown"] > 0 and m["messages_read"] > 0 and m["messages_misread"] == 0
        assert m["real_time_factor"] > 1.0 and m["sim_time_s"] <= 25.0

    def test_stalls_count_the_stalled_events(self):
        crawling = WorldConfig(robots=3, rats=2, robot_speed_mps=0.01)  # 3 cm in STALL_S: never 5 cm of progress
        r = run_episode(EpisodeConfig(world=crawling, duration_s=20.0))
        stalled = [e for e in r.events if e["event"] == "stalled"]
        assert r.metrics["stalls"] == len(stalled) > 0
        assert run_episode(SMALL).metrics["stalls"] < r.metrics["stalls"]

    def test_goal_or_censored(self):
        m = run_episode(SMALL).metrics
        if m["goal_reached"]:
            assert m["time_to_goal_s"] <= 25.0 and m["rats_neutralised"] == 2
        else:
            assert m["time_to_goal_s"] is None and m["sim_time_s"] == pytest.approx(25.0)

    def test_an_episode_stopped_at_the_goal_ends_at_the_goal(self):
        m = run_episode(EpisodeConfig(seed=1)).metrics
        assert m["goal_reached"] and m["sim_time_s"] == m["time_to_goal_s"]  # no physics after it

    def test_depletions_count_batteries_run_empty_during_the_episode(self):
        from swarm.config import BatteryConfig, Placement

        place = Placement(robots=((1.0, 1.0, 0.0), (2.0, 2.0, 0.0), (1.0, 2.0, 0.0)), battery=(0.0, 0.0003, 1.0),
                          rats=((2.5, 0.5),))
        r = run_episode(EpisodeConfig(world=WorldConfig(robots=3, rats=1, placement=place,
                                                        battery=BatteryConfig(runtime_s=60.0)), duration_s=2.0))
        empty = [e["robot"] for e in r.events if e["event"] == "battery_empty"]
        assert empty == [1] and r.metrics["battery_depletions"] == 1  # robot 0 started empty: not a depletion
        assert r.trajectories.shown[-1][:2] == [None, None] and r.trajectories.shown[-1][2] is not None  # no power

    def test_censored_when_no_time(self):
        m = run_episode(EpisodeConfig(world=WorldConfig(robots=2, rats=3), duration_s=1.0)).metrics
        assert not m["goal_reached"] and m["time_to_goal_s"] is None

    def test_warehouse_reaches_goal(self):
        m = run_episode(EpisodeConfig(seed=1)).metrics
        assert m["goal_reached"] and m["rats_neutralised"] == 4 and m["decisions"]["empathetic"] > 0

    def test_events_are_time_ordered_and_logged(self):
        r = run_episode(SMALL)
        times = [e["t"] for e in r.events]
        assert times == sorted(times)
        names = {e["event"] for e in r.events}
        assert {"signal", "behaviour", "rat_spotted"} <= names
        decisions = [e for e in r.events if e["event"] == "decision"]
        assert all("r_a" in e and "r_b" in e for e in decisions)


class TestDeterminism:
    @pytest.mark.parametrize("mode", ["oracle", "channel"])
    def test_same_seed_same_metrics_and_log(self, mode):
        cfg = EpisodeConfig(world=WorldConfig(robots=3, rats=2), duration_s=20.0, mode=mode, seed=7)
        a, b = run_episode(cfg), run_episode(cfg)
        strip = ("wall_time_s", "real_time_factor", "time_share")
        assert {k: v for k, v in a.metrics.items() if k not in strip} == {
            k: v for k, v in b.metrics.items() if k not in strip
        }
        assert a.events == b.events

    def test_other_seed_differs(self):
        a = run_episode(EpisodeConfig(world=WorldConfig(robots=3, rats=2), duration_s=10.0, seed=1))
        b = run_episode(EpisodeConfig(world=WorldConfig(robots=3, rats=2), duration_s=10.0, seed=2))
        assert a.events != b.events


class _FlakyPerception(GeometricPerception):
    """Real oracle perception whose robot 0 camera fails every third frame."""

    def __init__(self, *args):
        super().__init__(*args)
        self.calls = 0

    def perceive(self, shown, neutralised, rng):
        percepts, stats = super().perceive(shown, neutralised, rng)
        self.calls += 1
        if self.calls % 3 == 0:
            percepts[0] = RuntimeError("camera cable loose")
        return percepts, stats


class _BrokenBatch(GeometricPerception):
    """Real oracle perception whose whole batch fails every other frame."""

    def __init__(self, *args):
        super().__init__(*args)
        self.calls = 0

    def perceive(self, shown, neutralised, rng):
        self.calls += 1
        if self.calls % 2 == 0:
            raise MemoryError("detector out of memory")
        return super().perceive(shown, neutralised, rng)


class TestFaults:
    def test_whole_batch_failure_is_logged_and_the_swarm_goes_on(self):
        ep = Episode(SMALL)
        ep.perception = _BrokenBatch(ep.world, "oracle", 0.2)
        r = ep.run()
        errors = [e for e in r.events if e["event"] == "perception_error"]
        assert errors and "robot" not in errors[0] and "out of memory" in errors[0]["error"]
        assert r.metrics["sim_time_s"] > 5.0


    def test_a_catch_reaches_its_robot_in_a_frame_whose_perception_fails(self):
        ep = Episode(SMALL)
        ep.perception = _BrokenBatch(ep.world, "oracle", 0.2)
        ep.perception.calls = 1  # the next batch fails
        ep.neutralised_by = {0}  # robot 0 held a rat that the world neutralised
        ep.frame()
        assert [e["event"] for e in ep.events if e["event"] in ("perception_error", "catch")] == [
            "perception_error", "catch"]
        assert [e.get("robot") for e in ep.events if e["event"] == "catch"] == [0]

    def test_perception_failure_is_logged_and_the_swarm_goes_on(self):
        ep = Episode(SMALL)
        ep.perception = _FlakyPerception(ep.world, "oracle", 0.2)
        r = ep.run()
        errors = [e for e in r.events if e["event"] == "perception_error"]
        assert errors and errors[0]["robot"] == 0 and "camera cable loose" in errors[0]["error"]
        assert r.metrics["faults"] == len(errors) and r.metrics["sim_time_s"] > 5.0

    def test_a_bad_device_reading_is_a_fault_the_robot_rides_out(self):
        ep = Episode(SMALL)
        ep.runtimes[0].hw.battery.level = lambda: float("nan")  # a broken battery gauge on robot 0
        r = ep.run()
        faults = [e for e in r.events if e["event"] == "sensor_fault"]
        assert faults and {e["robot"] for e in faults} == {0} and faults[0]["sensor"] == "battery"
        assert r.metrics["faults"] == len(faults) and r.metrics["sim_time_s"] > 5.0

    def test_undecodable_frames_are_counted_not_fatal(self):
        cfg = EpisodeConfig(world=WorldConfig(robots=3, rats=2, width_m=4.0, height_m=4.0), mode="channel",
                            duration_s=20.0, seed=3)
        m = run_episode(cfg).metrics
        assert m["messages_undecoded"] > 0 and m["faults"] == 0

    def test_dead_robot_goes_dark_and_the_rest_continue(self):
        cfg = EpisodeConfig(world=WorldConfig(robots=3, rats=2), duration_s=10.0, stop_at_goal=False)
        ep = Episode(cfg)
        ep.world.battery[0] = 0.0004
        r = ep.run()
        assert r.metrics["battery_depletions"] == 1
        assert [e["robot"] for e in r.events if e["event"] == "battery_empty"] == [0]
        assert r.trajectories.behaviours[-1][0] == "dead" and r.trajectories.shown[-1][0] is None
        moved = np.abs(r.trajectories.robots[-1][1:, :2] - r.trajectories.robots[0][1:, :2]).sum()
        assert moved > 0.5

    def test_bad_channel_file_fails_before_start(self, tmp_path):
        bad = tmp_path / "channel.json"
        bad.write_text("{}")
        with pytest.raises(ConfigError, match="channel model: 'format' must be"):
            Episode(EpisodeConfig(mode="channel", channel_path=str(bad)))
