"""Tests for benchmarks/bench_speed_sbs.py: two checkouts' swarm speed, side by side."""

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_this_checkout_against_itself(tmp_path, capsys, benchmark_script):
    bench = benchmark_script("bench_speed_sbs")
    out = tmp_path / "sbs.json"
    assert bench.main(["--baseline", str(ROOT), "--mode", "oracle", "--robots", "2", "--sim-s", "3",
                       "--repeats", "2", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["mode"] == "oracle" and doc["sim_s"] == 3.0
    assert set(doc["runs"]) == {"baseline | 2 robots", "this | 2 robots"}  # no render-worker variant off camera mode
    runs = doc["runs"]["this | 2 robots"]
    assert len(runs) == 2 and all(r["rtf"] > 0 for r in runs)
    assert runs[0]["reads"] == runs[1]["reads"] == doc["runs"]["baseline | 2 robots"][0]["reads"]  # same episode
    best = doc["best_real_time_factor"]
    assert doc["this_over_baseline"]["2 robots"] == pytest.approx(
        best["this | 2 robots"] / best["baseline | 2 robots"], abs=1e-3)
    assert "oracle mode, 2 robots" in capsys.readouterr().out


def test_baseline_must_be_a_checkout(tmp_path, benchmark_script):
    bench = benchmark_script("bench_speed_sbs")
    with pytest.raises(SystemExit):
        bench.main(["--baseline", str(tmp_path), "--mode", "oracle"])
