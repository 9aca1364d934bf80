"""Tests for benchmarks/bench_scenarios.py: scenario stories counted per perception mode."""

import json

import pytest

from swarm.resume import resume_path
from swarm.scenarios import check_events, first_missing, scenario


def test_stories_are_counted_per_scenario_and_mode(tmp_path, capsys, benchmark_script):
    bench = benchmark_script("bench_scenarios")
    out = tmp_path / "s.json"
    assert bench.main(["--scenarios", "solitary_pursuit", "--modes", "oracle", "channel", "--seeds", "2",
                       "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert [(r["scenario"], r["mode"], r["runs"]) for r in doc["rows"]] == [("solitary_pursuit", "oracle", 2),
                                                                         ("solitary_pursuit", "channel", 2)]
    oracle = doc["rows"][0]
    assert oracle["stories"] == 2 and oracle["missing"] == []  # the tests hold every oracle story
    assert [r["seed"] for r in doc["runs"]] == [0, 1, 0, 1]
    assert "solitary_pursuit" in capsys.readouterr().out


def test_summary_names_the_first_missing_event_by_frequency(benchmark_script):
    bench = benchmark_script("bench_scenarios")
    runs = [{"scenario": "s", "mode": "channel", "seed": k, "story": k == 0, "goal_reached": k < 2,
             "missing": None if k == 0 else ("b" if k < 3 else "c")} for k in range(4)]
    (row,) = bench.summarise(runs)
    assert (row["stories"], row["goals"], row["runs"]) == (1, 2, 4)
    assert row["missing"] == [{"event": "b", "runs": 2}, {"event": "c", "runs": 1}]


def test_first_missing_is_the_event_check_events_names():
    sc = scenario("solitary_pursuit")
    events = [{"t": 0.0, "event": "nothing"}]
    ok, message = check_events(events, sc.expected)
    assert not ok and first_missing(events, sc.expected) == sc.expected[0]
    assert f"expected '{sc.expected[0]}'" in message
    assert first_missing([], []) is None


def test_a_killed_run_goes_on_from_its_last_episode(tmp_path, benchmark_script, kill_after):
    bench = benchmark_script("bench_scenarios")
    argv = ["--scenarios", "solitary_pursuit", "--modes", "oracle", "channel", "--seeds", "2"]
    whole, out = tmp_path / "whole.json", tmp_path / "s.json"
    assert bench.main([*argv, "--out", str(whole)]) == 0
    kill_after(3)
    with pytest.raises(kill_after.Killed):
        bench.main([*argv, "--out", str(out)])
    ran = kill_after(None)
    assert bench.main([*argv, "--out", str(out)]) == 0
    assert [(c.mode, c.seed) for c in ran] == [("channel", 1)] and not resume_path(out).exists()
    a, b = json.loads(whole.read_text()), json.loads(out.read_text())
    assert (a["rows"], a["runs"], b["resumed_episodes"]) == (b["rows"], b["runs"], 3)
