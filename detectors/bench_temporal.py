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
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from detectors.bench_sweeps import NOMINAL, focal_px

if TYPE_CHECKING:
    from detectors.bench import DetectorSpec

DISTANCES = (0.5, 1.0, 1.25, 1.5, 2.0, 3.0)
QUICK_DISTANCES = (1.0, 4.0)
SPEEDS = (0.0, 0.25, 0.5)
QUICK_SPEEDS = (0.0, 0.5)
MAX_FRAMES = 12
QUICK_MAX_FRAMES = 6
FILTER_K = 5
EXPOSURE_MS = 10.0
LATENCY_S = 0.5
TRIALS_PER_SAMPLES = 4
"""A cell runs `samples // 4` trials (at least 2)."""
TRIAL_SEED_OFFSET = 1_000_000
"""Trial `t` draws from `sample_seed(seed, 1_000_000 + t)`: streams apart from the sweep samples'."""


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
        probs = decoder.predict_proba(crop_tower(s.rgb, box, decoder.geometry))[0]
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


@dataclass(frozen=True)
class CellTask:
    """One (distance, speed) cell of the temporal sweep (picklable: sent to worker processes)."""

    distance_m: float
    speed_mps: float
    trials: int
    max_frames: int
    fps: float
    seed: int
    decoder: object
    detector: DetectorSpec | None
    identity: dict
    out: Path


def run_cell(task: CellTask) -> dict:
    """Run every trial of one cell, write its file, return its document."""
    import time

    from datasets.seeds import sample_seed
    from detectors.bench import worker_state
    from detectors.bench_store import PointStore

    state = worker_state((task.decoder,), task.detector)
    decoder = state["decoders"][task.decoder.name]
    start = time.perf_counter()
    blur = task.speed_mps * EXPOSURE_MS * 1e-3 * focal_px() / task.distance_m
    point = replace(NOMINAL, distance_m=task.distance_m, blur_px=round(blur, 4))
    filtered, single = [], []
    for t in range(task.trials):
        rng = np.random.default_rng(sample_seed(task.seed, TRIAL_SEED_OFFSET + t))
        f, s = run_trial(state["scene"], decoder, state["detector"], point, task.fps, task.max_frames,
                         task.speed_mps, rng)
        filtered.append(f)
        single.append(s)
    cell = {"distance_m": task.distance_m, "speed_mps": task.speed_mps, "blur_px": blur,
            "filtered": summarise(filtered, task.max_frames, task.fps),
            "single_frame": summarise(single, task.max_frames, task.fps),
            "frames": {"filtered": filtered, "single_frame": single}}
    return PointStore(task.out, "temporal").save(task.identity, [cell], time.perf_counter() - start)


def run_temporal(config, decoders, detector, detector_sha: str = "") -> dict:
    """The temporal sweep of a bench run (see the module docstring); cells run in parallel and resume.

    Args:
        config: the `BenchConfig` (quick, samples, seed, fps, workers, progress).
        decoders: the `DecoderSpec`s; the channel decoder is the one timed.
        detector: the `DetectorSpec`, or None for true boxes; detector_sha: its hash.

    Returns:
        JSON-ready dict: settings and one cell per (distance, speed).
    """
    from detectors.bench import generator_versions, run_tasks
    from detectors.bench_store import PointStore, identity_hash

    spec = next(d for d in decoders if d.name == config.channel_name)
    distances = QUICK_DISTANCES if config.quick else DISTANCES
    speeds = QUICK_SPEEDS if config.quick else SPEEDS
    max_frames = QUICK_MAX_FRAMES if config.quick else MAX_FRAMES
    trials = max(2, config.n_samples // TRIALS_PER_SAMPLES)
    store = PointStore(config.out, "temporal")
    store.remove_temp_files()
    versions = generator_versions()
    docs, tasks = {}, []
    for d in distances:
        for v in speeds:
            identity = {"temporal": 1, "distance_m": d, "speed_mps": v, "trials": trials, "max_frames": max_frames,
                        "fps": config.fps, "filter_k": FILTER_K, "exposure_ms": EXPOSURE_MS, "seed": config.seed,
                        "decoder": {"name": spec.name, "sha256": spec.sha256}, "detector": detector_sha or None,
                        "versions": versions}
            doc = store.load(identity_hash(identity))
            if doc is not None:
                docs[(d, v)] = doc
            else:
                tasks.append(CellTask(d, v, trials, max_frames, config.fps, config.seed, spec, detector, identity,
                                      config.out))
    for doc in run_tasks(tasks, run_cell, config.workers, "temporal cells", config.progress):
        docs[(doc["identity"]["distance_m"], doc["identity"]["speed_mps"])] = doc
    cells = [docs[(d, v)]["samples"][0] for d in distances for v in speeds]
    return {"decoder": spec.name, "end_to_end": detector is not None, "fps": config.fps, "filter_k": FILTER_K,
            "exposure_ms": EXPOSURE_MS, "max_frames": max_frames, "trials": trials, "latency_s": LATENCY_S,
            "cells": cells, "cells_rendered": len(tasks),
            "sum_cell_seconds": float(sum(docs[(d, v)]["seconds"] for d in distances for v in speeds))}
