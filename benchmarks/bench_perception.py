"""Perception latency beside render time, and the gain of the temporal filter.

Latency: per-crop decoder latency (batch 1 and 32) for each decoder, YOLO latency per frame
(ultralytics .pt, ONNX Runtime, and ONNX Runtime with the shipped mirror-image filter behind it, the
default on a CPU) at the chosen imgsz, and end-to-end `Perception` time per
robot-frame (one frame, and 8 robots' frames batched), each next to the render time of the same
frames, all measured side by side in one run. Timings are medians over repeats, in milliseconds.

Temporal filter (`--temporal-trials N`): N sequences per distance of `SEQ_FRAMES` frames of one
neighbour showing one message while it drifts across the view (fresh sensor noise and nuisances
each frame, rendered by `detectors.bench_scene.BenchScene`), read from its true box by the shipped
cnn; message accuracy and undetected-error rate per frame, single frame vs. the vote over the
last `FILTER_K` frames (frames from the K-th on, so every vote has K frames).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_perception.py [--frames 16] [--repeats 5] \
        [--vgg16 PATH.safetensors] [--temporal-trials 20] [--out benchmarks/results/perception.json]

Uses the shipped weights (detectors/weights/).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from cli_checks import at_least, check_weights, reports_errors  # beside the script

from ledcomm.atomic import atomic_write_text, check_output_file, output_path


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000.0 * statistics.median(times)


SEQ_FRAMES = 10
FILTER_K = 5
TEMPORAL_DISTANCES_M = (0.5, 1.0, 1.5)
DRIFT_M_PER_FRAME = 0.01


def temporal_gain(decoder, trials: int, seed: int) -> dict:
    """Per-frame message accuracy and undetected errors, single frame vs. `TemporalFilter` vote."""
    from dataclasses import replace

    from datasets.crops import crop_tower
    from detectors.bench_scene import BenchScene
    from detectors.bench_sweeps import NOMINAL
    from detectors.led_decoder import read_symbols
    from detectors.perception import TemporalFilter
    from ledcomm.codec import decode, encode, random_message
    from ledcomm.errors import DecodeError

    def read(probs, message):  # as the pipeline decodes: unsure rows count as not visible
        try:
            got = decode(tuple(int(v) for v in read_symbols(probs)))
        except DecodeError:
            return "failed"
        return "correct" if got == message else "wrong"

    rng = np.random.default_rng(seed)
    out = {}
    with BenchScene() as scene:
        for distance in TEMPORAL_DISTANCES_M:
            point = replace(NOMINAL, distance_m=distance, read_noise=0.02, blur_px=2.0, jpeg_quality=60)
            counts = {k: {"correct": 0, "wrong": 0, "failed": 0} for k in ("single", "voted")}
            for _ in range(trials):
                message = random_message(rng)
                frame = encode(message)
                heading = float(rng.uniform(0, 2 * np.pi))
                filt = TemporalFilter(k=FILTER_K)
                for n in range(SEQ_FRAMES):
                    s = scene.render(point, rng, frame=frame, heading=heading, lateral_m=DRIFT_M_PER_FRAME * n)
                    if s.box is None:
                        filt.update([], [])
                        continue
                    probs = decoder.predict_proba(crop_tower(s.rgb, s.box, decoder.geometry))[0]
                    _, voted = filt.update([s.box], [probs])
                    if n >= FILTER_K - 1:
                        counts["single"][read(probs, message)] += 1
                        counts["voted"][read(voted[0], message)] += 1
            row = {}
            for name, c in counts.items():
                total = sum(c.values())
                row[name] = {"frames": total, "message_accuracy": c["correct"] / total if total else None,
                             "undetected_error_rate": c["wrong"] / total if total else None}
            out[f"{distance:g} m"] = row
    return {"frames_per_sequence": SEQ_FRAMES, "k": FILTER_K, "trials_per_distance": trials,
            "conditions": "nominal bench point, read_noise 0.02, blur 2 px, JPEG 60, true boxes", "distances": out}


@reports_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=at_least(1), default=16, help="rendered frames (nominal preset, 320x240)")
    parser.add_argument("--repeats", type=at_least(1), default=5)
    parser.add_argument("--seed", type=at_least(0), default=4242)
    parser.add_argument("--vgg16", type=Path, default=None, help="vgg16 weights to include (not shipped)")
    parser.add_argument("--temporal-trials", type=at_least(0), default=0,
                        help="sequences per distance for the filter gain")
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/perception.json"))
    args = parser.parse_args(argv)
    check_weights(args.vgg16, "--vgg16")  # before the work, not after it
    check_output_file(args.out, "--out", (".json",))

    from datasets.crops import crop_tower
    from datasets.seeds import sample_seed
    from detectors.detector import OnnxDetector, UltralyticsDetector
    from detectors.mirror_filter import FilteredDetector, load_mirror_filter
    from detectors.perception import CameraModel, Perception
    from detectors.shipped import CNN_ONNX, CNN_WEIGHTS, DETECTOR_ONNX, DETECTOR_PT, MIRROR_ONNX, load_decoder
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
    if detectors and MIRROR_ONNX.is_file():  # the shipped default on a CPU (load_default_detector)
        detectors["yolo (onnx) + mirror filter (onnx)"] = FilteredDetector(OnnxDetector(DETECTOR_ONNX),
                                                                           load_mirror_filter(MIRROR_ONNX))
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
    if args.temporal_trials > 0:
        results["temporal_filter"] = temporal_gain(decoders["cnn (onnx)"], args.temporal_trials, args.seed)
    atomic_write_text(args.out, json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
