"""Reward throughput: vectorised `agent.reward.reward` vs a plain Python double loop.

A batch of query states is scored against a memory of stored states, for each similarity
measure, side by side in one run on the same data. The loop is timed on a subset of the
queries (`--loop-queries`) and scaled linearly to the full batch (each query costs the
same: one pass over the whole memory). The two are timed in alternating rounds and the
speedup is the median of the per-round ratios, so that load from other processes on a
shared machine hits both sides alike. Peak memory of the vectorised call is measured
with tracemalloc, in a separate call so that tracing does not slow the timed one.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_reward.py \
        [--queries 1000] [--memory 10000] [--loop-queries 20] [--out benchmarks/results/reward.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from cli_checks import at_least, reports_errors  # beside the script

from agent.reward import reward
from agent.similarity import CHUNK_BYTES, chunk_rows
from ledcomm.atomic import atomic_write_text, check_output_file, output_path

MEASURES = (("source", 2.0), ("jaccard", 2.0), ("minkowski", 2.0), ("minkowski", 3.0))


def loop_reward(query: list[float], memory: list[list[float]], rewards: list[float], measure: str, p: float) -> float:
    """r(A) of one query as a plain Python double loop (memory rows × components)."""
    n = len(query)
    total = 0.0
    for row, r in zip(memory, rewards, strict=True):
        if measure == "source":
            acc = 0.0
            for x, y in zip(query, row, strict=True):
                acc += (x - y) ** 2
            s = 1.0 - acc / n
        elif measure == "jaccard":
            low = high = 0.0
            for x, y in zip(query, row, strict=True):
                low += min(x, y)
                high += max(x, y)
            s = low / high if high > 0 else 1.0
        else:
            acc = 0.0
            for x, y in zip(query, row, strict=True):
                acc += abs(x - y) ** p
            s = 1.0 - (acc / n) ** (1.0 / p)
        total += s * r
    return total / len(memory)


def timed(fn) -> tuple[float, object]:
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def peak_bytes(queries, memory, rewards, measure, p, max_bytes) -> int:
    tracemalloc.start()
    tracemalloc.reset_peak()
    reward(queries, memory, rewards, measure, p, max_bytes=max_bytes)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def write_json(path: Path, data: dict) -> None:
    atomic_write_text(path, json.dumps(data, indent=2))


@reports_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--queries", type=at_least(1), default=1000, help="query states in the batch")
    parser.add_argument("--memory", type=at_least(1), default=10_000, help="stored states")
    parser.add_argument("--loop-queries", type=at_least(1), default=20, help="queries timed with the Python loop")
    parser.add_argument("--rounds", type=at_least(1), default=5,
                        help="alternating vectorised / loop rounds per measure")
    parser.add_argument("--max-bytes", type=at_least(1), default=CHUNK_BYTES, help="working-memory budget per chunk")
    parser.add_argument("--seed", type=at_least(0), default=0)
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/reward.json"))
    args = parser.parse_args(argv)
    check_output_file(args.out, "--out", (".json",))  # before the work, not after it
    rng = np.random.default_rng(args.seed)
    queries = rng.random((args.queries, 9))
    memory = rng.random((args.memory, 9))
    rewards = rng.random(args.memory)
    subset = max(1, min(args.loop_queries, args.queries))
    rounds = max(1, min(args.rounds, subset))
    memory_list, rewards_list = memory.tolist(), rewards.tolist()
    full_temporary = args.queries * args.memory * 9 * 8

    results = {}
    for measure, p in MEASURES:
        name = measure if measure != "minkowski" else f"minkowski_p{p:g}"
        vec_times, loop_times, ratios = [], [], []
        values = reward(queries, memory, rewards, measure, p, max_bytes=args.max_bytes)  # warm-up
        looped = []
        for i in range(rounds):
            vec_s, values = timed(
                lambda m=measure, p=p: reward(queries, memory, rewards, m, p, max_bytes=args.max_bytes)
            )
            part = queries[i * subset // rounds : (i + 1) * subset // rounds].tolist()
            part_s, part_values = timed(
                lambda m=measure, p=p, part=part: [loop_reward(q, memory_list, rewards_list, m, p) for q in part]
            )
            looped += part_values
            loop_s = part_s * args.queries / len(part)
            vec_times.append(vec_s)
            loop_times.append(loop_s)
            ratios.append(loop_s / vec_s)
        big_s, _ = timed(lambda m=measure, p=p: reward(queries, memory, rewards, m, p, max_bytes=64 << 20))
        max_error = float(np.max(np.abs(np.asarray(looped) - values[: len(looped)])))
        peak = peak_bytes(queries, memory, rewards, measure, p, args.max_bytes)
        results[name] = {
            "measure": measure,
            "p": p if measure == "minkowski" else None,
            "vectorised_s": statistics.median(vec_times),
            "vectorised_64MiB_chunks_s": big_s,
            "loop_s_scaled": statistics.median(loop_times),
            "speedup": statistics.median(ratios),
            "speedup_min": min(ratios),
            "peak_bytes": peak,
            "max_abs_difference": max_error,
        }
        r = results[name]
        print(
            f"{name:>12}: vectorised {r['vectorised_s'] * 1e3:7.1f} ms (64 MiB chunks {big_s * 1e3:7.1f} ms)  "
            f"loop {r['loop_s_scaled']:6.2f} s (scaled from {len(looped)} queries)  "
            f"speedup {r['speedup']:6.1f}x (min {r['speedup_min']:6.1f}x)  "
            f"peak {peak / 2**20:5.2f} MiB  max |diff| {max_error:.1e}"
        )

    data = {
        "queries": args.queries,
        "memory": args.memory,
        "loop_queries": subset,
        "rounds": rounds,
        "max_bytes": args.max_bytes,
        "chunk_rows": chunk_rows(args.memory, args.max_bytes),
        "unchunked_temporary_bytes": full_temporary,
        "measures": results,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    print(
        f"chunk of {data['chunk_rows']} queries ({args.max_bytes / 2**20:.2f} MiB budget); "
        f"an unchunked (B, m, 9) temporary would be {full_temporary / 2**20:.0f} MiB"
    )
    write_json(args.out, data)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
