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


def test_a_failed_episode_is_one_error_naming_the_checkout_with_the_childs_message(tmp_path, capsys,
                                                                                 benchmark_script):
    old = tmp_path / "old"
    (old / "swarm").mkdir(parents=True)
    (old / "swarm" / "__init__.py").write_text("")
    (old / "swarm" / "episode.py").write_text("")
    refuse = "raise ConfigError('episode.robots=2: this old checkout refuses it')"  # the old one refuses it
    (old / "swarm" / "config.py").write_text(f"from ledcomm.errors import ConfigError\n\n{refuse}\n")
    out = tmp_path / "sbs.json"
    bench = benchmark_script("bench_speed_sbs")
    assert bench.main(["--baseline", str(old), "--mode", "oracle", "--robots", "2", "--sim-s", "1", "--repeats", "1",
                       "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"bench_speed_sbs.py: error: the baseline checkout ({old}) failed its episode (oracle mode, "
                          "2 robots, exit 1); its stderr ends:\n")
    assert err.rstrip().endswith("ConfigError: episode.robots=2: this old checkout refuses it")
    assert "EPISODE" not in err and "import json, sys" not in err and not out.exists()  # not the embedded script
