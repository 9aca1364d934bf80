"""Tests for benchmarks/bench_modes.py: the modes compared on the same seeds, and a killed run's resume."""

import json

import pytest

from swarm.resume import resume_path

TIMING = ("wall_time_s", "real_time_factor", "time_share")


def _runs(doc: dict) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in doc["runs"]]


def test_modes_are_paired_by_seed_and_policy_and_a_killed_run_resumes(tmp_path, capsys, benchmark_script,
                                                                       kill_after):
    bench = benchmark_script("bench_modes")
    argv = ["--modes", "channel", "oracle", "--no-variants", "--seeds", "2", "--robots", "2", "--rats", "1",
            "--duration", "10", "--plot", str(tmp_path / "m.png")]
    whole, out = tmp_path / "whole.json", tmp_path / "m.json"
    assert bench.main([*argv, "--out", str(whole)]) == 0
    doc = json.loads(whole.read_text())
    assert doc["base"] == "channel" and list(doc["gaps"]) == ["oracle"]
    assert doc["gaps"]["oracle"]["time_to_goal_s"]["pairs"] == 4  # 2 seeds x 2 policies
    assert {(r["mode"], r["seed"], r["policy"]) for r in doc["runs"]} == {
        (m, s, p) for m in ("channel", "oracle") for s in (0, 1) for p in ("egoistic", "empathetic")}
    assert (tmp_path / "m.png").stat().st_size > 10_000 and "oracle vs channel mode" in capsys.readouterr().out

    kill_after(5)
    with pytest.raises(kill_after.Killed):
        bench.main([*argv, "--out", str(out)])
    assert not out.exists() and len(json.loads(resume_path(out).read_text())["episodes"]) == 5
    ran = kill_after(None)
    assert bench.main([*argv, "--out", str(out)]) == 0
    assert [(c.mode, c.seed) for c in ran] == [("oracle", 0), ("oracle", 1), ("oracle", 1)]
    again = json.loads(out.read_text())
    assert again["resumed_episodes"] == 5 and _runs(again) == _runs(doc) and again["gaps"] == doc["gaps"]
    assert not resume_path(out).exists()

    assert bench.main([*argv, "--out", str(out), "--report-only"]) == 0  # from the stored episodes, running none
    assert json.loads(out.read_text())["gaps"] == doc["gaps"] and len(ran) == 3
