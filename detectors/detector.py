"""The object detector: ultralytics YOLO (torch, for training and the lab) and ONNX Runtime (the robot).

Both implementations take full camera frames (uint8 RGB) and return `Detection`s in
pixels of the frame. ultralytics `.pt` files are pickles: they are loaded only from the
shipped path or a path the user names; weights that travel should be `.onnx`.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import sys
import tempfile
import zipfile
from abc import ABC, abstractmethod
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from detectors.onnx_session import open_session, store_weights_half
from detectors.types import Detection, ImageError
from ledcomm.errors import ConfigError, DatasetError, OutputError, WeightsError, require_file
from ledcomm.values import is_real
from sim_render.classes import CLASS_NAMES

DEFAULT_IMGSZ = 320
NMS_IOU = 0.7
MAX_DETECTIONS = 300
LETTERBOX_FILL = 114
MIN_FRAME_PX = 8
"""The smallest frame side the detector takes, pixels."""


def prepare_frames(frames) -> list[np.ndarray]:
    """Check camera frames: uint8 RGB (H, W, 3), one array, a batch (N, H, W, 3) or a list.

    Raises:
        ImageError: wrong dtype, grayscale, not 3 channels, or empty.
    """
    if frames is None:
        raise ImageError("frames: got None; give an (H, W, 3) uint8 RGB frame, a batch or a list of them")
    if isinstance(frames, np.ndarray) and frames.ndim == 4:
        items = list(frames)
    elif isinstance(frames, np.ndarray):
        items = [frames]
    else:
        items = list(frames)
    out = []
    for i, f in enumerate(items):
        f = np.asarray(f)
        if f.ndim == 2 or (f.ndim == 3 and f.shape[2] == 1):
            raise ImageError(f"frame {i} is grayscale (shape {f.shape}): the detector needs RGB (H, W, 3)")
        if f.ndim != 3 or f.shape[2] != 3:
            raise ImageError(f"frame {i} must be (H, W, 3) uint8 RGB, got shape {f.shape}")
        if f.dtype != np.uint8:
            raise ImageError(f"frame {i} must be uint8 RGB (0..255), got dtype {f.dtype}")
        if f.shape[0] < MIN_FRAME_PX or f.shape[1] < MIN_FRAME_PX:
            raise ImageError(f"frame {i} is empty or too small ({f.shape[1]}x{f.shape[0]}; at least "
                             f"{MIN_FRAME_PX}x{MIN_FRAME_PX})")
        out.append(np.ascontiguousarray(f))
    return out


def prepare_frame(frame) -> np.ndarray:
    """Check one camera frame: uint8 RGB (H, W, 3), as `prepare_frames` checks each of a batch.

    Raises:
        ImageError: a batch, wrong dtype, grayscale, not 3 channels, or empty.
    """
    frame = np.asarray(frame)
    if frame.ndim == 4:
        raise ImageError(f"one frame (H, W, 3) expected, got a batch of shape {frame.shape}")
    return prepare_frames(frame)[0]


def check_onnx_output(source: Path, out: Path | None, what: str) -> Path:
    """The file an ONNX export is to write (`out`, or None: the `.onnx` beside `source`), checked before the
    work: an `.onnx` that is not its source weights.

    Raises:
        OutputError: `out` does not end in `.onnx`, is the source itself, or cannot be written
            (`ledcomm.atomic.check_output_file`).
    """
    from ledcomm.atomic import check_output_file

    out = check_output_file(Path(source).with_suffix(".onnx") if out is None else Path(out), what, (".onnx",))
    if out.resolve() == Path(source).resolve():
        raise OutputError(f"{what} {out} is the weights being exported; give another .onnx file")
    return out


class Detector(ABC):
    """Frames in, boxes out."""

    imgsz: int = DEFAULT_IMGSZ

    @abstractmethod
    def _detect(self, frames: list[np.ndarray], conf: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per checked frame: boxes (K, 4) xyxy px, scores (K,), classes (K,) int."""

    def detect_arrays(self, frames, conf: float = 0.25) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Raw per-frame arrays (boxes (K, 4) xyxy px, scores (K,), classes (K,)), for scoring.

        Args:
            frames: uint8 RGB (H, W, 3), (N, H, W, 3) or a list of frames.
            conf: lowest confidence kept, in [0, 1].
        """
        if not (is_real(conf) and 0.0 <= conf <= 1.0):
            raise ConfigError(f"detector conf {conf!r}: must be a number in [0, 1]")
        checked = prepare_frames(frames)
        return self._detect(checked, conf) if checked else []

    def detect(self, frames, conf: float = 0.25) -> list[list[Detection]]:
        """`Detection`s per frame (see `detect_arrays`)."""
        out = []
        for boxes, scores, classes in self.detect_arrays(frames, conf):
            dets = []
            for b, s, c in zip(boxes, scores, classes, strict=True):
                if b[2] > b[0] and b[3] > b[1]:
                    dets.append(Detection(int(c), tuple(float(v) for v in b), float(min(max(s, 0.0), 1.0))))
            out.append(dets)
        return out


def check_imgsz(imgsz) -> int:
    """`imgsz` when it is a network input size YOLO takes: an int, a multiple of 32 in 32..1280.

    Raises:
        ConfigError: anything else.
    """
    if isinstance(imgsz, bool) or not isinstance(imgsz, int) or imgsz % 32 or not 32 <= imgsz <= 1280:
        raise ConfigError(f"imgsz {imgsz!r}: must be a multiple of 32 in 32..1280")
    return imgsz


def _check_pt(path: Path) -> Path:
    path = require_file(path, "detector weights")
    if not zipfile.is_zipfile(path):
        raise WeightsError(f"detector weights {path} are truncated or not an ultralytics checkpoint (.pt zip)")
    return path


class UltralyticsDetector(Detector):
    """ultralytics YOLO from a `.pt` checkpoint (a pickle: only from paths the user names or the shipped one).

    `imgsz`: the longer side frames are scaled to (None: the size the checkpoint was trained at).
    """

    def __init__(self, path: Path, imgsz: int | None = None, device: str | None = None) -> None:
        from detectors.yolo_env import import_ultralytics

        if imgsz is not None:
            check_imgsz(imgsz)
        path = _check_pt(path)
        import_ultralytics()
        from ultralytics import YOLO

        try:
            self.model = YOLO(str(path), task="detect")
        except Exception as err:  # ultralytics raises many types for a foreign or broken checkpoint
            raise WeightsError(f"detector weights {path} cannot be loaded: {str(err).splitlines()[0]}") from None
        names = tuple(self.model.names[i] for i in sorted(self.model.names))
        if names != CLASS_NAMES:
            raise WeightsError(f"detector {path} has classes {names}; expected {CLASS_NAMES}")
        if imgsz is None:  # the size it was trained at: ultralytics keeps it of the training arguments
            try:
                imgsz = check_imgsz(self.model.overrides.get("imgsz"))
            except ConfigError:  # none kept, or one of a checkpoint not made by train-detector
                imgsz = DEFAULT_IMGSZ
        self.imgsz = imgsz
        self.device = device or _default_device()
        self.path = path

    def _detect(self, frames, conf):
        bgr = [f[:, :, ::-1] for f in frames]
        results = self.model.predict(
            bgr, imgsz=self.imgsz, conf=conf, iou=NMS_IOU, max_det=MAX_DETECTIONS, device=self.device, verbose=False
        )
        out = []
        for r in results:
            b = r.boxes
            out.append((b.xyxy.cpu().numpy().astype(np.float64), b.conf.cpu().numpy().astype(np.float64),
                        b.cls.cpu().numpy().astype(np.int64)))
        return out


def letterbox(frame: np.ndarray, imgsz: int, stride: int | None = None
              ) -> tuple[np.ndarray, float, tuple[float, float]]:
    """Resize keeping the aspect ratio and pad (grey 114), as ultralytics does.

    Args:
        imgsz: the longer side after resizing.
        stride: None pads to imgsz × imgsz; a stride pads only up to a multiple of it (the
            "minimal rectangle" ultralytics uses for `.pt` models: 320×240 → 320×256).

    Returns:
        the padded image uint8, scale (new / old), (pad_x, pad_y) in pixels.
    """
    import cv2

    h, w = frame.shape[:2]
    r = min(imgsz / h, imgsz / w)
    nw, nh = max(1, round(w * r)), max(1, round(h * r))  # a 8 x 20000 strip keeps a row, not none
    dw, dh = imgsz - nw, imgsz - nh
    if stride:
        dw, dh = dw % stride, dh % stride
    dw, dh = dw / 2, dh / 2
    img = cv2.resize(frame, (nw, nh), interpolation=cv2.INTER_LINEAR) if (nw, nh) != (w, h) else frame
    top, bottom = round(dh - 0.1), round(dh + 0.1)
    left, right = round(dw - 0.1), round(dw + 0.1)
    img = cv2.copyMakeBorder(img, top, bottom, left, right, cv2.BORDER_CONSTANT, value=(LETTERBOX_FILL,) * 3)
    return img, r, (left, top)


def nms(boxes: np.ndarray, scores: np.ndarray, iou: float) -> np.ndarray:
    """Greedy non-maximum suppression; indices kept, best first."""
    order = np.argsort(-scores, kind="stable")
    keep = []
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    while order.size:
        i = order[0]
        keep.append(i)
        rest = order[1:]
        xx1 = np.maximum(boxes[i, 0], boxes[rest, 0])
        yy1 = np.maximum(boxes[i, 1], boxes[rest, 1])
        xx2 = np.minimum(boxes[i, 2], boxes[rest, 2])
        yy2 = np.minimum(boxes[i, 3], boxes[rest, 3])
        inter = np.clip(xx2 - xx1, 0, None) * np.clip(yy2 - yy1, 0, None)
        overlap = inter / np.maximum(area[i] + area[rest] - inter, 1e-12)
        order = rest[overlap <= iou]
    return np.array(keep, dtype=np.int64)


def postprocess(raw: np.ndarray, conf: float, scale: float, pad: tuple[float, float], shape: tuple[int, int]):
    """YOLO head output (4 + classes, anchors) → boxes (K, 4) xyxy in frame pixels, scores, classes.

    Class-aware NMS (boxes offset per class), like ultralytics' default.
    """
    pred = raw.T  # (anchors, 4 + nc)
    cls_scores = pred[:, 4:]
    classes = cls_scores.argmax(axis=1)
    scores = cls_scores[np.arange(len(pred)), classes]
    keep = scores >= conf
    pred, classes, scores = pred[keep], classes[keep], scores[keep]
    cx, cy, w, h = pred[:, 0], pred[:, 1], pred[:, 2], pred[:, 3]
    boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1).astype(np.float64)
    if len(boxes):
        offset = classes[:, None].astype(np.float64) * 7680.0
        kept = nms(boxes + offset, scores, NMS_IOU)[:MAX_DETECTIONS]
        boxes, scores, classes = boxes[kept], scores[kept], classes[kept]
    boxes[:, [0, 2]] = (boxes[:, [0, 2]] - pad[0]) / scale
    boxes[:, [1, 3]] = (boxes[:, [1, 3]] - pad[1]) / scale
    boxes[:, [0, 2]] = boxes[:, [0, 2]].clip(0, shape[1])
    boxes[:, [1, 3]] = boxes[:, [1, 3]].clip(0, shape[0])
    return boxes, scores.astype(np.float64), classes.astype(np.int64)


class OnnxDetector(Detector):
    """YOLO exported to ONNX, run by ONNX Runtime with our own letterbox and NMS (no torch).

    An export with free height and width (`export_detector_onnx` writes those) gets each
    frame padded only to the next multiple of the stride, as ultralytics does for `.pt`
    models (320×240 runs at 320×256, a fifth less work than 320×320); a fixed-size export
    gets square frames.

    `imgsz`: the longer side frames are scaled to (None: the export's own, the size it was trained
    at); a fixed-size export runs at its size only.
    """

    def __init__(self, path: Path, threads: int | None = None, imgsz: int | None = None) -> None:
        if imgsz is not None:
            check_imgsz(imgsz)
        path = Path(path)
        self.session = open_session(path, "ONNX detector", threads)
        inp = self.session.get_inputs()[0]
        self.input_name = inp.name
        meta = self.session.get_modelmeta().custom_metadata_map
        if isinstance(inp.shape[2], int):
            self.imgsz, self.stride = int(inp.shape[2]), None
            if imgsz not in (None, self.imgsz):
                raise ConfigError(f"ONNX detector {path} is a fixed-size export: it runs at imgsz {self.imgsz} only, "
                                  f"not {imgsz}")
        else:
            self.imgsz = _meta_int(meta.get("imgsz"), DEFAULT_IMGSZ) if imgsz is None else imgsz
            self.stride = _meta_int(meta.get("stride"), 32)
        out_shape = self.session.get_outputs()[0].shape
        if len(out_shape) != 3 or out_shape[1] != 4 + len(CLASS_NAMES):
            raise WeightsError(f"ONNX detector {path} output {out_shape} is not a {len(CLASS_NAMES)}-class YOLO head")
        names = _meta_names(meta.get("names"))
        if names is not None and names != CLASS_NAMES:  # another model's five classes: the .pt path refuses it too
            raise WeightsError(f"ONNX detector {path} has classes {names}; expected {CLASS_NAMES}")
        self.path = path

    def letterbox(self, frame: np.ndarray) -> tuple[np.ndarray, float, tuple[float, float]]:
        """The frame as this network takes it (see the class docstring), scale and pad."""
        return letterbox(frame, self.imgsz, self.stride)

    def _heads(self, images: list[np.ndarray]) -> np.ndarray:
        """Head outputs (N, 4 + classes, anchors) of letterboxed images of one size, run as one batch
        (the same as one by one: each image's sums are its own)."""
        x = np.ascontiguousarray(np.stack(images).transpose(0, 3, 1, 2), dtype=np.float32)
        x /= 255.0
        heads = self.session.run(None, {self.input_name: x})[0]
        if not np.isfinite(heads).all():  # NaN scores pass no threshold: the detector would see nothing, silently
            raise WeightsError(f"ONNX detector {self.path} gave NaN or infinite outputs: its weights are broken")
        return heads

    def raw(self, frame: np.ndarray) -> tuple[np.ndarray, float, tuple[float, float]]:
        """Head output (4 + classes, anchors) for one frame, with its letterbox scale and pad."""
        img, scale, pad = self.letterbox(frame)
        return self._heads([img])[0], scale, pad

    def _detect(self, frames, conf):
        """Frames of one size run as one batch."""
        boxed = [self.letterbox(f) for f in frames]
        out: list = [None] * len(frames)
        sizes: dict[tuple[int, ...], list[int]] = {}
        for i, (img, _, _) in enumerate(boxed):
            sizes.setdefault(img.shape, []).append(i)
        for members in sizes.values():
            heads = self._heads([boxed[i][0] for i in members])
            for i, head in zip(members, heads, strict=True):
                _, scale, pad = boxed[i]
                out[i] = postprocess(head, conf, scale, pad, frames[i].shape[:2])
        return out


def _meta_names(text: str | None) -> tuple[str, ...] | None:
    """The class names of an ultralytics export's `names` metadata ("{0: 'robot', 1: 'rat', ...}"), in index
    order; None when it has none or they do not parse (a literal, read with `ast.literal_eval`: no code runs)."""
    import ast

    try:
        names = ast.literal_eval(text) if text else None
    except (ValueError, SyntaxError, RecursionError, MemoryError):
        return None
    if not isinstance(names, dict) or not all(isinstance(k, int) for k in names):
        return None
    return tuple(str(names[k]) for k in sorted(names))


def _meta_int(text: str | None, default: int) -> int:
    """The largest number of an ultralytics metadata value ("32", "[256, 320]"), or `default`."""
    numbers = [int(v) for v in re.findall(r"\d+", text or "")]
    return max(numbers) if numbers else default


def _default_device() -> str:
    import torch

    return "0" if torch.cuda.is_available() else "cpu"


def load_detector(path: Path, imgsz: int | None = None, device: str | None = None,
                  threads: int | None = None) -> Detector:
    """A detector from `.pt` (ultralytics, torch) or `.onnx` (ONNX Runtime).

    Args:
        imgsz: the longer side frames are scaled to before the network (None: the size the
            weights were trained at). A larger size finds more small objects and takes longer.
        threads: ONNX Runtime intra-op threads (None: its default, one per core).

    Raises:
        WeightsError: unknown suffix, missing, truncated or foreign file.
        ConfigError: a bad `imgsz`, or one a fixed-size ONNX export cannot run at.
    """
    path = Path(path)
    if path.suffix == ".onnx":
        return OnnxDetector(path, threads, imgsz)
    if path.suffix == ".pt":
        return UltralyticsDetector(path, imgsz=imgsz, device=device)
    raise WeightsError(f"detector weights {path}: expected a .pt (ultralytics) or .onnx file")


def combined_data_yaml(folders: Sequence[Path], out: Path) -> Path:
    """Write one ultralytics `data.yaml` whose splits list the image folders of several datasets.

    Raises:
        DatasetError: a folder is not a consistent YOLO dataset (see `datasets.yolo.check_yolo_folder`).
    """
    import yaml

    from datasets.layout import DatasetLayout
    from datasets.manifest import verify_if_finished
    from datasets.yolo import check_yolo_folder

    layouts = []
    for folder in folders:
        layout = DatasetLayout(Path(folder))
        if not verify_if_finished(layout.root):  # a finished dataset: every file as its card lists it, and no other
            check_yolo_folder(layout.root)
        layouts.append(layout)
    text = yaml.safe_dump({
        "path": str(layouts[0].root),
        "train": [str(lay.images("train")) for lay in layouts],
        "val": [str(lay.images("val")) for lay in layouts],
        "names": dict(enumerate(CLASS_NAMES)),
    }, sort_keys=False)
    out = Path(out)
    out.write_text(text)
    return out


def train_detector(
    data: Path | Sequence[Path],
    out: Path,
    *,
    imgsz: int = DEFAULT_IMGSZ,
    epochs: int = 30,
    batch: int = 32,
    seed: int = 0,
    workers: int | None = None,
    device: str | None = None,
    patience: int = 20,
    time_hours: float | None = None,
    init: Path | None = None,
    threads: int | None = None,
) -> Path:
    """Train YOLO11n from scratch (`yolo11n.yaml`, no pretrained weights), or continue an earlier stage, offline.

    Training runs in a folder beside `out` (`.NAME-train/`); only a finished run's best
    checkpoint replaces `out` (atomically), so a failed run never overwrites good weights.
    A killed run resumes from its last epoch when called again with the same settings
    (other settings start afresh); the folder is removed when the run has finished.

    Args:
        data: dataset folder(s) holding `data.yaml` (see `datasets.yolo.check_yolo_folder`);
            several folders (e.g. a nominal and a hard set) are trained on together.
        out: target `.pt` file.
        imgsz: training and inference size in pixels (multiple of 32).
        epochs: epochs (>= 1). batch: batch size. seed: training seed.
        workers: data-loader processes; None: 2 on a GPU, none on a CPU (the images are loaded in the
            main process, between the steps: on 2 cores faster than loader processes beside the
            training's threads, BENCHMARKS.md "Detector training on a CPU"). device: `cpu`, `0`, ...;
            default: the GPU when present.
        patience: early-stopping patience in epochs.
        time_hours: train for this long instead (ultralytics fits the epoch count and the
            learning-rate schedule to the time after the first epoch); None: `epochs`.
        init: a checkpoint of an earlier run of this function to continue from (a second
            training stage, without warm-up: ultralytics' warm-up starts the biases at a
            learning rate of 0.1, which would undo the earlier stage); None: random weights
            from `yolo11n.yaml`. It is an ultralytics pickle, so only a path the user names.
        threads: torch threads of CPU training (None: every core this process may use; ultralytics
            alone would take one fewer). Speed only: not part of the settings a resume compares
            (nor is `workers`).

    Returns:
        `out`.

    Raises:
        DatasetError: the dataset is missing or malformed.
        ConfigError: bad imgsz / epochs.
    """
    from datasets.io import atomic_write_json
    from detectors.devices import ultralytics_device
    from detectors.yolo_env import import_ultralytics
    from ledcomm.atomic import check_output_file

    check_imgsz(imgsz)
    if epochs < 1:
        raise ConfigError(f"epochs {epochs}: must be >= 1")
    if time_hours is not None and not time_hours > 0:
        raise ConfigError(f"time_hours {time_hours}: must be > 0")
    if threads is not None and threads < 1:
        raise ConfigError(f"threads {threads}: must be >= 1")
    if workers is not None and workers < 0:
        raise ConfigError(f"workers {workers}: must be >= 0")
    folders = [Path(data)] if isinstance(data, (str, Path)) else [Path(d) for d in data]
    if not folders:
        raise DatasetError("train_detector needs at least one dataset folder")
    out = Path(out).absolute()  # ultralytics puts a relative project under its own runs folder
    if out.suffix != ".pt":
        raise ConfigError(f"detector output {out}: must end in .pt (ultralytics format)")
    check_output_file(out, "detector output")
    device = ultralytics_device(device)
    if workers is None:
        workers = 0 if device == "cpu" else 2
    _check_training_folders(folders)
    import_ultralytics()
    import torch
    from ultralytics import YOLO

    if init is not None:
        if Path(init).suffix != ".pt":
            raise ConfigError(f"--init {init}: training continues from an ultralytics .pt checkpoint")
        UltralyticsDetector(Path(init))  # a foreign or broken checkpoint is named before the training starts
    if (note := busy_machine_note(threads, device)) is not None:  # every input checked: the training starts
        print(f"train-detector: warning: {note}", file=sys.stderr)
    start = str(Path(init)) if init is not None else False  # ultralytics' `pretrained`: weights or none
    settings = {"data": [str(f.absolute()) for f in folders], "imgsz": imgsz, "epochs": epochs, "batch": batch,
                "seed": seed, "patience": patience, "time_hours": time_hours, "init": start or None}
    work = out.with_name(f".{out.stem}-train")
    last = work / "run" / "weights" / "last.pt"
    threads_before = torch.get_num_threads()  # ultralytics' device selection sets them for the process
    try:
        model = None
        earlier = _read_json(work / "settings.json") if last.is_file() else None
        if earlier == settings:
            model = _resume(last, device, workers, threads)
        elif earlier is not None:  # a killed run of other settings: say what it loses
            differ = sorted(k for k in settings.keys() | earlier.keys() if settings.get(k) != earlier.get(k))
            print(f"train-detector: {work} holds a killed run of other settings (differs in: {', '.join(differ)}); "
                  "starting afresh", file=sys.stderr)
        if model is None:
            shutil.rmtree(work, ignore_errors=True)
            work.mkdir(parents=True)
            atomic_write_json(work / "settings.json", settings)
            data_yaml = combined_data_yaml(folders, work / "data.yaml")
            model = YOLO("yolo11n.yaml", task="detect")
            _cpu_training(model, device, threads, workers)
            model.train(
                data=str(data_yaml),
                epochs=epochs,
                imgsz=imgsz,
                batch=batch,
                device=device,
                workers=workers,
                seed=seed,
                deterministic=True,
                pretrained=start,
                amp=False,
                plots=False,
                patience=patience,
                time=time_hours,
                **({"warmup_epochs": 0.0, "warmup_bias_lr": 0.0} if init is not None else {}),
                project=str(work),
                name="run",
                exist_ok=True,
                verbose=False,
            )
    finally:
        torch.set_num_threads(threads_before)
    best = work / "run" / "weights" / "best.pt"
    if not best.is_file():
        raise DatasetError(f"training on {', '.join(map(str, folders))} produced no checkpoint")
    staged = out.with_name(f".{out.name}.tmp{os.getpid()}")
    shutil.copyfile(best, staged)
    os.replace(staged, out)
    results = work / "run" / "results.csv"
    if results.is_file():
        staged = out.with_name(f".{out.stem}.results.csv.tmp{os.getpid()}")
        shutil.copyfile(results, staged)
        os.replace(staged, out.with_suffix(".results.csv"))
    shutil.rmtree(work, ignore_errors=True)
    return out


BUSY_LOAD = 0.75
"""Load average (over a minute) from which a machine counts as busy with other jobs."""


def busy_machine_note(threads: int | None, device: str) -> str | None:
    """A warning when CPU training is about to take every core (`threads` None) of a machine other jobs
    keep busy: beside them, torch threads on every core train slower than one thread (BENCHMARKS.md,
    "Detector training on a CPU"); None otherwise. The default stays every core, so that a command
    trains on the same threads however busy the machine is.

    Args:
        threads: the torch threads asked for (None: every core).
        device: ultralytics' device, `cpu` or a GPU's index.
    """
    from ledcomm.cores import available_cores

    if threads is not None or device != "cpu":
        return None
    cores, load = available_cores(), os.getloadavg()[0]
    if cores < 2 or load < BUSY_LOAD:
        return None
    return (f"the machine is busy (load {load:.1f} on {cores} cores): beside other jobs, training on every core "
            f"is slower than on one (0.62x measured on 2 cores with one of them taken); --threads 1 avoids it")


def _cpu_training(model, device: str, threads: int | None, workers: int) -> None:
    """Train on `threads` torch threads (None: every core) and `workers` loader processes on a CPU.

    For CPU training ultralytics calls `torch.set_num_threads(cpu_count - 1)` in its device
    selection (one thread on a 2-core machine) and sets `workers = 0`, whatever was asked. These
    callbacks set both as asked after that selection, before the loaders are built, and the
    threads again at each epoch (its validator selects the device too).
    """
    if device != "cpu":
        return
    import torch

    from ledcomm.cores import available_cores

    count = threads or available_cores()

    def setup(trainer) -> None:
        torch.set_num_threads(count)
        trainer.args.workers = workers

    def each_epoch(_trainer) -> None:
        torch.set_num_threads(count)

    model.add_callback("on_pretrain_routine_start", setup)
    model.add_callback("on_train_epoch_start", each_epoch)


def _check_training_folders(folders: list[Path]) -> None:
    """Each folder a consistent YOLO dataset with images in both splits (ultralytics needs a validation split)."""
    from datasets.yolo import check_yolo_folder

    for folder in folders:
        images = check_yolo_folder(folder).images
        empty = [split for split in ("train", "val") if not images.get(split)]
        if empty:
            raise DatasetError(f"{folder}: no {' and no '.join(empty)} images; the detector trains on train and "
                               "validates on val (render more images, or a smaller --split)")


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _resume(last: Path, device: str, workers: int, threads: int | None):
    """Go on with a killed `train_detector` run from its `last.pt`; the model, or None if nothing is left to resume
    (a `last.pt` the kill left half-written, too: ultralytics writes it in place).

    ultralytics' own resume. A run that trains for `time_hours` fits its total epoch count
    (and the learning-rate schedule) to the whole budget again after the first resumed
    epoch, from the resumed epochs' mean time, so the run as a whole takes about the time
    asked for. The checkpoint is this function's own file in the run folder beside `out`.
    """
    import sys

    from ultralytics import YOLO

    try:
        model = YOLO(str(last))
    except Exception as err:  # noqa: BLE001 - killed while ultralytics wrote it (in place): nothing to resume
        print(f"train-detector: the killed run's {last.name} is damaged ({type(err).__name__}); starting afresh",
              file=sys.stderr)
        return None
    if (getattr(model, "ckpt", None) or {}).get("epoch", 0) == -1:  # ultralytics' mark of a finished run
        best = last.parent / "best.pt"
        try:  # killed while it validated or published: take its best (unless the kill cut it short)
            UltralyticsDetector(best)
        except (WeightsError, OSError) as err:
            print(f"train-detector: the killed run had finished but its {best.name} is damaged ({err}); "
                  "starting afresh", file=sys.stderr)
            return None
        print("train-detector: the killed run had finished training; taking its best checkpoint", file=sys.stderr)
        return model
    print(f"train-detector: resuming {last}", file=sys.stderr)
    _cpu_training(model, device, threads, workers)
    try:
        model.train(resume=True, device=device, workers=workers)
    except (AssertionError, FileNotFoundError) as err:  # finished before it was killed, or nothing usable
        print(f"train-detector: nothing to resume ({err}); taking the run's best checkpoint", file=sys.stderr)
        if not (last.parent / "best.pt").is_file():
            return None
    return model


def export_detector_onnx(pt: Path, out: Path | None = None, imgsz: int = DEFAULT_IMGSZ, atol: float = 1e-3,
                         check_frames: Sequence[np.ndarray] | None = None, half_weights: bool = False) -> Path:
    """Export an ultralytics checkpoint to ONNX (free frame size, longer side `imgsz`) and check it matches torch.

    The check feeds the same letterboxed frames to the torch network and to ONNX Runtime and
    compares the raw head outputs (boxes in pixels, class scores).

    Args:
        out: the `.onnx` to write (default: beside `pt`); never `pt` itself.
        half_weights: store the weights as float16 (see `store_weights_half`; ~5 MB instead
            of ~10 MB for yolo11n); the tolerance is then 10 × `atol`.

    Raises:
        OutputError: `out` is not an `.onnx` file, or is `pt` (refused before any work).
        WeightsError: outputs differ by more than `atol` (scores) / `atol × imgsz` (box pixels).
    """
    import torch

    out = check_onnx_output(pt, out, "detector ONNX export")
    det = UltralyticsDetector(pt, imgsz=imgsz, device="cpu")
    with tempfile.TemporaryDirectory(prefix=".export-", dir=out.parent if out.parent.exists() else None) as tmp:
        staged_pt = Path(tmp) / "model.pt"
        shutil.copyfile(det.path, staged_pt)
        from ultralytics import YOLO

        exported = YOLO(str(staged_pt), task="detect").export(
            format="onnx", imgsz=imgsz, dynamic=True, simplify=True, opset=17, device="cpu", verbose=False
        )
        out.parent.mkdir(parents=True, exist_ok=True)
        staged = out.with_name(f".{out.name}.tmp{os.getpid()}")
        shutil.copyfile(exported, staged)
        if half_weights:
            store_weights_half(staged)
            atol *= 10
        os.replace(staged, out)
    onnx_det = OnnxDetector(out)
    if check_frames is None:
        rng = np.random.default_rng(0)
        check_frames = [rng.integers(0, 256, size=(240, 320, 3), dtype=np.uint8) for _ in range(2)]
    net = det.model.model.float().eval()
    for frame in check_frames:
        raw, _, _ = onnx_det.raw(frame)
        img, _, _ = onnx_det.letterbox(frame)
        x = torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1)[None])).float() / 255.0
        with torch.inference_mode():
            ref = net(x)
        ref = (ref[0] if isinstance(ref, (list, tuple)) else ref)[0].numpy()
        box_diff = float(np.abs(ref[:4] - raw[:4]).max())
        score_diff = float(np.abs(ref[4:] - raw[4:]).max())
        if box_diff > atol * imgsz or score_diff > atol:
            raise WeightsError(f"ONNX detector {out} differs from torch: boxes by {box_diff:.3g} px, "
                               f"scores by {score_diff:.3g}")
    return out
