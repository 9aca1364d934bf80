"""Dataset generator throughput: labelled images/s at 320x240 for the nominal and hard presets,
scaling from 1 to 2 worker processes (efficiency = speed-up / workers), peak memory per worker,
and the share of time spent rendering vs. writing files. All runs side by side in one process.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_generate.py [--images 160] \
        [--out benchmarks/results/bench_generate.json]

A run with K workers includes starting its K spawned processes (each imports pybullet and
builds its world once), as a user of `ledcomm render --workers K` pays it. Besides wall-clock
efficiency (which needs K idle cores) it reports CPU efficiency, CPU seconds of the 1-worker
run / CPU seconds of the K-worker run (this process and its children): the share of the work
that parallelism does not add, independent of what else loads the machine. The 1-minute
load average before each run says how busy the machine was.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

from cli_checks import at_least, reports_errors  # beside the script

from datasets.generate import DatasetSpec, generate
from datasets.seeds import sample_seed
from ledcomm.atomic import atomic_write_text, check_output_file, output_path
from sim_render.config import RenderConfig, load_config


def _config(preset: str, width: int, height: int) -> RenderConfig:
    return RenderConfig.from_dict({"camera": {"width": width, "height": height}}, base=load_config(preset))


def _render_only(config: RenderConfig, n: int, seed: int) -> float:
    """Seconds to render `n` samples in this process without writing anything (after one warm-up render)."""
    from sim_render.sample import render_sample

    render_sample(sample_seed(seed, n), config)
    t = time.perf_counter()
    for i in range(n):
        render_sample(sample_seed(seed, i), config)
    return time.perf_counter() - t


def _render_one(config: RenderConfig) -> int:
    from sim_render.sample import render_sample

    return render_sample(sample_seed(0, 0), config).image.size


def _worker_startup_cpu(config: RenderConfig, seconds_per_image: float) -> float:
    """CPU seconds a fresh spawned worker spends before its first image is done, less one image's share."""
    import multiprocessing

    before = _cpu_seconds()
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        pool.apply(_render_one, (config,))
        pool.close()
        pool.join()
    return _cpu_seconds() - before - seconds_per_image


def _cpu_seconds() -> float:
    """User + system CPU seconds of this process and of its reaped children."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


@reports_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--images", type=at_least(1), default=160, help="images per run")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--presets", nargs="+", default=["nominal", "hard"])
    parser.add_argument("--workers", type=at_least(1), nargs="+", default=[1, 2])
    parser.add_argument("--seed", type=at_least(0), default=0)
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/bench_generate.json"))
    args = parser.parse_args(argv)
    specs = {preset: DatasetSpec(config=_config(preset, args.width, args.height), n_images=args.images,
                                 seed=args.seed, preset=preset)
             for preset in args.presets}  # an unknown preset or a bad size before the work
    check_output_file(args.out, "--out", (".json",))

    results: dict = {"images": args.images, "resolution": [args.width, args.height], "cpus": os.cpu_count(),
                     "omp_num_threads": os.environ.get("OMP_NUM_THREADS"), "python": platform.python_version(),
                     "presets": {}}
    scratch = Path(tempfile.mkdtemp(prefix="bench_generate_"))
    try:
        for preset, spec in specs.items():
            config = spec.config
            row: dict = {"runs": {}}
            render_s = _render_only(config, args.images, args.seed)
            row["render_only_images_per_s"] = round(args.images / render_s, 2)
            for k in args.workers:
                out = scratch / f"{preset}-k{k}"
                load = os.getloadavg()[0]
                cpu, t = _cpu_seconds(), time.perf_counter()
                result = generate(spec, out, workers=k)
                seconds, cpu = time.perf_counter() - t, _cpu_seconds() - cpu
                row["runs"][str(k)] = {"seconds": round(seconds, 3), "cpu_seconds": round(cpu, 3),
                                       "load_avg_1min_before": round(load, 2),
                                       "images_per_s": round(args.images / seconds, 2),
                                       "peak_worker_rss_mb": round(result.peak_worker_rss_mb, 1),
                                       "crops": sum(result.counts["crops"].values()),
                                       "labels": sum(result.counts["labels"].values())}
                shutil.rmtree(out)
            one = row["runs"].get("1")
            if one:
                # share of a 1-worker run not spent in render_sample: PNG encoding, crops, labels, card
                row["write_overhead_share"] = round(1.0 - render_s / one["seconds"], 3)
                startup = _worker_startup_cpu(config, one["cpu_seconds"] / args.images)
                row["worker_startup_cpu_s"] = round(startup, 3)
                # CPU efficiency K workers would reach on a 2000-image dataset, when the only overhead is startup
                row["projected_cpu_efficiency_2000_images"] = {
                    str(k): round(one["cpu_seconds"] / args.images * 2000 /
                                  (one["cpu_seconds"] / args.images * 2000 + k * startup), 3)
                    for k in args.workers if k > 1}
                for k in args.workers:
                    if k > 1:
                        speedup = row["runs"][str(k)]["images_per_s"] / one["images_per_s"]
                        row["runs"][str(k)]["speedup"] = round(speedup, 3)
                        row["runs"][str(k)]["efficiency"] = round(speedup / k, 3)
                        row["runs"][str(k)]["cpu_efficiency"] = round(one["cpu_seconds"] /
                                                                      row["runs"][str(k)]["cpu_seconds"], 3)
            results["presets"][preset] = row
            print(f"{preset}: render only {row['render_only_images_per_s']} img/s; "
                  f"worker startup {row.get('worker_startup_cpu_s')} CPU s; " + "; ".join(
                f"K={k}: {r['images_per_s']} img/s, peak RSS {r['peak_worker_rss_mb']} MiB"
                + (f", efficiency {r['efficiency']} (CPU {r['cpu_efficiency']})" if "efficiency" in r else "")
                + f", load {r['load_avg_1min_before']}"
                for k, r in row["runs"].items()))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    results["bench_process_peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)
    atomic_write_text(args.out, json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
