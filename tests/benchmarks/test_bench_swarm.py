"""Tests for benchmarks/bench_swarm.py: real-time factors per mode, camera mode per worker count and detector size."""

import json


def test_each_camera_setting_is_a_row_of_its_own(tmp_path, capsys, benchmark_script):
    bench = benchmark_script("bench_swarm")
    out = tmp_path / "s.json"
    assert bench.main(["--modes", "oracle", "camera", "--robots", "2", "--sim-s", "2", "--camera-sim-s", "0.5",
                       "--resolution", "160x120", "--render-workers", "0", "--detector-imgsz", "64", "320",
                       "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["mode"], r["detector_imgsz"], r["render_workers"]) for r in rows] == [
        ("oracle", None, None), ("camera", 64, 0), ("camera", 320, 0)]
    assert all(r["sim_s"] > 0 and r["real_time_factor"] > 0 for r in rows)
    assert rows[0]["sim_s"] == 2.0 and rows[1]["sim_s"] == 0.5
    assert "camera (0 workers, 64 px)" in capsys.readouterr().out
