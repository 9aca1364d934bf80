"""A second look at robot and LED-tower boxes: a robot, or its mirror image in a glossy wall?

The detector fires on some reflections of robots in glossy walls (4.1 % of the reflected robots
of the hard evaluation renders) and is as sure of many of them as of real robots, so no
confidence threshold separates them (`benchmarks/detector_threshold.py`). A `MirrorFilter` is
a small CNN trained on a detector's own robot and led_tower boxes in renders, each labelled
real or mirror image from the renders' ground truth (`mirror_labels`); it looks at each box
cut with a margin and scaled to a small square, and boxes it takes for mirror images with
probability >= `tau` are dropped (`MirrorFilter.keep`, `FilteredDetector`).

Weights: safetensors (torch; the config inside, in the metadata) or ONNX (`export_mirror_onnx`; ONNX
Runtime, no torch), with a JSON config beside them (`x.safetensors` / `x.onnx` → `x.json`).

`ledcomm train-mirror-filter` trains one. The shipped one (`detectors/weights/mirror.*`) stands behind
the shipped detector by default (`detectors.shipped.load_default_detector`), so the pipeline,
camera mode, `ledcomm evaluate` and `ledcomm bench` see filtered boxes (`benchmarks/reflection_filter.py` measured
the trade-off).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from detectors.decoder_config import config_path
from detectors.detector import Detector, check_onnx_output, prepare_frame
from detectors.types import is_box, overlaps_frame
from ledcomm.atomic import atomic_path, atomic_write_bytes, atomic_write_text
from ledcomm.errors import ConfigError, OutputError, WeightsError, reject_unknown, require_file
from ledcomm.values import is_integer, is_real
from sim_render.classes import LED_TOWER, ROBOT

FORMAT = "ledcomm-mirror-filter"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class MirrorFilterConfig:
    """How boxes are cut and judged.

    Attributes:
        size: crop side, pixels.
        margin: context around a box, a share of its width and height on each side.
        min_score: boxes scoring below this are neither learned from nor judged (they cannot
            fool a pipeline that keeps 0.25 and up).
        tau: a box is dropped when its mirror-image probability is at least this.
        width: channels of the first conv stage (doubling twice).
    """

    size: int = 32
    margin: float = 0.2
    min_score: float = 0.05
    tau: float = 0.5
    width: int = 16

    def __post_init__(self) -> None:
        if not is_integer(self.size) or not 8 <= self.size <= 256 or self.size % 8:
            raise ConfigError(f"mirror filter size {self.size!r}: a multiple of 8 in 8..256")
        if not is_real(self.margin) or not 0.0 <= self.margin <= 2.0:
            raise ConfigError(f"mirror filter margin {self.margin!r} out of [0, 2]")
        for name in ("min_score", "tau"):
            value = getattr(self, name)
            if not is_real(value) or not 0.0 <= value <= 1.0:  # a bool is no threshold
                raise ConfigError(f"mirror filter {name} {value!r} out of [0, 1]")
        if not is_integer(self.width) or not 1 <= self.width <= 256:
            raise ConfigError(f"mirror filter width {self.width!r} out of 1..256")


def box_crops(frame: np.ndarray, boxes: np.ndarray, classes: np.ndarray, config: MirrorFilterConfig) -> np.ndarray:
    """float32 (K, 4, size, size): each box with its margin, scaled; RGB in [0, 1] and a plane that is 1 for towers."""
    import cv2

    h, w = frame.shape[:2]
    out = np.zeros((len(boxes), 4, config.size, config.size), np.float32)
    for k, ((x0, y0, x1, y1), cls) in enumerate(zip(np.asarray(boxes).reshape(-1, 4), classes, strict=True)):
        mx, my = config.margin * (x1 - x0), config.margin * (y1 - y0)
        a, b = int(max(0, np.floor(x0 - mx))), int(max(0, np.floor(y0 - my)))
        c, d = int(min(w, np.ceil(x1 + mx))), int(min(h, np.ceil(y1 + my)))
        if c - a >= 1 and d - b >= 1:
            patch = cv2.resize(frame[b:d, a:c], (config.size, config.size), interpolation=cv2.INTER_AREA)
            out[k, :3] = patch.transpose(2, 0, 1) / 255.0
        out[k, 3] = float(cls == LED_TOWER)
    return out


def judged(classes: np.ndarray, scores: np.ndarray, config: MirrorFilterConfig) -> np.ndarray:
    """bool (K,): the boxes a filter looks at (robots and towers scoring at least `min_score`)."""
    classes, scores = np.asarray(classes), np.asarray(scores)
    return ((classes == ROBOT) | (classes == LED_TOWER)) & (scores >= config.min_score)


def mirror_labels(boxes: np.ndarray, classes: np.ndarray, truth) -> np.ndarray:
    """Per box: 0 real (IoU >= 0.5 with a real object of its class), 1 mirror image (IoU >= 0.5 with
    a reflected robot or tower, < 0.5 with every real object), -1 neither.

    Args:
        truth: the image's `detectors.scoring.ImageTruth`.
    """
    from detectors.scoring import IOU_MATCH, box_iou

    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    out = np.full(len(boxes), -1, np.int64)
    if not len(boxes):
        return out
    real = box_iou(boxes, truth.boxes) if len(truth.boxes) else np.zeros((len(boxes), 0))
    for k, cls in enumerate(classes):
        same = real[k][truth.classes == cls]
        mirrored = np.asarray(truth.reflected_towers if cls == LED_TOWER else truth.reflected_robots).reshape(-1, 4)
        if same.size and same.max() >= IOU_MATCH:
            out[k] = 0
        elif (len(mirrored) and box_iou(boxes[k:k + 1], mirrored).max() >= IOU_MATCH
              and (not real.shape[1] or real[k].max() < IOU_MATCH)):
            out[k] = 1
    return out


def build_net(config: MirrorFilterConfig):
    """Three conv stages (each halving the crop), global average pooling, two logits (real, mirror image)."""
    import torch.nn as nn

    def stage(i, o):
        return nn.Sequential(nn.Conv2d(i, o, 3, padding=1, bias=False), nn.BatchNorm2d(o), nn.ReLU(), nn.MaxPool2d(2))

    w = config.width
    return nn.Sequential(stage(4, w), stage(w, 2 * w), stage(2 * w, 4 * w), nn.AdaptiveAvgPool2d(1), nn.Flatten(),
                         nn.Linear(4 * w, 2))


class MirrorFilter:
    """A trained filter (torch, CPU); `path`: the file it came from, if any."""

    def __init__(self, net, config: MirrorFilterConfig, path: Path | None = None) -> None:
        self.net = net.eval()
        self.config = config
        self.path = path

    def logits(self, crops: np.ndarray) -> np.ndarray:
        """(K, 2) logits (real, mirror image) of crops from `box_crops`."""
        import torch

        with torch.no_grad():
            return self.net(torch.from_numpy(np.ascontiguousarray(crops, np.float32))).numpy()

    def crop_probability(self, crops: np.ndarray) -> np.ndarray:
        """(K,) probability that each crop (from `box_crops`) shows a mirror image."""
        if not len(crops):
            return np.zeros(0)
        z = self.logits(crops).astype(np.float64)
        if not np.isfinite(z).all():  # a NaN would compare as "not a mirror image" nowhere: every box dropped
            raise WeightsError("the mirror filter gave NaN or infinite logits: its weights are broken")
        z -= z.max(axis=1, keepdims=True)
        e = np.exp(z)
        return e[:, 1] / e.sum(axis=1)

    def probability(self, frame: np.ndarray, boxes: np.ndarray, classes: np.ndarray) -> np.ndarray:
        """(K,) probability that each box of `frame` is a mirror image.

        Args:
            frame: uint8 RGB (H, W, 3).
            boxes: (K, 4) xyxy pixels, finite, x1 < x2, y1 < y2, each at least partly inside the frame.
            classes: (K,) class indices.

        Raises:
            ImageError: the frame is not uint8 RGB (`detectors.detector.prepare_frame`).
            ConfigError: a box is malformed or outside the frame, or classes do not match the boxes.
        """
        frame = prepare_frame(frame)
        h, w = frame.shape[:2]
        boxes, classes = np.asarray(boxes, np.float64), np.asarray(classes)
        if boxes.size == 0:
            boxes = boxes.reshape(0, 4)
        if boxes.ndim != 2 or boxes.shape[1] != 4:
            raise ConfigError(f"mirror filter boxes of shape {boxes.shape}: (K, 4) xyxy pixels expected")
        if classes.shape != (len(boxes),):
            raise ConfigError(f"mirror filter classes of shape {classes.shape} for {len(boxes)} boxes: one class each")
        for k, box in enumerate(boxes.tolist()):
            if not (is_box(box) and overlaps_frame(box, w, h)):
                raise ConfigError(f"mirror filter box {k} {box}: must be finite, x1 < x2, y1 < y2, and at least "
                                  f"partly inside the {w}x{h} frame")
        return self.crop_probability(box_crops(frame, boxes, classes, self.config))

    def keep(self, frames: list[np.ndarray], found: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> list:
        """Per frame, bool (K,): the boxes to keep of its (boxes, scores, classes): all but the judged ones
        with mirror probability >= the config's `tau` (the crops of all frames judged in one batch)."""
        looks = [judged(classes, scores, self.config) for _, scores, classes in found]
        crops = [box_crops(frame, boxes[look], classes[look], self.config)
                 for frame, (boxes, _, classes), look in zip(frames, found, looks, strict=True)]
        probs = self.crop_probability(np.concatenate(crops)) if crops else np.zeros(0)
        out, start = [], 0
        for look, c in zip(looks, crops, strict=True):
            keep = np.ones(len(look), dtype=bool)
            keep[look] = probs[start:start + len(c)] < self.config.tau
            out.append(keep)
            start += len(c)
        return out

    def save(self, path: Path) -> Path:
        """Weights to `path` (safetensors, the config in its metadata: the file alone is always whole) and
        the config beside it (for people and the ONNX export), each written atomically."""
        from detectors.safetensors_io import state_bytes

        path = Path(path)
        if path.suffix.lower() != ".safetensors":  # x.json: the config would overwrite the weights just written
            raise OutputError(f"mirror filter weights {path}: must end in .safetensors")
        doc = _config_doc(self.config)
        atomic_write_bytes(path, state_bytes(self.net.state_dict(), {"config": json.dumps(doc, sort_keys=True)}))
        atomic_write_text(config_path(path), json.dumps(doc, indent=2) + "\n")
        return path


class OnnxMirrorFilter(MirrorFilter):
    """The same filter exported to ONNX, run by ONNX Runtime (no torch: the robot's path)."""

    def __init__(self, path: Path, config: MirrorFilterConfig, threads: int | None = None) -> None:
        from detectors.onnx_session import open_session

        self.path = Path(path)
        size = config.size
        self.session = open_session(self.path, "ONNX mirror filter", threads, shapes=((4, size, size), (2,)))
        self.net = None
        self.config = config

    def logits(self, crops: np.ndarray) -> np.ndarray:
        """(K, 2) logits (real, mirror image) of crops from `box_crops`."""
        return self.session.run(None, {"crops": np.ascontiguousarray(crops, np.float32)})[0]

    def save(self, path: Path) -> Path:
        raise WeightsError("an ONNX mirror filter is saved by export_mirror_onnx from its safetensors")


def export_mirror_onnx(weights: Path, out: Path | None = None, atol: float = 1e-4) -> Path:
    """Export a safetensors filter to ONNX (dynamic batch) and check it matches torch.

    Args:
        weights: `NAME.safetensors`.
        out: the `.onnx` (default: beside the weights; never the weights themselves); its config JSON is
            written beside it.
        atol: largest allowed difference of the logits on 32 seeded random crops.

    Raises:
        OutputError: `out` is not an `.onnx` file, or is `weights` (refused before any work).
        WeightsError: the export disagrees with torch by more than `atol`.
    """
    import warnings

    import torch

    out = check_onnx_output(weights, out, "mirror filter ONNX export")
    flt = load_mirror_filter(weights)
    size = flt.config.size
    crops = np.random.default_rng(0).random((32, 4, size, size), dtype=np.float32)
    with atomic_path(out, suffix=".tmp.onnx") as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(flt.net, (torch.zeros(2, 4, size, size),), str(tmp), input_names=["crops"],
                              output_names=["logits"], dynamic_axes={"crops": {0: "batch"}, "logits": {0: "batch"}},
                              opset_version=17, dynamo=False)
        ref = flt.logits(crops)
        got = OnnxMirrorFilter(tmp, flt.config).logits(crops)
        diff = float(np.abs(ref - got).max())
        if diff > atol:
            raise WeightsError(f"ONNX export of {weights} disagrees with torch: logits differ by {diff:.2e}")
    if config_path(out) != config_path(weights):  # the config inside the weights, not whatever JSON sits beside them
        atomic_write_text(config_path(out), json.dumps(_config_doc(flt.config), indent=2) + "\n")
    return out


def _config_doc(config: MirrorFilterConfig) -> dict:
    """The JSON document of a filter's config (beside its weights, and inside a safetensors file's metadata)."""
    return {"format": FORMAT, "format_version": FORMAT_VERSION, **asdict(config)}


class FilteredDetector(Detector):
    """A detector whose robot and tower boxes pass a `MirrorFilter` (at its own `tau`)."""

    def __init__(self, inner: Detector, mirror: MirrorFilter) -> None:
        self.inner, self.mirror = inner, mirror
        self.imgsz = inner.imgsz

    def _detect(self, frames, conf):
        found = self.inner._detect(frames, conf)
        return [(boxes[keep], scores[keep], classes[keep])
                for (boxes, scores, classes), keep in zip(found, self.mirror.keep(frames, found), strict=True)]


def load_mirror_filter(path: Path, threads: int | None = None) -> MirrorFilter:
    """A `MirrorFilter` from safetensors (torch) or ONNX (`OnnxMirrorFilter`, ONNX Runtime with `threads`),
    with the config a `.safetensors` file carries inside, else the JSON beside it (`.onnx` files, older weights).

    Raises:
        WeightsError: a missing, truncated or foreign file, or tensors that do not fit the config.
    """
    from detectors.safetensors_io import config_inside, load_state

    path = require_file(path, "mirror filter weights")
    doc = config_inside(path, "mirror filter weights")
    cfg_file = path if doc is not None else config_path(path)
    if doc is None:
        try:
            doc = json.loads(cfg_file.read_text())
        except FileNotFoundError:
            raise WeightsError(f"mirror filter config {cfg_file} not found (it must sit beside {path.name})") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise WeightsError(f"mirror filter config {cfg_file} is not valid JSON: {err}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise WeightsError(f"{cfg_file} is not a mirror filter config (format {FORMAT!r})")
    if doc.get("format_version") != FORMAT_VERSION:
        raise WeightsError(f"{cfg_file}: format_version {doc.get('format_version')!r}, this ledcomm reads "
                           f"{FORMAT_VERSION}")
    names = [f.name for f in fields(MirrorFilterConfig)]
    reject_unknown(doc, ["format", "format_version", *names], str(cfg_file), WeightsError)
    try:
        config = MirrorFilterConfig(**{k: v for k, v in doc.items() if k in names})
    except (TypeError, ConfigError) as err:
        raise WeightsError(f"{cfg_file}: {err}") from None
    if path.suffix == ".onnx":
        return OnnxMirrorFilter(path, config, threads)
    return MirrorFilter(load_state(build_net(config), path, "mirror filter weights"), config, path)


def training_boxes(detector, folders: list[Path], config: MirrorFilterConfig, progress: bool = False):
    """Crops (N, 4, size, size) and labels (N,) of a detector's judged boxes in rendered folders (both splits)."""
    from tqdm import tqdm

    from datasets.io import read_png
    from detectors.evaluate import MAP_CONF, load_detection_truth

    xs, ys = [], []
    for folder in folders:
        for split in ("train", "val"):
            paths, truths = load_detection_truth(Path(folder), split)
            for p, truth in tqdm(list(zip(paths, truths, strict=True)), desc=f"boxes {Path(folder).name} {split}",
                                 disable=not progress, unit="img"):
                frame = read_png(p)
                boxes, scores, classes = detector.detect_arrays(frame, conf=MAP_CONF)[0]
                look = judged(classes, scores, config)
                labels = mirror_labels(boxes[look], classes[look], truth)
                known = labels >= 0
                if known.any():
                    xs.append(box_crops(frame, boxes[look][known], classes[look][known], config))
                    ys.append(labels[known])
    if not ys:
        raise ConfigError("no labelled robot or tower boxes in the training folders")
    return np.concatenate(xs), np.concatenate(ys)


def train_mirror_filter(x: np.ndarray, y: np.ndarray, config: MirrorFilterConfig = MirrorFilterConfig(),
                        epochs: int = 12, seed: int = 0) -> tuple[MirrorFilter, list[float]]:
    """A filter trained on crops `x` and labels `y` (mirror images weighted up by the square root of
    the class ratio; random left-right flips: a mirror image of a robot is still one); per-epoch loss.

    Raises:
        ConfigError: no mirror images or no real boxes among the labels, or epochs < 1.
    """
    import torch

    if epochs < 1:
        raise ConfigError(f"epochs {epochs}: at least 1")
    y = np.asarray(y, np.int64)
    n_mirror, n_real = int((y == 1).sum()), int((y == 0).sum())
    if not n_mirror or not n_real:
        raise ConfigError(f"the training boxes hold {n_real} real and {n_mirror} mirror images: both are needed "
                          "(render glossy walls, e.g. the hard preset)")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = build_net(config)
    loss_fn = torch.nn.CrossEntropyLoss(weight=torch.tensor([1.0, max(1.0, (n_real / n_mirror) ** 0.5)]))
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    losses = []
    for _ in range(epochs):
        net.train()
        order = rng.permutation(len(x))
        total = 0.0
        for s in range(0, len(order), 128):
            idx = order[s:s + 128]
            xb = torch.from_numpy(x[idx])
            if rng.random() < 0.5:
                xb = torch.flip(xb, dims=[3])
            loss = loss_fn(net(xb), torch.from_numpy(y[idx]))
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        losses.append(total / len(x))
    return MirrorFilter(net, config), losses
