"""The signal robustness bench (`ledcomm bench`): controlled sweeps, figures, report, channel model.

`run_bench(BenchConfig(...))` renders every scene point of the selected sweeps
(`detectors.bench_sweeps`) with N seeded samples each (`detectors.bench_scene`), reads
each sample's tower with every decoder on the true box and — when a detector runs — on
the detected box, and writes one file per point (`detectors.bench_store`; a rerun resumes).
It then computes every figure with its 95 % interval (`detectors.bench_metrics`), the
temporal "frames until read" curves (`detectors.bench_temporal`), fits and checks the
channel model (`detectors.bench_channel`), and writes `results.json`, `summary.md`,
`channel.json` and the plots (`detectors.bench_report`, `detectors.bench_plots`).

Sample `i` of every point is drawn from the same seed (`datasets.seeds.sample_seed(seed,
i)`): the points of a sweep see the same messages, headings and noise streams (common
random numbers), so differences along a curve come from the factor, not from the draw.
"""

from __future__ import annotations

import math
import multiprocessing
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from datasets.io import sha256_file
from detectors.bench_metrics import row_string
from detectors.bench_store import PointStore, identity_hash
from detectors.bench_sweeps import NOMINAL, ScenePoint, SweepEntry, check_names, distinct_points, plan_sweeps
from ledcomm.atomic import output_folder, refuse_others_files
from ledcomm.errors import ConfigError, WeightsError, require_file

BENCH_VERSION = 3
"""Bumped whenever `run_point`'s per-sample records change (invalidates stored points).
3: rows are read as `Perception` reads them (`DecoderOutput.read`: a row under `MIN_ROW_CONFIDENCE` is
not visible), so the channel model measures the rule the camera loop decodes with."""

QUICK_SAMPLES = 8
FULL_SAMPLES = 100
EXAMPLE_CROPS = 6
"""True-box crops kept per point for the example figures."""

DETECTION_CONF = 0.25
IOU_FOUND = 0.5
"""A tower counts as detected when a led_tower box with confidence >= 0.25 overlaps its true box with IoU >= 0.5."""


@dataclass(frozen=True)
class DecoderSpec:
    """A decoder to bench: its name and weights (None: shipped / none needed).

    Attributes:
        name: `cnn`, `vgg16` or `classical`.
        weights: weights or thresholds file, or None.
        sha256: hash of the weights file ("" when none).
    """

    name: str
    weights: Path | None
    sha256: str = ""

    def to_json(self) -> dict:
        return {"name": self.name, "weights": None if self.weights is None else str(self.weights),
                "sha256": self.sha256}


@dataclass(frozen=True)
class DetectorSpec:
    """The detector a bench reads boxes with: its weights and the mirror-image filter behind them.

    Attributes:
        weights: detector weights (.pt / .onnx).
        mirror: mirror-image filter weights (.safetensors / .onnx), or None for the bare detector.
        imgsz: the detector's input size; None: the size its weights were trained at.
    """

    weights: Path
    mirror: Path | None = None
    imgsz: int | None = None

    def load(self):
        """The detector (a `detectors.mirror_filter.FilteredDetector` when a filter stands behind it)."""
        from detectors.shipped import load_default_detector

        return load_default_detector(self.weights, mirror_filter=self.mirror, imgsz=self.imgsz)

    def __str__(self) -> str:
        size = "" if self.imgsz is None else f" at imgsz {self.imgsz}"
        return f"{self.weights}{size}" + ("" if self.mirror is None else f" + mirror filter {self.mirror}")


@dataclass(frozen=True)
class BenchConfig:
    """What one `ledcomm bench` run does.

    Attributes:
        out: output directory.
        quick: use the `--quick` sweeps and sample count.
        decoders: decoder names; None: `cnn`, `classical`, plus every decoder given weights.
        weights: decoder name → weights path (`vgg16` needs one; `cnn` defaults to the shipped).
        detector: detector weights (.pt / .onnx); None: the shipped one.
        mirror_filter: the mirror-image filter behind the detector, as
            `detectors.shipped.load_default_detector` takes it (default "shipped": the shipped filter
            behind the shipped detector, as camera mode reads towers; none behind other weights).
        detector_imgsz: the detector's input size; None: the size its weights were trained at.
        end_to_end: run the detector (False: decoders on true boxes only, no recall figures).
        factors: factor and grid names; None: all.
        samples: samples per point (>= 1); None: 8 with `quick`, 100 otherwise.
        workers: processes rendering points in parallel (>= 1).
        seed: seed of every sample (>= 0).
        channel_decoder: decoder the channel model describes; None: `cnn` if benched, else the first.
        temporal: run the temporal sweep ("frames until read").
        fps: camera rate the temporal figures are converted to seconds at (> 0).
        check_draws: frames sampled per point when checking the channel model (>= 1).
        progress: show progress bars on stderr.
    """

    out: Path
    quick: bool = False
    decoders: tuple[str, ...] | None = None
    weights: dict[str, Path] = field(default_factory=dict)
    detector: Path | None = None
    mirror_filter: str | Path | None = "shipped"
    detector_imgsz: int | None = None
    end_to_end: bool = True
    factors: tuple[str, ...] | None = None
    samples: int | None = None
    workers: int = 1
    seed: int = 0
    channel_decoder: str | None = None
    temporal: bool = True
    fps: float = 30.0
    check_draws: int = 2000
    progress: bool = True

    def __post_init__(self) -> None:
        from detectors.led_decoder import DECODER_NAMES

        object.__setattr__(self, "out", Path(self.out))
        for name in self.weights:
            if name not in DECODER_NAMES:
                raise ConfigError(f"weights: unknown decoder {name!r}; allowed: {', '.join(DECODER_NAMES)}")
        if self.decoders is not None:
            names = tuple(dict.fromkeys(self.decoders))
            if not names:
                raise ConfigError("decoders: give at least one decoder")
            unknown = [n for n in names if n not in DECODER_NAMES]
            if unknown:
                raise ConfigError(f"unknown decoder(s) {', '.join(unknown)}; allowed: {', '.join(DECODER_NAMES)}")
            extra = [n for n in self.weights if n not in names]
            if extra:
                raise ConfigError(f"weights given for {', '.join(extra)}, which is not in decoders "
                                  f"({', '.join(names)})")
            object.__setattr__(self, "decoders", names)
        object.__setattr__(self, "factors", check_names(self.factors))
        for name, value, low in (("samples", self.samples, 1), ("workers", self.workers, 1), ("seed", self.seed, 0),
                                 ("check_draws", self.check_draws, 1)):
            if value is None and name == "samples":
                continue
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ConfigError(f"{name}: must be an integer >= {low}, got {value!r}")
        if not (isinstance(self.fps, (int, float)) and math.isfinite(self.fps) and self.fps > 0):
            raise ConfigError(f"fps: must be a number > 0, got {self.fps!r}")
        if self.detector_imgsz is not None:
            from detectors.detector import check_imgsz

            if not self.end_to_end:
                raise ConfigError("detector_imgsz: the bench runs no detector (end_to_end is off)")
            check_imgsz(self.detector_imgsz)

    @property
    def decoder_names(self) -> tuple[str, ...]:
        """The decoders benched, in order."""
        if self.decoders is not None:
            return self.decoders
        return tuple(dict.fromkeys(("cnn", "classical", *self.weights)))

    @property
    def n_samples(self) -> int:
        """Samples per point."""
        return self.samples if self.samples is not None else (QUICK_SAMPLES if self.quick else FULL_SAMPLES)

    @property
    def channel_name(self) -> str:
        """The decoder the channel model describes."""
        if self.channel_decoder is not None:
            return self.channel_decoder
        return "cnn" if "cnn" in self.decoder_names else self.decoder_names[0]

    def to_json(self) -> dict:
        return {
            "quick": self.quick, "decoders": list(self.decoder_names),
            "weights": {k: str(v) for k, v in self.weights.items()},
            "detector": None if self.detector is None else str(self.detector),
            "mirror_filter": None if self.mirror_filter is None else str(self.mirror_filter),
            "detector_imgsz": self.detector_imgsz, "end_to_end": self.end_to_end,
            "factors": list(self.factors), "samples": self.n_samples, "seed": self.seed,
            "channel_decoder": self.channel_name, "temporal": self.temporal, "fps": self.fps,
            "check_draws": self.check_draws,
        }  # fmt: skip


def resolve_decoders(config: BenchConfig) -> list[DecoderSpec]:
    """Check every decoder can be built (weights present and valid) and hash its weights.

    Raises:
        WeightsError: missing or bad weights (vgg16 without `--weights vgg16=PATH`, shipped cnn absent).
    """
    from detectors.shipped import CNN_WEIGHTS, load_decoder

    specs = []
    for name in config.decoder_names:
        weights = config.weights.get(name)
        if weights is None and name == "vgg16":
            raise WeightsError("decoder vgg16 has no shipped weights: pass --weights vgg16=PATH.safetensors")
        if weights is None and name == "cnn":
            if not CNN_WEIGHTS.is_file():
                raise WeightsError(f"shipped cnn weights {CNN_WEIGHTS} not found: pass --weights cnn=PATH or "
                                   "bench other decoders (--decoders classical)")
            weights = CNN_WEIGHTS
        if weights is not None:
            require_file(weights, f"{name} weights")
        load_decoder(name, weights=weights)
        specs.append(DecoderSpec(name, None if weights is None else Path(weights),
                                 "" if weights is None else sha256_file(Path(weights))))
    if config.channel_name not in config.decoder_names:
        raise ConfigError(f"channel decoder {config.channel_name!r} is not benched ({', '.join(config.decoder_names)})")
    return specs


def resolve_detector(config: BenchConfig) -> tuple[DetectorSpec | None, str]:
    """The detector to use (None when `end_to_end` is off) and a key of its weights, input size (when one is
    asked for) and filter.

    Raises:
        WeightsError: no detector weights (the message says how to bench without one), or bad ones.
    """
    if not config.end_to_end:
        return None, ""
    from detectors.shipped import DETECTOR_ONNX, DETECTOR_PT, MIRROR_ONNX, MIRROR_WEIGHTS, SHIPPED

    path, mirror = config.detector, config.mirror_filter
    if path is None:
        path = next((p for p in (DETECTOR_PT, DETECTOR_ONNX) if p.is_file()), None)
        if path is None:
            raise WeightsError(f"shipped detector {DETECTOR_PT} not found: pass --detector PATH, or --no-detector "
                               "to bench the decoders on true tower boxes only")
        if mirror == SHIPPED:
            mirror = MIRROR_WEIGHTS if path == DETECTOR_PT else MIRROR_ONNX  # the detector's runtime
    if mirror == SHIPPED:
        mirror = None
    spec = DetectorSpec(Path(path), None if mirror is None else Path(mirror), config.detector_imgsz)
    require_file(spec.weights, "detector weights")
    spec.load()  # a missing or bad filter is named here, before any work
    sha = sha256_file(spec.weights) + ("" if spec.imgsz is None else f"+imgsz:{spec.imgsz}")
    return spec, sha if spec.mirror is None else f"{sha}+mirror:{sha256_file(spec.mirror)}"


READER_SOURCES: tuple[str, ...] = ("bench_scene.py", "led_decoder.py", "classical.py", "cnn.py", "network_decoder.py",
                                   "detector.py")
"""detectors/ sources that decide what a bench point reads (the renderer's are in `source_sha256`; this module's
`run_point` is covered by `BENCH_VERSION`, so that editing the report code here keeps stored points)."""


def reader_digest() -> str:
    """SHA-256 over `READER_SOURCES` (name + bytes): stored points of older scene or decoder code are not reused."""
    import hashlib

    digest = hashlib.sha256()
    folder = Path(__file__).resolve().parent
    for name in READER_SOURCES:
        digest.update(f"detectors/{name}\n".encode())
        digest.update((folder / name).read_bytes())
    return digest.hexdigest()


def generator_versions() -> dict[str, str]:
    """Versions of what changes the bench's pixels and reads (library versions and source digests)."""
    from datasets.generate import generator_versions as render_versions

    out = dict(render_versions())
    out["reader_sha256"] = reader_digest()
    try:
        import torch

        out["torch"] = torch.__version__
    except ImportError:  # pragma: no cover - the onnx-only install
        out["torch"] = "missing"
    out["bench"] = str(BENCH_VERSION)
    return out


@dataclass(frozen=True)
class PointTask:
    """One scene point to render and read (picklable: sent to worker processes)."""

    point: ScenePoint
    identity: dict
    samples: int
    seed: int
    decoders: tuple[DecoderSpec, ...]
    detector: DetectorSpec | None
    out: Path


_STATE: dict = {}
"""Per-process cache: the bench scene, loaded decoders and detector (built on first use)."""


def worker_state(decoders: Sequence[DecoderSpec], detector: DetectorSpec | None) -> dict:
    """This process's bench scene, decoders and detector, built on first use and kept for later tasks."""
    from detectors.bench_scene import BenchScene
    from detectors.shipped import load_decoder

    key = (tuple((d.name, str(d.weights)) for d in decoders), str(detector))
    if _STATE.get("key") != key:
        if "scene" not in _STATE:
            _STATE["scene"] = BenchScene()
        _STATE["decoders"] = {d.name: load_decoder(d.name, weights=d.weights) for d in decoders}
        _STATE["detector"] = None if detector is None else detector.load()
        _STATE["key"] = key
    return _STATE


def run_tasks(tasks: Sequence, fn, workers: int, desc: str, progress: bool):
    """Yield `fn(task)` for every task, in this process (workers = 1) or a spawn pool, with a progress bar."""
    if not tasks:
        return
    if workers == 1:
        worker_init()
        yield from _progress((fn(t) for t in tasks), len(tasks), desc, progress)
        return
    context = multiprocessing.get_context("spawn")
    with context.Pool(processes=min(workers, len(tasks)), initializer=_pool_worker_init) as pool:
        yield from _progress(pool.imap_unordered(fn, tasks, chunksize=1), len(tasks), desc, progress)


def _pool_worker_init() -> None:
    from ledcomm.cores import worker_process_init

    worker_process_init()
    worker_init()


def worker_init() -> None:
    """One thread per process for OpenCV and torch (points run in parallel instead)."""
    import cv2

    cv2.setNumThreads(1)
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass


def _fooled(tower_boxes: np.ndarray, true_box: list[float] | None, reflected_box) -> bool:
    """A led_tower detection sits on the target's mirror image (IoU >= 0.5) and not on the real tower (IoU < 0.5)."""
    from detectors.scoring import box_iou

    if not len(tower_boxes):
        return False
    on_mirror = box_iou(tower_boxes, np.array([reflected_box]))[:, 0] >= IOU_FOUND
    if true_box is not None:
        on_mirror &= box_iou(tower_boxes, np.array([true_box]))[:, 0] < IOU_FOUND
    return bool(on_mirror.any())


class _CropCutter:
    """Tower crops of (frame, box) pairs, cut once per crop geometry (decoders may differ in theirs)."""

    def __init__(self, frames: list[np.ndarray], boxes: list) -> None:
        self.frames, self.boxes, self.cut = frames, boxes, {}

    def __call__(self, geometry) -> np.ndarray:
        from datasets.crops import crop_tower

        if geometry not in self.cut:
            crops = [crop_tower(f, b, geometry) for f, b in zip(self.frames, self.boxes, strict=True)]
            empty = np.zeros((0, geometry.height, geometry.width, 3), np.uint8)
            self.cut[geometry] = np.stack(crops) if crops else empty
        return self.cut[geometry]


def run_point(task: PointTask) -> dict:
    """Render and read every sample of one point, write its file, return its document."""
    from datasets.seeds import sample_seed
    from detectors.scoring import box_iou
    from ledcomm.atomic import atomic_write_bytes
    from sim_render.classes import LED_TOWER

    state = worker_state(task.decoders, task.detector)
    scene = state["scene"]
    start = time.perf_counter()
    records, true_boxes, crop_owner, frames, reflected = [], [], [], [], []
    for i in range(task.samples):
        seed = sample_seed(task.seed, i)
        s = scene.render(task.point, np.random.default_rng(seed))
        in_view = s.box is not None
        records.append({
            "i": i, "seed": seed, "shown": row_string(s.frame.symbols), "truth": row_string(s.truth),
            "height_px": round(s.height_px, 3), "in_view": in_view,
            "box": None if s.box is None else [round(v, 2) for v in s.box],
            "conditions": {"distance_m": task.point.distance_m, "bearing_deg": task.point.bearing_deg,
                           "elevation_deg": task.point.elevation_deg, "ambient": task.point.ambient,
                           "occlusion": round(s.occlusion, 4), "reflection": 1.0 if s.reflection else 0.0},
            "pred": {}, "det": {"found": False, "iou": 0.0, "conf": 0.0}, "e2e": {},
        })  # fmt: skip
        if in_view:
            true_boxes.append(s.box)
            crop_owner.append(i)
        frames.append(s.rgb)
        reflected.append(s.reflected_box)
    blank = row_string([6] * 8)
    cut = _CropCutter([frames[i] for i in crop_owner], true_boxes)
    for name, decoder in state["decoders"].items():
        crops = cut(decoder.geometry)
        symbols = decoder.decode(crops).read() if len(crops) else np.zeros((0, 8), np.int64)
        for r in records:
            r["pred"][name] = blank
        for i, sym in zip(crop_owner, symbols, strict=True):
            records[i]["pred"][name] = row_string(sym)
    detector = state["detector"]
    if detector is not None:
        e2e_boxes, e2e_owner = [], []
        for start_i in range(0, len(frames), 16):
            batch = frames[start_i : start_i + 16]
            for j, (boxes, scores, classes) in enumerate(detector.detect_arrays(batch, conf=DETECTION_CONF)):
                i = start_i + j
                rec = records[i]
                towers = classes == LED_TOWER
                if reflected[i] is not None:
                    rec["det"]["reflection_fp"] = _fooled(boxes[towers], rec["box"], reflected[i])
                if not rec["in_view"] or not towers.any():
                    continue
                iou = box_iou(boxes[towers], np.array([rec["box"]]))[:, 0]
                k = int(np.argmax(iou))
                if iou[k] >= IOU_FOUND:
                    box = boxes[towers][k]
                    rec["det"].update(found=True, iou=round(float(iou[k]), 4), conf=round(float(scores[towers][k]), 4))
                    e2e_boxes.append(tuple(float(v) for v in box))
                    e2e_owner.append(i)
        cut_e2e = _CropCutter([frames[i] for i in e2e_owner], e2e_boxes)
        for name, decoder in state["decoders"].items():
            crops = cut_e2e(decoder.geometry)
            symbols = decoder.decode(crops).read() if len(crops) else np.zeros((0, 8), np.int64)
            for i, sym in zip(e2e_owner, symbols, strict=True):
                records[i]["e2e"][name] = row_string(sym)
    seconds = time.perf_counter() - start
    digest = identity_hash(task.identity)
    example = None
    if true_boxes:
        import cv2

        from datasets.crops import DEFAULT_GEOMETRY

        geometry = next((d.geometry for d in state["decoders"].values()), DEFAULT_GEOMETRY)
        strip = np.concatenate(list(cut(geometry)[:EXAMPLE_CROPS]), axis=1)
        ok, png = cv2.imencode(".png", strip[:, :, ::-1])
        if ok:
            example = f"crops/{digest[:24]}.png"
            atomic_write_bytes(task.out / example, png.tobytes())
    return PointStore(task.out).save(task.identity, records, seconds, {"example": example})


def point_identity(point: ScenePoint, config: BenchConfig, decoders: Sequence[DecoderSpec], detector_sha: str,
                   versions: dict) -> dict:
    """Everything that decides a point's stored content (hashed for resume)."""
    return {
        "bench_version": BENCH_VERSION,
        "point": point.to_json(),
        "samples": config.n_samples,
        "seed": config.seed,
        "decoders": [{"name": d.name, "sha256": d.sha256} for d in decoders],
        "detector": detector_sha or None,
        "versions": versions,
    }


def _progress(iterable, total: int, desc: str, enabled: bool):
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, file=sys.stderr, unit="pt", dynamic_ncols=True)


def render_points(points: Sequence[ScenePoint], config: BenchConfig, decoders: Sequence[DecoderSpec],
                  detector: DetectorSpec | None, detector_sha: str) -> tuple[dict[ScenePoint, dict], dict]:
    """Render every point not already stored; returns the documents per point and timing figures."""
    store = PointStore(config.out)
    store.remove_temp_files()
    versions = generator_versions()
    docs: dict[ScenePoint, dict] = {}
    tasks = []
    for p in points:
        identity = point_identity(p, config, decoders, detector_sha, versions)
        doc = store.load(identity_hash(identity))
        if doc is not None:
            docs[p] = doc
        else:
            tasks.append(PointTask(p, identity, config.n_samples, config.seed, tuple(decoders), detector, config.out))
    start = time.perf_counter()
    for doc in run_tasks(tasks, run_point, config.workers, "bench points", config.progress):
        docs[ScenePoint.from_json(doc["identity"]["point"])] = doc
    wall = time.perf_counter() - start
    point_seconds = [docs[p]["seconds"] for p in points]  # as stored: a resumed run keeps the cost of each point
    timing = {
        "points": len(points), "points_rendered": len(tasks), "points_reused": len(points) - len(tasks),
        "wall_seconds": wall, "workers": config.workers,
        "sum_point_seconds": float(np.sum(point_seconds)),
        "mean_point_seconds": float(np.mean(point_seconds)),
        "mean_sample_seconds": float(np.mean(point_seconds) / config.n_samples),
    }  # fmt: skip
    return docs, timing


@dataclass(frozen=True)
class BenchResult:
    """What `run_bench` produced.

    Attributes:
        out: the output directory.
        results: the `results.json` document.
        files: paths of everything written (results, summary, channel model, plots).
    """

    out: Path
    results: dict
    files: tuple[Path, ...]


def plan(config: BenchConfig) -> tuple[list[SweepEntry], list[ScenePoint]]:
    """The sweep entries of a run and the distinct scene points to render (the nominal point always included)."""
    entries = plan_sweeps(config.factors, config.quick)
    points = distinct_points(entries)
    if NOMINAL not in points:
        points.insert(0, NOMINAL)
    return entries, points


def run_bench(config: BenchConfig) -> BenchResult:
    """Run (or resume) a bench and write every output; see the module docstring.

    Raises:
        ConfigError, WeightsError, OutputError: bad selections, missing weights or an output folder that
            cannot be written, before any rendering.
    """
    from detectors.bench_report import write_outputs

    decoders = resolve_decoders(config)
    detector, detector_sha = resolve_detector(config)
    entries, points = plan(config)
    refuse_others_files(config.out, "bench output folder", ours="points")  # a bench's stored points: resume
    with output_folder(config.out, "bench output folder"):  # kept if any point was stored (a resume needs it)
        started = time.perf_counter()
        docs, timing = render_points(points, config, decoders, detector, detector_sha)
        temporal = None
        if config.temporal:
            from detectors.bench_temporal import run_temporal

            temporal = run_temporal(config, decoders, detector, detector_sha)
        timing["total_seconds"] = time.perf_counter() - started
        results, files = write_outputs(config, entries, docs, decoders, detector, detector_sha, timing, temporal)
    return BenchResult(config.out, results, tuple(files))


def default_workers() -> int:
    """A sensible `--workers` default: the CPUs this process may use, at most 4."""
    from ledcomm.cores import available_cores

    return min(4, available_cores())
