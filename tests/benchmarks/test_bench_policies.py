"""Tests for benchmarks/bench_policies.py: the paired policy comparison over seeds."""

import json

import pytest

from swarm.resume import resume_path

TIMING = ("wall_time_s", "real_time_factor", "time_share")


def test_runs_both_policies_on_the_same_seeds_and_pairs_them(tmp_path, capsys, benchmark_script):
    bench = benchmark_script("bench_policies")
    out, plot = tmp_path / "p.json", tmp_path / "p.png"
    assert bench.main(["--seeds", "3", "--robots", "3", "--mode", "oracle", "--duration", "30",
                       "--out", str(out), "--plot", str(plot)]) == 0
    doc = json.loads(out.read_text())
    runs, cell = doc["runs"], doc["summary"]["3"]
    assert len(runs) == 6 and {(m["seed"], m["policy"]) for m in runs} == {
        (s, p) for s in range(3) for p in ("egoistic", "empathetic")}
    times = {(m["seed"], m["policy"]): m["time_to_goal_s"] or 30.0 for m in runs}
    diff = sum(times[(s, "empathetic")] - times[(s, "egoistic")] for s in range(3)) / 3
    effect = cell["empathetic_minus_egoistic"]["time_to_goal_s"]
    assert effect["seeds"] == 3 and effect["difference"] == pytest.approx(diff)
    lo, hi = cell["egoistic"]["ci95"]
    assert lo <= cell["egoistic"]["time_to_goal_s"] <= hi and cell["reference"] is None
    assert plot.stat().st_size > 10_000 and "empathetic - egoistic" in capsys.readouterr().out


def test_needs_two_seeds(tmp_path, benchmark_script):
    bench = benchmark_script("bench_policies")
    with pytest.raises(SystemExit):
        bench.main(["--seeds", "1", "--out", str(tmp_path / "p.json")])


def test_arena_sets_the_warehouse_size(tmp_path, capsys, benchmark_script):
    bench = benchmark_script("bench_policies")
    out = tmp_path / "p.json"
    assert bench.main(["--seeds", "2", "--robots", "2", "--mode", "oracle", "--duration", "20", "--arena", "5",
                       "--out", str(out), "--plot", str(tmp_path / "p.png")]) == 0
    doc = json.loads(out.read_text())
    assert doc["settings"]["arena_m"] == 5.0 and all(m["arena_m"] == [5.0, 5.0] for m in doc["runs"])
    assert "5 m arena" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        bench.main(["--seeds", "2", "--arena", "0.2", "--out", str(out)])


def test_first_seed_and_keep_chase(tmp_path, benchmark_script):
    bench = benchmark_script("bench_policies")
    out = tmp_path / "p.json"
    assert bench.main(["--seeds", "2", "--first-seed", "5", "--robots", "3", "--mode", "oracle", "--duration", "20",
                       "--keep-chase", "--out", str(out), "--plot", str(tmp_path / "p.png")]) == 0
    doc = json.loads(out.read_text())
    assert {m["seed"] for m in doc["runs"]} == {5, 6}
    assert doc["settings"]["first_seed"] == 5 and doc["settings"]["keep_chase"] is True
    with pytest.raises(SystemExit):
        bench.main(["--seeds", "2", "--first-seed", "-1", "--out", str(out)])


def test_a_killed_run_goes_on_from_its_last_episode(tmp_path, benchmark_script, kill_after):
    bench = benchmark_script("bench_policies")
    argv = ["--seeds", "2", "--robots", "2", "--mode", "oracle", "--duration", "20", "--plot", str(tmp_path / "p.png")]
    whole, out = tmp_path / "whole.json", tmp_path / "p.json"
    assert bench.main([*argv, "--out", str(whole)]) == 0
    kill_after(3)
    with pytest.raises(kill_after.Killed):
        bench.main([*argv, "--out", str(out)])
    assert not out.exists() and len(json.loads(resume_path(out).read_text())["episodes"]) == 3
    with pytest.raises(SystemExit):  # other settings: the file is named, not mixed in
        bench.main([*argv[:-2], "--duration", "25", "--out", str(out)])
    ran = kill_after(None)
    assert bench.main([*argv, "--out", str(out)]) == 0
    assert len(ran) == 1 and not resume_path(out).exists()
    a, b = json.loads(whole.read_text()), json.loads(out.read_text())
    assert (a["resumed_episodes"], b["resumed_episodes"]) == (0, 3) and a["summary"] == b["summary"]
    assert [{k: v for k, v in r.items() if k not in TIMING} for r in a["runs"]] == [
        {k: v for k, v in r.items() if k not in TIMING} for r in b["runs"]]
