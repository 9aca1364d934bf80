"""Perception latency beside render time: per-crop decoder latency (batch 1 and 32) for each decoder,
YOLO latency per frame (ultralytics .pt and ONNX Runtime) at the chosen imgsz, and end-to-end
`Perception` time per robot-frame (one frame, and 8 robots' frames batched), each next to the render
time of the same frames, all measured side by side in one run.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_perception.py [--frames 16] [--repeats 5] \
        [--vgg16 PATH.safetensors] [--out benchmarks/results/perception.json]

Uses the shipped weights (detectors/weights/). Timings are medians over repeats, in milliseconds.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000.0 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=16, help="rendered frames (nominal preset, 320x240)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=4242)
    parser.add_argument("--vgg16", type=Path, default=None, help="vgg16 weights to include (not shipped)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/perception.json"))
    args = parser.parse_args()

    from datasets.crops import crop_tower
    from datasets.seeds import sample_seed
    from detectors.detector import OnnxDetector, UltralyticsDetector
    from detectors.perception import CameraModel, Perception
    from detectors.shipped import CNN_ONNX, CNN_WEIGHTS, DETECTOR_ONNX, DETECTOR_PT, load_decoder
    from sim_render.config import load_config
    from sim_render.sample import render_sample

    config = load_config("nominal")
    seeds = [sample_seed(args.seed, i) for i in range(args.frames)]
    render_sample(seeds[0], config)  # build the world once, as a long-running simulator does
    samples, render_ms = [], []
    for s in seeds:
        t = time.perf_counter()
        samples.append(render_sample(s, config))
        render_ms.append(1000.0 * (time.perf_counter() - t))
    frames = [s.image for s in samples]
    crops = [crop_tower(s.image, t.box) for s in samples for t in s.towers if not t.reflected]
    crops = np.stack(crops) if crops else np.zeros((1, 96, 32, 3), np.uint8)
    batch32 = np.stack([crops[i % len(crops)] for i in range(32)])
    render = statistics.median(render_ms)

    decoders = {"cnn (torch)": load_decoder("cnn", CNN_WEIGHTS), "cnn (onnx)": load_decoder("cnn", CNN_ONNX),
                "classical": load_decoder("classical")}
    if args.vgg16 is not None:
        decoders["vgg16 (torch)"] = load_decoder("vgg16", args.vgg16)
    results: dict = {
        "frames": len(frames), "crops": int(len(crops)), "resolution": [320, 240], "cpus": os.cpu_count(),
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"), "python": platform.python_version(),
        "render_ms_per_frame": render, "decoders": {}, "detector": {}, "perception": {},
    }
    for name, dec in decoders.items():
        one = _median_ms(lambda d=dec: d.predict_proba(crops[:1]), args.repeats)
        many = _median_ms(lambda d=dec: d.predict_proba(batch32), args.repeats) / 32
        results["decoders"][name] = {"ms_per_crop_batch1": one, "ms_per_crop_batch32": many,
                                     "render_ms_per_frame": render}
    detectors = {"yolo (onnx)": OnnxDetector(DETECTOR_ONNX)} if DETECTOR_ONNX.is_file() else {}
    if DETECTOR_PT.is_file():
        detectors["yolo (ultralytics .pt)"] = UltralyticsDetector(DETECTOR_PT, device="cpu")
    for name, det in detectors.items():
        ms = _median_ms(lambda d=det: [d.detect_arrays(f) for f in frames], args.repeats) / len(frames)
        results["detector"][name] = {"imgsz": det.imgsz, "ms_per_frame": ms, "render_ms_per_frame": render}
    camera = CameraModel(width=320, height=240, hfov_deg=60.0)
    for name, det in detectors.items():
        for dec_name in ("cnn (onnx)", "cnn (torch)"):
            p = Perception(detector=det, decoder=decoders[dec_name], camera=camera)
            single = _median_ms(lambda p=p: [p.perceive(f) for f in frames], args.repeats) / len(frames)
            eight = frames[:8]
            batched = _median_ms(lambda p=p, e=eight: p.perceive(e), args.repeats) / len(eight)
            results["perception"][f"{name} + {dec_name}"] = {
                "ms_per_robot_frame": single, "ms_per_robot_frame_8_batched": batched,
                "render_ms_per_frame": render, "ratio_to_render": single / render,
            }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
