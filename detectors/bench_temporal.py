"""Frames (and seconds) until a neighbour's message is read, with the temporal filter: the frame-rate question.

A trial is one neighbour showing one message while it passes the camera across the line
of sight at a relative speed `v`, at distance `d`: frame `n` (camera rate `fps`) shows it
`v·n/fps` further along, motion-blurred by `v · exposure · fx / d` pixels (exposure
`EXPOSURE_MS`), each frame with fresh sensor noise. Every frame's tower (the detected box
when a detector runs, else the true box) is read by the decoder and fed to
`detectors.perception.TemporalFilter` (vote over the last `FILTER_K` frames); the trial
records the first frame at which the vote decodes to the true message, and the first
frame at which a single frame alone does (no filter). Trials that never read it within
`MAX_FRAMES` are censored there: reported as "not read", never as a time.

Figures per (distance, speed): P(read within n frames) for n = 1..MAX_FRAMES, the median
and 90th-percentile frames (None when under half / 90 % of the trials read it), and those
in seconds at `fps`; plus `fps_for_latency`: the camera rate that reads 90 % of
neighbours within `LATENCY_S`, n90 / LATENCY_S (the per-frame motion changes with the
rate, so this holds near the rate the sweep ran at).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from detectors.bench_sweeps import NOMINAL, focal_px

DISTANCES = (0.5, 1.0, 2.0, 3.0, 4.0, 5.0)
QUICK_DISTANCES = (1.0, 4.0)
SPEEDS = (0.0, 0.25, 0.5)
QUICK_SPEEDS = (0.0, 0.5)
MAX_FRAMES = 15
QUICK_MAX_FRAMES = 6
FILTER_K = 5
EXPOSURE_MS = 10.0
LATENCY_S = 0.5


def _first_correct(reads: Sequence[bool]) -> int | None:
    return next((n + 1 for n, ok in enumerate(reads) if ok), None)


def run_trial(scene, decoder, detector, point, fps: float, max_frames: int, speed: float,
              rng: np.random.Generator) -> tuple[int | None, int | None]:
    """One trial: frames until the filtered read and the single-frame read first give the true message.

    Returns:
        (frames with the filter, frames without), each None when not read within `max_frames`.
    """
    from datasets.crops import crop_tower
    from detectors.perception import TemporalFilter
    from detectors.scoring import box_iou
    from ledcomm.codec import decode, encode, random_message
    from ledcomm.errors import DecodeError
    from sim_render.classes import LED_TOWER

    message = random_message(rng)
    frame = encode(message)
    heading = float(rng.uniform(0.0, 2.0 * math.pi))
    travel = speed * max_frames / fps
    filt = TemporalFilter(k=FILTER_K)
    voted_ok, single_ok = [], []

    def reads(probs: np.ndarray) -> bool:
        try:
            return decode(tuple(int(s) for s in probs.argmax(axis=-1))) == message
        except DecodeError:
            return False

    for n in range(max_frames):
        s = scene.render(point, rng, frame=frame, heading=heading, lateral_m=-travel / 2 + speed * n / fps)
        box = s.box
        if box is not None and detector is not None:
            boxes, _, classes = detector.detect_arrays([s.rgb], conf=0.25)[0]
            towers = boxes[classes == LED_TOWER]
            iou = box_iou(towers, np.array([box]))[:, 0] if len(towers) else np.zeros(0)
            box = tuple(float(v) for v in towers[int(np.argmax(iou))]) if len(iou) and iou.max() >= 0.5 else None
        if box is None:
            filt.update([], [])
            voted_ok.append(False)
            single_ok.append(False)
            continue
        probs = decoder.predict_proba(crop_tower(s.rgb, box))[0]
        _, voted = filt.update([box], [probs])
        voted_ok.append(reads(voted[0]))
        single_ok.append(reads(probs))
        if voted_ok[-1] and any(single_ok):
            break
    return _first_correct(voted_ok), _first_correct(single_ok)


def summarise(frames: Sequence[int | None], max_frames: int, fps: float) -> dict:
    """Read-time figures of one cell's trials (None = not read within `max_frames`)."""
    n = len(frames)
    read = np.array([f for f in frames if f is not None], dtype=np.float64)
    within = [float(np.sum(read <= k) / n) if n else 0.0 for k in range(1, max_frames + 1)]

    def quantile(q: float) -> int | None:
        need = math.ceil(q * n)
        if n == 0 or len(read) < need:
            return None
        return int(np.sort(read)[need - 1])

    median, n90 = quantile(0.5), quantile(0.9)
    return {
        "trials": n,
        "read": int(len(read)),
        "p_read_within": within,
        "median_frames": median,
        "p90_frames": n90,
        "median_seconds": None if median is None else median / fps,
        "p90_seconds": None if n90 is None else n90 / fps,
        "fps_for_latency": None if n90 is None else n90 / LATENCY_S,
    }


def run_temporal(config, decoders, detector) -> dict:
    """The temporal sweep of a bench run (see the module docstring).

    Args:
        config: the `BenchConfig` (quick, samples, seed, fps, progress).
        decoders: the `DecoderSpec`s; the channel decoder is the one timed.
        detector: detector weights, or None for true boxes.

    Returns:
        JSON-ready dict: settings and one cell per (distance, speed).
    """
    from datasets.seeds import sample_seed
    from detectors.bench import _worker_init
    from detectors.bench_scene import BenchScene
    from detectors.shipped import load_decoder

    _worker_init()
    spec = next(d for d in decoders if d.name == config.channel_name)
    decoder = load_decoder(spec.name, weights=spec.weights)
    det = None
    if detector is not None:
        from detectors.detector import load_detector

        det = load_detector(detector)
    distances = QUICK_DISTANCES if config.quick else DISTANCES
    speeds = QUICK_SPEEDS if config.quick else SPEEDS
    max_frames = QUICK_MAX_FRAMES if config.quick else MAX_FRAMES
    trials = max(2, config.n_samples // 4)
    cells = []
    grid = [(d, v) for d in distances for v in speeds]
    iterator = grid
    if config.progress:
        import sys

        from tqdm import tqdm

        iterator = tqdm(grid, desc="temporal cells", file=sys.stderr, unit="cell", dynamic_ncols=True)
    with BenchScene() as scene:
        for d, v in iterator:
            blur = v * EXPOSURE_MS * 1e-3 * focal_px() / d
            point = replace(NOMINAL, distance_m=d, blur_px=round(blur, 4))
            filtered, single = [], []
            for t in range(trials):
                rng = np.random.default_rng(sample_seed(config.seed, 1_000_000 + t))
                f, s = run_trial(scene, decoder, det, point, config.fps, max_frames, v, rng)
                filtered.append(f)
                single.append(s)
            cells.append({"distance_m": d, "speed_mps": v, "blur_px": blur,
                          "filtered": summarise(filtered, max_frames, config.fps),
                          "single_frame": summarise(single, max_frames, config.fps),
                          "frames": {"filtered": filtered, "single_frame": single}})
    return {"decoder": spec.name, "end_to_end": detector is not None, "fps": config.fps, "filter_k": FILTER_K,
            "exposure_ms": EXPOSURE_MS, "max_frames": max_frames, "trials": trials, "latency_s": LATENCY_S,
            "cells": cells}
