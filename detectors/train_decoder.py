"""Training the network LED decoders (`cnn`, `vgg16`) on a dataset's tower crops.

Seeded (`torch.manual_seed` and a `torch.Generator` for the DataLoader and the
augmentation), with augmentation, per-epoch validation (row and message accuracy on
scored crops), a tqdm bar on stderr, early stopping, and the best checkpoint kept as
safetensors + JSON. The checkpoint is written to a staging name while training runs and
moved over `out` only when training ends normally, so a failed run never replaces good
weights.

A killed run resumes: after every epoch the network, optimizer, random-generator states
and history go to `.NAME.resume.safetensors` beside `out` (tensors in safetensors, the rest
as JSON metadata: nothing is unpickled). The same command with the same settings and data
continues after the last finished epoch and ends with the same weights as a run never
interrupted; other settings or data start afresh. A run killed while it publishes its weights
or exports them to ONNX (`.NAME.publish.json` says what it was publishing) is finished by the
next one, without training.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from datasets.crops import CORNER_GEOMETRY, DEFAULT_GEOMETRY, TAPERED_GEOMETRY
from datasets.io import sha256_file
from detectors.decoder_config import FORMAT as CONFIG_FORMAT
from detectors.decoder_config import NETWORK_ARCHS, DecoderConfig, config_path, read_config
from detectors.devices import torch_device
from ledcomm.atomic import atomic_write_bytes, check_output_file
from ledcomm.errors import ConfigError, DatasetError, OutputError, require_folder
from ledcomm.message import Message
from ledcomm.values import json_safe


@dataclass(frozen=True)
class CropSet:
    """A split's crops in memory.

    Attributes:
        images: uint8 (N, H, W, 3) RGB crops.
        rows: int64 (N, 8) row classes (0..5 colours, 6 not visible).
        messages: N true messages (None where the tower shows no valid message).
        heights_px: float64 (N,) tower height in the full frame.
        names: N crop file names.
        conditions: N condition dicts.
        visibility: float64 (N, 8) visible share of each row (None when not loaded).
        cut: bool (N, 4) which frame edges cut each tower box: top, bottom, left, right
            (`datasets.crops.cut_edges`; None when the dataset names no frame size or a crop no box).
    """

    images: np.ndarray
    rows: np.ndarray
    messages: list[Message | None]
    heights_px: np.ndarray
    names: list[str] = field(default_factory=list)
    conditions: list[dict] = field(default_factory=list)
    visibility: np.ndarray | None = None
    cut: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.images)

    def subset(self, index: np.ndarray) -> CropSet:
        """The crops at `index` (int array)."""
        return CropSet(self.images[index], self.rows[index], [self.messages[i] for i in index],
                       self.heights_px[index], [self.names[i] for i in index], [self.conditions[i] for i in index],
                       None if self.visibility is None else self.visibility[index],
                       None if self.cut is None else self.cut[index])


def load_crops(root: Path, split: str, geometry=None) -> CropSet:
    """Read every crop of one split into memory.

    Args:
        root: a dataset folder.
        split: `train` or `val`.
        geometry: a `CropGeometry` the crops must have; when the dataset's crops were cut
            another way, they are cut again from its images (in memory; the dataset is not
            changed). None: the dataset's crops as they are.

    Raises:
        DatasetError: missing folder, JSONL, crop image or image, or crops of different sizes.
    """
    from datasets.crops import cut_edges
    from datasets.io import read_png
    from datasets.layout import DatasetLayout
    from datasets.manifest import frame_size
    from datasets.records import crop_records, row_labels, true_message

    layout = DatasetLayout(root)
    require_folder(layout.root, "dataset folder")
    records = crop_records(layout.root, split)
    if geometry is not None and records and datasets_geometry([layout.root]) != geometry:
        images = _recut(layout, split, records, geometry)
    else:
        images = []
        for r in records:
            path = layout.crops(split) / r["crop"]
            try:
                images.append(read_png(path))
            except OSError:
                raise DatasetError(f"{path}: crop image missing or unreadable") from None
    if len({im.shape for im in images}) > 1:
        raise DatasetError(f"{layout.crops(split)}: crops of different sizes {sorted({im.shape for im in images})}")
    shape = images[0].shape if images else (96, 32, 3)
    size = frame_size(layout.root) if records else None
    cut = None
    if size is not None and all("box" in r for r in records):
        cut = np.array([cut_edges(r["box"], *size) for r in records], dtype=bool).reshape(-1, 4)
    return CropSet(
        images=np.stack(images) if images else np.zeros((0, *shape), np.uint8),
        rows=np.array([row_labels(r["rows"]) for r in records], dtype=np.int64).reshape(-1, 8),
        messages=[true_message(r) for r in records],
        heights_px=np.array([r["height_px"] for r in records], dtype=np.float64),
        names=[r["crop"] for r in records],
        conditions=[r.get("conditions", {}) for r in records],
        visibility=np.array([r["row_visibility"] for r in records], dtype=np.float64).reshape(-1, 8),
        cut=cut,
    )


def _recut(layout, split: str, records: list[dict], geometry) -> list[np.ndarray]:
    """The crops of `records` cut from their images with `geometry`."""
    from datasets.crops import crop_tower
    from datasets.io import read_png

    images, frame, frame_name = [], None, None
    for r in records:
        if r["image"] != frame_name:
            path = layout.images(split) / r["image"]
            try:
                frame, frame_name = read_png(path), r["image"]
            except OSError:
                raise DatasetError(f"{path}: image missing or unreadable (needed to cut its crops again)") from None
        images.append(crop_tower(frame, r["box"], geometry))
    return images


def datasets_geometry(folders: list[Path]):
    """The one crop geometry every dataset in `folders` was cut with.

    Raises:
        DatasetError: a folder is no finished dataset, or two were cut differently.
    """
    from datasets.manifest import crop_geometry

    geometries = [crop_geometry(f) for f in folders]
    for folder, g in zip(folders, geometries, strict=True):
        if g != geometries[0]:
            raise DatasetError(f"{folder}: crops cut with {g}, but {folders[0]} with {geometries[0]}; "
                               "train on datasets cut the same way")
    return geometries[0]


def concat_crops(sets: list[CropSet]) -> CropSet:
    """One `CropSet` holding every crop of `sets`, in order.

    Raises:
        DatasetError: the sets hold crops of different sizes.
    """
    shapes = {s.images.shape[1:] for s in sets if len(s)}
    if len(shapes) > 1:
        raise DatasetError(f"datasets hold crops of different sizes {sorted(shapes)}")
    return CropSet(
        images=np.concatenate([s.images for s in sets]),
        rows=np.concatenate([s.rows for s in sets]),
        messages=[m for s in sets for m in s.messages],
        heights_px=np.concatenate([s.heights_px for s in sets]),
        names=[n for s in sets for n in s.names],
        conditions=[c for s in sets for c in s.conditions],
        visibility=_concat_optional([s.visibility for s in sets]),
        cut=_concat_optional([s.cut for s in sets]),
    )


def _concat_optional(parts: list[np.ndarray | None]) -> np.ndarray | None:
    """The arrays concatenated, or None when any of them is missing."""
    return None if not parts or any(p is None for p in parts) else np.concatenate(parts)


def load_crops_from(folders: Path | list[Path], split: str, geometry=None) -> CropSet:
    """`load_crops` of one split over one or several dataset folders, concatenated."""
    folders = [folders] if isinstance(folders, (str, Path)) else list(folders)
    return concat_crops([load_crops(Path(f), split, geometry) for f in folders])


CROP_GEOMETRIES = {"default": DEFAULT_GEOMETRY, "tapered": TAPERED_GEOMETRY, "corners": CORNER_GEOMETRY}
"""Crop geometries a decoder can be trained on by name, the datasets' crops cut again from their images."""


@dataclass(frozen=True)
class TrainConfig:
    """Decoder training settings.

    Attributes:
        arch: `cnn` or `vgg16`.
        epochs: most epochs (>= 1); early stopping may end sooner.
        batch_size: crops per step (>= 1).
        lr: peak AdamW learning rate (> 0), cosine-decayed over `epochs`.
        weight_decay: AdamW weight decay (>= 0).
        patience: epochs without a better validation row accuracy before stopping (>= 1).
        width: `cnn` first-stage channels.
        augment: photometric + geometric augmentation of training crops.
        max_train_crops: use at most this many training crops (a reduced budget, e.g. for vgg16); None: all.
        seed: seeds torch and the data order.
        device: `cpu`, `cuda`, ...; None picks the GPU when present.
        init: start from these weights (`.safetensors` of the same arch and input size)
            instead of a fresh network: a warm start for a further schedule. A `cnn` narrower
            than `width` is widened first (`detectors.cnn.widen`: it computes what it did).
        crops: `dataset` (the crops the datasets hold, all cut the same way), or a named
            geometry of `CROP_GEOMETRIES` to cut them again from the images with (in memory).
        half_weights: store the best weights as float16 (half the file); the report's
            `half_weights` says how many validation rows they read otherwise than float32 did.
        visibility_weight: weight of an auxiliary loss in training (0: none): a linear head on
            the shared features regresses each row's visible share (the labels'), so the
            features learn where a row is half hidden. The head is not part of the saved
            network; it changes what the row heads learn, not how they are read.
    """

    arch: str = "cnn"
    epochs: int = 30
    batch_size: int = 64
    lr: float = 3e-3
    weight_decay: float = 1e-4
    patience: int = 6
    width: int = 16
    augment: bool = True
    max_train_crops: int | None = None
    seed: int = 0
    device: str | None = None
    init: Path | None = None
    crops: str = "dataset"
    half_weights: bool = False
    visibility_weight: float = 0.0

    def __post_init__(self) -> None:
        if self.arch not in NETWORK_ARCHS:
            raise ConfigError(f"arch {self.arch!r}; allowed: {', '.join(NETWORK_ARCHS)}")
        if self.crops != "dataset" and self.crops not in CROP_GEOMETRIES:
            raise ConfigError(f"crops {self.crops!r}; allowed: dataset, {', '.join(CROP_GEOMETRIES)}")
        for name in ("epochs", "batch_size", "patience"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not (math.isfinite(self.visibility_weight) and self.visibility_weight >= 0):
            raise ConfigError(f"visibility_weight must be a finite number >= 0, got {self.visibility_weight}")
        if not self.lr > 0 or not self.weight_decay >= 0:
            raise ConfigError(f"lr must be > 0 and weight_decay >= 0, got {self.lr}, {self.weight_decay}")
        if self.max_train_crops is not None and self.max_train_crops < 1:
            raise ConfigError(f"max_train_crops must be >= 1 or None, got {self.max_train_crops}")


@dataclass(frozen=True)
class TrainResult:
    """Outcome of `train_decoder`: weights path, best epoch (1-based), per-epoch history, and the ONNX export
    (None when none was asked for)."""

    weights: Path
    best_epoch: int
    history: list[dict]
    onnx: Path | None = None

    @property
    def best(self) -> dict:
        return self.history[self.best_epoch - 1]


def augment_batch(x, generator):
    """Photometric and geometric augmentation of a float batch (N, 3, H, W) in 0..255.

    Exposure gain, small per-channel white-balance gains (small enough to keep every hue
    on its side of the palette's decision boundaries), sensor noise, left-right flips (a
    tower looks the same mirrored) and a small shift / scale like the jitter of a detector box.
    """
    import torch
    import torch.nn.functional as F

    n = x.shape[0]
    dev = x.device

    def rand(*shape):
        return torch.rand(*shape, generator=generator).to(dev)

    def randn(*shape):
        return torch.randn(*shape, generator=generator).to(dev)

    gain = torch.exp(0.35 * randn(n, 1, 1, 1))
    balance = torch.exp(0.05 * randn(n, 3, 1, 1))
    x = (x * gain * balance).clamp(0, 255)
    x = (x + randn(*x.shape) * 6.0 * rand(n, 1, 1, 1)).clamp(0, 255)
    flip = rand(n) < 0.5
    x = torch.where(flip[:, None, None, None], x.flip(3), x)
    scale = 1.0 + 0.08 * (2 * rand(n) - 1)
    theta = torch.zeros(n, 2, 3, device=dev)
    theta[:, 0, 0] = scale
    theta[:, 1, 1] = scale
    theta[:, 0, 2] = 0.08 * (2 * rand(n) - 1)
    theta[:, 1, 2] = 0.04 * (2 * rand(n) - 1)
    grid = F.affine_grid(theta, list(x.shape), align_corners=False)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False).clamp_(0, 255)


def quick_scores(pred: np.ndarray, data: CropSet, min_height_px: float) -> dict:
    """Validation figures without intervals: row and message accuracy over scored crops."""
    from detectors.scoring import decode_outcomes, message_in_view

    scored = data.heights_px >= min_height_px
    if not scored.any():  # a tiny set may hold no scored crop; then score everything
        scored = np.ones(len(data), dtype=bool)
    correct, undetected = decode_outcomes(pred, data.messages)
    valid = message_in_view(data.rows, data.messages) & scored
    return {
        "row_accuracy": float((pred[scored] == data.rows[scored]).mean()),
        "message_accuracy": float(correct[valid].mean()) if valid.any() else float("nan"),
        "undetected_error_rate": float(undetected[valid].mean()) if valid.any() else float("nan"),
        "scored_crops": int(scored.sum()),
    }


def train_decoder(data: Path | list[Path], out: Path, config: TrainConfig = TrainConfig(),
                  progress: bool = True, export_onnx: bool = False, half_onnx: bool = False) -> TrainResult:
    """Train a network decoder on `DIR/crops/train`, validating on `DIR/crops/val`.

    Args:
        data: dataset folder(s) (see DESIGN.md "On-disk formats"); several are trained on together.
        out: weights path (`.safetensors`, added to a name without an ending; the JSON config goes
            beside it, and a training report `NAME.train.json`).
        config: training settings.
        progress: show a tqdm bar on stderr.
        export_onnx: also export the weights to ONNX beside them (`network_decoder.export_onnx`, checked
            against torch) as the last step of publishing, so a run killed while exporting is finished by
            the next one without training again.
        half_onnx: store the ONNX weights as float16.

    Returns:
        The `TrainResult`.

    Raises:
        DatasetError: missing or empty splits. OutputError: `out` cannot be written.
    """
    import torch
    from tqdm import tqdm

    from detectors.cnn import build_network, crops_to_tensor, widen
    from detectors.network_decoder import load_network, save_network
    from detectors.scoring import SCORED_MIN_HEIGHT_PX

    out = Path(out)
    if out.suffix == "" and not out.is_dir():
        out = out.with_name(out.name + ".safetensors")
    check_output_file(out, "decoder weights", (".safetensors",))  # before the training, not after it
    _check_beside(out)
    device = torch_device(config.device)
    folders = [Path(data)] if isinstance(data, (str, Path)) else [Path(d) for d in data]
    from datasets.manifest import verify_if_finished

    for folder in folders:  # a finished dataset trains on what its card lists, every file as it was written
        verify_if_finished(folder)
    if config.crops == "dataset":
        geometry = datasets_geometry(folders)
        train, val = load_crops_from(folders, "train"), load_crops_from(folders, "val")
    else:
        geometry = CROP_GEOMETRIES[config.crops]
        train, val = (load_crops_from(folders, split, geometry=geometry) for split in ("train", "val"))
    if len(train) == 0 or len(val) == 0:
        raise DatasetError(f"{', '.join(map(str, folders))}: decoder training needs crops in both splits "
                           f"(train {len(train)}, val {len(val)})")
    torch.manual_seed(config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    if config.max_train_crops is not None and len(train) > config.max_train_crops:
        pick = np.random.default_rng(config.seed).choice(len(train), config.max_train_crops, replace=False)
        train = train.subset(np.sort(pick))
    h, w = train.images.shape[1:3]
    net_config = DecoderConfig(arch=config.arch, input_height=h, input_width=w, width=config.width,
                               crop_geometry=geometry)
    if config.init is not None:
        net = load_network(Path(config.init))
        if net.config.arch == "cnn" and net.config.width < net_config.width and net.config.same_network(
                replace(net_config, width=net.config.width)):
            net = widen(net, net_config.width)  # a narrower cnn grows into this one, computing what it did
        if not net.config.same_network(net_config):
            given, needed = asdict(net.config), asdict(net_config)
            diff = ", ".join(f"{k} {given[k]} (this training: {needed[k]})" for k in given
                             if k != "crop_geometry" and given[k] != needed[k])
            raise ConfigError(f"--init {config.init}: another network than this training's: {diff}")
        net.config = net_config  # it goes on learning crops cut the data's way
        net = net.train().to(device)
    else:
        net = build_network(net_config).to(device)
    columns = [torch.from_numpy(train.images), torch.from_numpy(train.rows)]
    aux = None  # the training-only head that regresses each row's visible share (--visibility-weight)
    if config.visibility_weight > 0:
        if train.visibility is None:
            raise DatasetError(f"{', '.join(map(str, folders))}: --visibility-weight needs the crops' row visibility")
        aux = torch.nn.Linear(net.body.heads.shared[2].out_features, net.config.rows).to(device)
        columns.append(torch.from_numpy(train.visibility.astype(np.float32)))
    trained = net if aux is None else torch.nn.ModuleDict({"net": net, "aux": aux})  # what resume keeps
    loader = torch.utils.data.DataLoader(
        torch.utils.data.TensorDataset(*columns), batch_size=config.batch_size, shuffle=True,
        generator=generator, drop_last=len(train) > config.batch_size,
    )
    opt = torch.optim.AdamW(trained.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    steps = max(1, config.epochs * len(loader))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=config.lr, total_steps=steps, pct_start=0.15)
    loss_fn = torch.nn.CrossEntropyLoss()
    visibility_loss = torch.nn.BCEWithLogitsLoss()
    staging = out.with_name(f".{out.stem}.partial.safetensors")
    resume_path = out.with_name(f".{out.stem}.resume.safetensors")
    settings = {**asdict(config), "init": None if config.init is None else str(config.init)}
    run = [settings, [str(f.absolute()) for f in folders], len(train), len(val), asdict(net_config)]
    fingerprint = hashlib.sha256(json.dumps(run).encode()).hexdigest()
    publishing = out.with_name(f".{out.stem}.publish.json")
    exporting = {"onnx": export_onnx, "half_onnx": half_onnx}
    finished = _finish_publishing(publishing, fingerprint, staging, out, resume_path, **exporting)
    if finished is not None:  # killed while publishing: the weights are trained, only the files are left to move
        print(f"train-decoder: the run was killed while publishing {out}: finished publishing", file=sys.stderr)
        return finished
    history: list[dict] = []
    best_epoch, best_key, stale, done = 0, (-math.inf, -math.inf), 0, 0
    state = _read_resume(resume_path, fingerprint, staging)
    if state is not None:
        done, history, best_epoch, stale = state["epoch"], state["history"], state["best_epoch"], state["stale"]
        best_key = tuple(state["best_key"])
        _restore(state, trained, opt, sched, generator, done * len(loader))
        print(f"train-decoder: resuming after epoch {done} of {config.epochs} ({resume_path})", file=sys.stderr)
    bar = tqdm(total=steps, initial=done * len(loader), desc=f"train-decoder {config.arch}", file=sys.stderr,
               disable=not progress, unit="step")
    try:
        for epoch in range(done + 1, config.epochs + 1):
            if stale >= config.patience:  # resumed after the epoch that stopped it
                break
            net.train()
            t0, total, count, total_vis = time.perf_counter(), 0.0, 0, 0.0
            for xb, yb, *vb in loader:
                x = crops_to_tensor(xb.numpy()).to(device)
                if config.augment:
                    x = augment_batch(x, generator)
                if aux is None:
                    logits = net(x)
                else:
                    feats = net.shared_features(x)
                    logits = net.classify(feats)
                loss = loss_fn(logits.reshape(-1, logits.shape[-1]), yb.to(device).reshape(-1))
                value = float(loss.detach())  # the row classes' loss, as val_loss
                if aux is not None:
                    vis = visibility_loss(aux(feats), vb[0].to(device))
                    total_vis += float(vis.detach()) * len(xb)
                    loss = loss + config.visibility_weight * vis
                total_loss = float(loss.detach())
                if not math.isfinite(total_loss):  # the weights would be NaN from here on: stop
                    raise ConfigError(f"training diverged in epoch {epoch} (loss {total_loss}); try a lower --lr "
                                      f"than {config.lr:g} ({out} is left as it was)")
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sched.step()
                total += value * len(xb)
                count += len(xb)
                bar.update(1)
            net.eval()
            pred, val_loss = _predict(net, val, device, loss_fn)
            scores = quick_scores(pred, val, SCORED_MIN_HEIGHT_PX)
            record = {"epoch": epoch, "train_loss": total / max(count, 1), "val_loss": val_loss,
                      "seconds": time.perf_counter() - t0, **scores}
            if aux is not None:
                record["train_visibility_loss"] = total_vis / max(count, 1)
            history.append(record)
            bar.set_postfix(loss=f"{record['train_loss']:.3f}", val_row=f"{scores['row_accuracy']:.4f}",
                            val_msg=f"{scores['message_accuracy']:.3f}")
            key = (scores["row_accuracy"], -val_loss)
            if key > best_key:
                best_key, best_epoch, stale = key, epoch, 0
                save_network(net.cpu(), staging)
                net.to(device)
            else:
                stale += 1
            _write_resume(resume_path, fingerprint, trained, opt, generator, {
                "epoch": epoch, "history": history, "best_epoch": best_epoch, "best_key": list(best_key),
                "stale": stale})
            if stale >= config.patience:
                break
    finally:
        bar.close()
    best = load_network(staging)  # a staged checkpoint that does not load back must not replace good weights
    halved = _store_half(best, staging, val, device, loss_fn) if config.half_weights else None
    report = json_safe({"config": settings, "data": [str(f.absolute()) for f in folders],
                        "dataset_seeds": [_dataset_seed(f) for f in folders], "best_epoch": best_epoch,
                        "history": history, "train_crops": len(train), "val_crops": len(val)})  # strict JSON
    if halved is not None:
        report["half_weights"] = halved
    atomic_write_bytes(publishing, json.dumps({"format": PUBLISH_FORMAT, "fingerprint": fingerprint,
                                               "sha256": sha256_file(staging), "report": report}).encode())
    published = _finish_publishing(publishing, fingerprint, staging, out, resume_path, **exporting)
    if published is None:  # the note was written from these very weights a moment ago
        raise OutputError(f"{out}: the staged weights {staging} changed while they were published")
    return published


def _check_beside(out: Path) -> None:
    """Refuse weights `out` when a file publishing writes beside them (the JSON config, the training
    report) is there and is not one: someone's own file, which would be overwritten.

    Raises:
        OutputError: names the file.
    """
    for path, what, keys in ((config_path(out), "a decoder config", {"format"}),
                             (out.with_suffix(".train.json"), "a decoder training report", {"config", "history"})):
        if not path.exists():
            continue
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError):
            doc = None
        own = isinstance(doc, dict) and keys <= doc.keys() and doc.get("format", CONFIG_FORMAT) == CONFIG_FORMAT
        if not own:
            raise OutputError(f"{path} is not {what}, and training weights {out.name} would overwrite it; "
                              "move it or choose another --out")


PUBLISH_FORMAT = "ledcomm-decoder-publish-1"
"""Format of the note (`.NAME.publish.json`) a run writes before it publishes its weights."""


def _finish_publishing(publishing: Path, fingerprint: str, staging: Path, out: Path, resume_path: Path,
                       onnx: bool, half_onnx: bool) -> TrainResult | None:
    """Publish the staged best weights as `publishing` (a JSON note written first) describes them; None
    when there is no note of this run (other settings or data), or its weights are gone.

    The steps: the weights onto `out` (they carry their config, so `out` is whole from here on
    whatever follows), the JSON config beside them, the training report, the ONNX export if asked
    for, then the resume state and the note go. A run killed on the way is finished by the next
    run with the same settings, which finds the note and the weights it names (by SHA-256),
    instead of training again.
    """
    from detectors.network_decoder import export_onnx, write_config

    try:
        note = json.loads(publishing.read_text())
    except (OSError, ValueError):
        note = None
    if not isinstance(note, dict) or note.get("format") != PUBLISH_FORMAT or note.get("fingerprint") != fingerprint:
        publishing.unlink(missing_ok=True)
        return None
    if staging.is_file() and sha256_file(staging) == note["sha256"]:
        os.replace(staging, out)
    elif not out.is_file() or sha256_file(out) != note["sha256"]:  # not the weights it names: train again
        publishing.unlink(missing_ok=True)
        return None
    write_config(out, read_config(out))
    config_path(staging).unlink(missing_ok=True)
    report = note["report"]
    atomic_write_bytes(out.with_suffix(".train.json"), (json.dumps(report, indent=2, allow_nan=False) + "\n").encode())
    exported = export_onnx(out, half_weights=half_onnx) if onnx else None
    resume_path.unlink(missing_ok=True)
    publishing.unlink()
    return TrainResult(out, report["best_epoch"], report["history"], exported)


RESUME_FORMAT = "ledcomm-decoder-resume-1"


def _write_resume(path: Path, fingerprint: str, net, opt, generator, progress: dict) -> None:
    """Everything needed to go on after this epoch, as safetensors (tensors) + JSON metadata."""
    import torch

    from detectors.safetensors_io import state_bytes

    tensors = {f"net.{k}": v.detach().cpu().contiguous() for k, v in net.state_dict().items()}
    opt_state = opt.state_dict()
    for pid, entries in opt_state["state"].items():
        for name, value in entries.items():
            tensors[f"opt.{pid}.{name}"] = torch.as_tensor(value).detach().cpu().contiguous()
    tensors["rng.generator"] = generator.get_state()
    tensors["rng.torch"] = torch.get_rng_state()
    meta = {"format": RESUME_FORMAT, "fingerprint": fingerprint,
            "progress": json.dumps(progress), "param_groups": json.dumps(opt_state["param_groups"])}
    atomic_write_bytes(path, state_bytes(tensors, meta))


def _read_resume(path: Path, fingerprint: str, staging: Path) -> dict | None:
    """The resume state at `path` if it belongs to this run (same settings and data), else None."""
    from safetensors import SafetensorError, safe_open
    from safetensors.torch import load

    if not path.is_file():
        return None
    try:
        with safe_open(str(path), framework="pt") as fh:
            meta = fh.metadata() or {}
        if meta.get("format") != RESUME_FORMAT or meta.get("fingerprint") != fingerprint:
            print(f"train-decoder: {path} is from other settings or data: starting afresh", file=sys.stderr)
            return None
        progress = json.loads(meta["progress"])
        if progress["best_epoch"] and not staging.is_file():
            print(f"train-decoder: {path} has no best checkpoint beside it: starting afresh", file=sys.stderr)
            return None
        return {**progress, "param_groups": json.loads(meta["param_groups"]), "tensors": load(path.read_bytes())}
    except (SafetensorError, OSError, ValueError, KeyError) as err:
        print(f"train-decoder: {path} cannot be read ({err}): starting afresh", file=sys.stderr)
        return None


def _restore(state: dict, net, opt, sched, generator, steps_done: int) -> None:
    """Put the network, optimizer, schedule and generators back where the resumed run left them."""
    import torch

    tensors = state["tensors"]
    net.load_state_dict({k[4:]: v for k, v in tensors.items() if k.startswith("net.")})
    with warnings.catch_warnings():  # stepping the schedule without optimizer steps is the point here
        warnings.simplefilter("ignore", UserWarning)
        for _ in range(steps_done):
            sched.step()
    opt_state: dict = {"state": {}, "param_groups": state["param_groups"]}
    for key, value in tensors.items():
        if key.startswith("opt."):
            _, pid, name = key.split(".", 2)
            opt_state["state"].setdefault(int(pid), {})[name] = value
    opt.load_state_dict(opt_state)
    generator.set_state(tensors["rng.generator"])
    torch.set_rng_state(tensors["rng.torch"])


def _predict(net, data: CropSet, device: str, loss_fn, batch: int = 512) -> tuple[np.ndarray, float]:
    import torch

    from detectors.cnn import crops_to_tensor

    preds, total = [], 0.0
    with torch.inference_mode():
        for i in range(0, len(data), batch):
            logits = net(crops_to_tensor(data.images[i : i + batch]).to(device))
            y = torch.from_numpy(data.rows[i : i + batch]).to(device)
            total += float(loss_fn(logits.reshape(-1, logits.shape[-1]), y.reshape(-1))) * len(y)
            preds.append(logits.argmax(-1).cpu().numpy())
    return np.concatenate(preds), total / max(len(data), 1)


def _store_half(net, path: Path, val: CropSet, device: str, loss_fn) -> dict:
    """Store `net` at `path` as float16 and say how its validation rows compare with float32's."""
    from detectors.network_decoder import load_network, save_network
    from detectors.scoring import SCORED_MIN_HEIGHT_PX

    full, _ = _predict(net.to(device), val, device, loss_fn)
    save_network(net.cpu(), path, half=True)
    half, _ = _predict(load_network(path).to(device), val, device, loss_fn)
    return {"rows_changed": int((half != full).sum()), "rows": int(full.size),
            **quick_scores(half, val, SCORED_MIN_HEIGHT_PX)}


def _dataset_seed(data: Path) -> int | None:
    try:
        return int(json.loads((Path(data) / "manifest.json").read_text())["spec"]["seed"])
    except (OSError, KeyError, ValueError, TypeError):
        return None
