"""Benchmark of the labelled-sample generator against pybullet's raw render of the same scenes.

For each preset, renders `--samples` seeds with `render_sample` (scene setup, main render,
LED emission, mirror passes, sensor effects, ground truth) and reads, from the world's
own timers in the same run, how long pybullet's `getCameraImage` took for the main views
and for the mirror views. Times are process CPU seconds (the ratios then hold on a busy,
shared machine); `samples_per_s` is wall-clock. Reported:

* `samples_per_s` (wall clock) and `samples_per_cpu_s`: labelled images per second, all included.
* `ms_per_sample`: CPU milliseconds per labelled image.
* `raw_per_s`: main-view `getCameraImage` calls per CPU second (same scenes, same run).
* `overhead_x`: (total time - mirror render time) / main raw render time — the cost of
  everything we add on top of pybullet's own render, the mirror views' own renders excluded.
* `overhead_without_reflections_x`: the same without the mirror views' compositing either.
* `mirror_renders_per_sample`, `mirror_*_ms_per_sample`, `mirror_share`: what the reflections cost.
* `peak_rss_mb`: peak resident memory of the process.

Each figure is the median over `--repeats` interleaved runs (the per-run ratios are kept).

Usage: OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_render.py [--samples 60] [--repeats 3] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import sys
import time
from pathlib import Path

import pybullet as pb
from cli_checks import at_least, reports_errors  # beside the script

from ledcomm.atomic import atomic_write_text, check_output_file, output_path
from sim_render.config import RenderConfig, load_config
from sim_render.sample import render_sample, shared_world


def bench(config: RenderConfig, samples: int, first_seed: int) -> dict[str, float]:
    """Render `samples` seeds of `config` (after one warm-up) and return the figures."""
    render_sample(first_seed - 1, config)  # build the world outside the timing
    world = shared_world(config)
    t0 = world.timings
    before = (t0.frames, t0.raw_s, t0.mirror_s, t0.mirror_renders, t0.mirror_post_s)
    start, cpu_start = time.perf_counter(), time.process_time()
    towers = objects = 0
    for seed in range(first_seed, first_seed + samples):
        s = render_sample(seed, config)
        towers += len(s.towers)
        objects += len(s.objects)
    wall = time.perf_counter() - start
    total = time.process_time() - cpu_start
    t = world.timings
    raw = t.raw_s - before[1]
    mirror = t.mirror_s - before[2]
    mirror_post = t.mirror_post_s - before[4]
    return {
        "samples": samples,
        "width": config.camera.width,
        "height": config.camera.height,
        "wall_s": wall,
        "cpu_s": total,
        "samples_per_s": samples / wall,
        "samples_per_cpu_s": samples / total,
        "ms_per_sample": 1000.0 * total / samples,
        "raw_ms_per_render": 1000.0 * raw / samples,
        "raw_per_s": samples / raw,
        "overhead_x": (total - mirror) / raw,
        "overhead_without_reflections_x": (total - mirror - mirror_post) / raw,
        "mirror_renders_per_sample": (t.mirror_renders - before[3]) / samples,
        "mirror_ms_per_sample": 1000.0 * mirror / samples,
        "mirror_post_ms_per_sample": 1000.0 * mirror_post / samples,
        "mirror_share": (mirror + mirror_post) / total,
        "towers_per_sample": towers / samples,
        "objects_per_sample": objects / samples,
    }


@reports_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=at_least(1), default=60, help="samples per preset (default 60)")
    parser.add_argument("--presets", nargs="+", default=["nominal", "hard"])
    parser.add_argument("--seed", type=at_least(1), default=1000,
                        help="first seed (the warm-up renders the one before it)")
    parser.add_argument("--repeats", type=at_least(1), default=3, help="runs per preset; figures are their medians")
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/bench_render.json"))
    args = parser.parse_args(argv)
    configs = {name: load_config(name) for name in args.presets}  # an unknown preset before the work
    check_output_file(args.out, "--out", (".json",))

    results: dict[str, object] = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "pybullet_api": pb.getAPIVersion(),
        "renderer": "ER_TINY_RENDERER",
        "presets": {},
    }
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in args.presets}
    for _ in range(args.repeats):  # interleaved, so that a busy spell hits every preset alike
        for name in args.presets:
            runs[name].append(bench(configs[name], args.samples, args.seed))
    for name in args.presets:
        fig = {key: float(statistics.median(r[key] for r in runs[name])) for key in runs[name][0]}
        fig["repeats"] = args.repeats
        fig["overhead_x_runs"] = [r["overhead_x"] for r in runs[name]]
        fig["overhead_without_reflections_x_runs"] = [r["overhead_without_reflections_x"] for r in runs[name]]
        results["presets"][name] = fig  # type: ignore[index]
        print(
            f"{name:8s} {fig['samples_per_s']:6.1f} samples/s wall, {fig['samples_per_cpu_s']:6.1f}/CPU s "
            f"({fig['ms_per_sample']:.1f} ms)  "
            f"raw getCameraImage {fig['raw_per_s']:6.1f}/s ({fig['raw_ms_per_render']:.1f} ms)  "
            f"overhead {fig['overhead_x']:.2f}x ({fig['overhead_without_reflections_x']:.2f}x without any "
            f"reflection work)  mirrors {fig['mirror_renders_per_sample']:.2f}/sample = "
            f"{fig['mirror_ms_per_sample']:.1f} ms render + {fig['mirror_post_ms_per_sample']:.1f} ms compositing "
            f"({100 * fig['mirror_share']:.0f}% of total)"
        )
    results["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak RSS {results['peak_rss_mb']:.0f} MB")
    atomic_write_text(args.out, json.dumps(results, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
