"""Tests for benchmarks/bench_codec.py: batch against scalar codec throughput."""

import itertools
import json


def test_each_rate_is_over_the_messages_it_timed(tmp_path, monkeypatch, benchmark_script):
    bench = benchmark_script("bench_codec")
    clock = itertools.count()  # every reading one second after the last: each timed run takes 1 s
    monkeypatch.setattr(bench.time, "perf_counter", lambda: float(next(clock)))
    out = tmp_path / "c.json"
    assert bench.main(["--n", "1000", "--n-scalar", "20000", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["n_batch"] == doc["n_scalar"] == 1000  # the scalar run times only the batch's 1,000 messages
    assert doc["batch_messages_per_s"] == doc["scalar_messages_per_s"] == 1000.0 and doc["speedup"] == 1.0
