"""Swarm episode speed: real-time factor (simulated s per wall s) per mode and robot count.

Runs one episode per (mode, robots[, render workers]) on the same seed with
`stop_at_goal=False` (fixed simulated time) and reports the real-time factor — per wall
second, and per CPU second of this process and its render workers (their start-up
included, which weighs on short camera runs), a figure a busy shared machine distorts
less — and the share of wall time spent in physics, perception (the geometric stand-in),
rendering, detection, decoding and the agents (runtimes: fuzzify, decide, behaviours).
`--render-workers 0 2` measures camera mode in one process and in two render processes
side by side. Camera mode needs the shipped detector weights; it is skipped (and said so
in the JSON) when they are missing.

    OMP_NUM_THREADS=2 python benchmarks/bench_swarm.py --out benchmarks/results/bench_swarm.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from cli_checks import at_least, check_weights, reports_errors  # beside the script

from ledcomm.atomic import atomic_write_text, check_output_file, output_path

if TYPE_CHECKING:
    from swarm.config import EpisodeConfig


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished children (camera mode's render workers)."""
    import resource

    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + kids.ru_utime + kids.ru_stime


def episode_config(mode: str, robots: int, sim_s: float, seed: int, resolution: tuple[int, int], camera_hz: float,
                   detector: str | None = None, decoder: str | None = None, render_workers: int | None = None,
                   detector_imgsz: int | None = None) -> EpisodeConfig:
    """The `EpisodeConfig` of one measured episode (built, so checked: a bad setting fails before any episode)."""
    from swarm.config import EpisodeConfig, WorldConfig

    return EpisodeConfig(world=WorldConfig(robots=robots, rats=4), mode=mode, policy="empathetic", seed=seed,
                         duration_s=sim_s, stop_at_goal=False, resolution=resolution, camera_hz=camera_hz,
                         detector=detector, decoder=decoder, render_workers=render_workers,
                         detector_imgsz=detector_imgsz)


def run(cfg: EpisodeConfig) -> dict:
    """Run the episode `cfg` (after one untimed simulated second off camera mode) and return its row."""
    from swarm.config import EpisodeConfig
    from swarm.episode import run_episode

    mode, camera_hz, resolution = cfg.mode, cfg.camera_hz, cfg.resolution
    if mode != "camera":  # one simulated second first: what a process does once (lazy imports) is not timed
        run_episode(EpisodeConfig(world=cfg.world, mode=mode, seed=cfg.seed + 1, duration_s=1.0))
    t0, c0 = time.perf_counter(), _cpu_s()
    m = run_episode(cfg).metrics
    total, cpu = time.perf_counter() - t0, _cpu_s() - c0
    return {
        "mode": mode,
        "robots": cfg.world.robots,
        "sim_s": m["sim_time_s"],
        "wall_s": m["wall_time_s"],
        "setup_s": round(total - m["wall_time_s"], 3),
        "real_time_factor": m["real_time_factor"],
        "cpu_s": round(cpu, 3),
        "real_time_factor_cpu": round(m["sim_time_s"] / cpu, 3) if cpu > 0 else None,
        "time_share": m["time_share"],
        "camera_hz": camera_hz,
        "resolution": list(resolution) if mode == "camera" else None,
        "render_workers": cfg.workers if mode == "camera" else None,
        "detector_imgsz": m["camera"]["detector_imgsz"] if mode == "camera" else None,
        "messages_read": m["messages_read"],
        "messages_misread": m["messages_misread"],
        "messages_undecoded": m["messages_undecoded"],
    }


def resolution_value(text: str) -> tuple[int, int]:
    """`--resolution`'s type: `WIDTHxHEIGHT` in pixels (the episode config checks the range)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 320x240, got {text!r}") from None
    return width, height


@reports_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=output_path, default="benchmarks/results/bench_swarm.json")
    parser.add_argument("--robots", type=at_least(1), nargs="+", default=[5, 10])
    parser.add_argument("--modes", nargs="+", default=["oracle", "channel", "camera"])
    parser.add_argument("--sim-s", type=float, default=120.0, help="simulated seconds for oracle / channel")
    parser.add_argument("--camera-sim-s", type=float, default=10.0, help="simulated seconds for camera mode")
    parser.add_argument("--resolution", type=resolution_value, default=(320, 240), help="camera mode, WIDTHxHEIGHT")
    parser.add_argument("--camera-hz", type=float, default=4.0)
    parser.add_argument("--seed", type=at_least(0), default=0)
    parser.add_argument("--repeats", type=at_least(1), default=1,
                        help="runs of each oracle / channel row; the fastest is kept (the least disturbed)")
    parser.add_argument("--detector", default=None, help="YOLO weights for camera mode (default: the shipped ones)")
    parser.add_argument("--decoder", default=None, help="decoder name or weights (camera mode; default: shipped cnn)")
    parser.add_argument("--render-workers", type=at_least(0), nargs="+", default=[None],
                        help="camera mode render processes, each measured (default: the machine's choice)")
    parser.add_argument("--detector-imgsz", type=int, nargs="+", default=[None],
                        help="camera mode detector input sizes, each measured (default: the trained size)")
    args = parser.parse_args(argv)
    from detectors.led_decoder import DECODER_NAMES
    from swarm.robot_sim import shipped_weights_present

    check_weights(args.detector, "--detector")  # everything before the first episode, not after it
    if args.decoder is not None and args.decoder not in DECODER_NAMES:
        check_weights(args.decoder, "--decoder")
    cells, skipped = [], []  # (mode, robots, the configs of its tries)
    for mode in args.modes:
        if mode == "camera" and args.detector is None and not shipped_weights_present():
            skipped.append({"mode": "camera", "reason": "no shipped detector / decoder weights in detectors/weights/"})
            continue
        for robots in args.robots:
            camera = mode == "camera"
            for workers, imgsz in itertools.product(args.render_workers if camera else [None],
                                                    args.detector_imgsz if camera else [None]):
                sim_s = args.camera_sim_s if camera else args.sim_s
                cfg = episode_config(mode, robots, sim_s, args.seed, args.resolution, args.camera_hz, args.detector,
                                     args.decoder, workers, imgsz)
                cells.append((mode, robots, [cfg] * (1 if camera else args.repeats)))
    out = check_output_file(args.out, "--out", (".json",))
    rows = []
    for mode, robots, configs in cells:
        camera = mode == "camera"
        tries = [run(cfg) for cfg in configs]
        row = max(tries, key=lambda r: r["real_time_factor"])
        row["real_time_factor_runs"] = [r["real_time_factor"] for r in tries]
        row["detector"] = args.detector or "shipped"
        row["decoder"] = args.decoder or "shipped cnn"
        rows.append(row)
        shares = ", ".join(f"{k} {v:.0%}" for k, v in row["time_share"].items() if v > 0)
        label = f"{mode} ({row['render_workers']} workers, {row['detector_imgsz']} px)" if camera else mode
        print(f"{label:20s} {robots:2d} robots: {row['real_time_factor']:8.1f}x real time "
              f"({row['real_time_factor_cpu']:.1f}x per CPU s; {row['sim_s']:.0f} sim s in "
              f"{row['wall_s']:.2f} s; {shares})")
    result = {
        "benchmark": "bench_swarm",
        "command": " ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])]),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
                    "omp_num_threads": os.environ.get("OMP_NUM_THREADS"), "load_average": os.getloadavg()},
        "rows": rows,
        "skipped": skipped,
    }
    atomic_write_text(out, json.dumps(result, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
