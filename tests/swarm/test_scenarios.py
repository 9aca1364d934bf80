"""Tests for swarm/scenarios.py: each scripted scenario produces its story's events, in order."""

from dataclasses import replace

import pytest

from ledcomm.errors import ConfigError
from swarm.episode import run_episode
from swarm.scenarios import SCENARIOS, Expect, check_events, grain_denied, scenario


class TestCheckEvents:
    EVENTS = [{"t": 0, "event": "a", "robot": 0}, {"t": 1, "event": "b", "robot": 1, "x": 2}, {"t": 2, "event": "c"}]

    def test_ordered_subsequence(self):
        assert check_events(self.EVENTS, [Expect("a"), Expect("c")]) == (True, "")
        assert check_events(self.EVENTS, [Expect("b", 1, (("x", lambda v: v > 1),))])[0]

    def test_reports_what_is_missing(self):
        ok, msg = check_events(self.EVENTS, [Expect("c"), Expect("a", 0)])
        assert not ok and msg.startswith("expected 'a by robot 0' after [c (t=2)]")

    def test_field_mismatch(self):
        assert not check_events(self.EVENTS, [Expect("b", 1, (("x", 3),))])[0]


class TestRegistry:
    def test_seven_named(self):
        assert SCENARIOS == ("solitary_pursuit", "pursuit_handover", "collaboration", "grain_color_change",
                             "grain_color_uncertainty", "weak_battery", "zone_exchange")

    def test_unknown(self):
        with pytest.raises(ConfigError, match="unknown scenario 'picnic'; allowed: solitary_pursuit"):
            scenario("picnic")
        with pytest.raises(ConfigError, match=r"unknown scenario \['x'\]"):  # unhashable: a TypeError before
            scenario(["x"])

    def test_configs_are_named_and_oracle(self):
        for name in SCENARIOS:
            sc = scenario(name)
            assert sc.config.name == name and sc.config.mode == "oracle" and sc.config.policy == "empathetic"
            assert sc.story and sc.expected


@pytest.mark.parametrize("name", SCENARIOS)
def test_oracle_sequence(name):
    sc = scenario(name)
    result = run_episode(sc.config)
    ok, message = check_events(result.events, sc.expected)
    assert ok, message
    assert result.metrics["faults"] == 0


def test_keep_chase_chases_on_beside_the_zones_robot():
    """`runtime.keep_chase`: in the collaboration layout the first chaser announces the rat in robot 2's
    zone and chases on instead of leaving it to robot 2 (the default), and the rat is caught sooner."""
    sc = scenario("collaboration")
    for seed in (0, 1, 2, 3):
        cfg = replace(sc.config, seed=seed)
        runs = {keep: run_episode(replace(cfg, runtime=replace(cfg.runtime, keep_chase=keep)))
                for keep in (False, True)}
        first = {keep: [e for e in r.events if e.get("robot") == 0 and e["event"] != "signal"]
                 for keep, r in runs.items()}
        handed = [e["event"] for e in first[False]]
        assert "handover" in handed and "chase_handed_over" in handed, f"seed {seed}: {handed}"
        kept = first[True]
        assert any(e["event"] == "handover" for e in kept), f"seed {seed}"
        assert not any(e["event"] == "chase_handed_over" or e.get("to") == "patrol" for e in kept), f"seed {seed}"
        t = {keep: r.metrics["time_to_goal_s"] for keep, r in runs.items()}
        assert t[True] is not None and t[False] is not None and t[True] < t[False], f"seed {seed}: {t}"


def assert_story_on_seeds(name: str, mode: str, seeds: tuple[int, ...]) -> None:
    sc = scenario(name)
    for seed in seeds:
        ok, message = check_events(run_episode(replace(sc.config, mode=mode, seed=seed)).events, sc.expected)
        assert ok, f"{mode} seed {seed}: {message}"


@pytest.mark.parametrize("name", SCENARIOS)
def test_oracle_sequence_holds_on_other_seeds(name):
    """The story is not one lucky seed's (seed 1 once left the grain checker stalled short of the stack)."""
    assert_story_on_seeds(name, "oracle", (1, 2, 3))


@pytest.mark.parametrize("name", SCENARIOS)
def test_story_holds_within_the_cameras_reach(name):
    """The layouts keep each story within what the shipped perception reads (channel mode: one 60° view a
    frame, towers read to about 1.2 m); BENCHMARKS.md counts the stories over more seeds."""
    assert_story_on_seeds(name, "channel", (0, 1, 2))


def test_grain_doubt_denied_means_no_report():
    sc = grain_denied()
    result = run_episode(sc.config)
    ok, message = check_events(result.events, sc.expected)
    assert ok, message
    assert not [e for e in result.events if e["event"] == "grain_report"]


def test_grain_change_keeps_patrolling():
    result = run_episode(scenario("grain_color_change").config)
    report = next(e["t"] for e in result.events if e["event"] == "grain_report")
    after = [b[0] for t, b in zip(result.trajectories.t, result.trajectories.behaviours, strict=True) if t > report]
    assert after and set(after) == {"patrol"}


def test_weak_battery_helper_patrols_both_zones():
    result = run_episode(scenario("weak_battery").config)
    grant = next(e["t"] for e in result.events if e["event"] == "recharge_grant")
    xs = [r[1, 0] for t, r in zip(result.trajectories.t, result.trajectories.robots, strict=True) if t > grant]
    assert min(xs) < 1.5 < max(xs)  # robot 1 crossed into robot 0's zone (x < 1.5) and back


def test_scenarios_take_egoistic_policy_too():
    sc = scenario("solitary_pursuit")
    result = run_episode(replace(sc.config, policy="egoistic"))
    assert check_events(result.events, sc.expected)[0]
