"""The shipped default weights (`detectors/weights/`) and the one place decoders are built by name.

`load_decoder("cnn")` gives the shipped CNN (ONNX Runtime on a CPU; torch where a CUDA GPU
is present or no `.onnx` ships: the same rule picks the detector's runtime),
`load_decoder("vgg16", weights=PATH)` a VGG16 reference (never shipped),
`load_decoder("classical")` the OpenCV baseline (its default thresholds are the ones
`detectors.classical.fit_thresholds` picked on training crops; a JSON of other thresholds
may be given as its weights).
"""

from __future__ import annotations

import importlib.util
import json
from dataclasses import fields
from pathlib import Path

from detectors.led_decoder import DECODER_NAMES, LedDecoder
from ledcomm.errors import ConfigError, WeightsError, reject_unknown, require_file

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
CNN_WEIGHTS = WEIGHTS_DIR / "cnn.safetensors"
CNN_ONNX = WEIGHTS_DIR / "cnn.onnx"
DETECTOR_PT = WEIGHTS_DIR / "yolo.pt"
DETECTOR_ONNX = WEIGHTS_DIR / "yolo.onnx"
MIRROR_WEIGHTS = WEIGHTS_DIR / "mirror.safetensors"
MIRROR_ONNX = WEIGHTS_DIR / "mirror.onnx"
"""The mirror-image filter trained on the shipped detector's boxes (`detectors.mirror_filter`): behind the
shipped detector by default (`load_default_detector`)."""
SHIPPED = "shipped"
"""`load_default_detector(mirror_filter=SHIPPED)`: the shipped filter behind the shipped detector, none behind
others."""

RUNTIMES: tuple[str, ...] = ("auto", "torch", "onnx")


def _has_torch() -> bool:
    return importlib.util.find_spec("torch") is not None


def _has_cuda() -> bool:
    import torch

    return torch.cuda.is_available()


def _auto_uses_torch(torch_file: Path, onnx_file: Path) -> bool:
    """`auto`'s choice between a network's torch and ONNX files: ONNX on a CPU, torch with CUDA or no ONNX."""
    return _has_torch() and torch_file.is_file() and (not onnx_file.is_file() or _has_cuda())


def load_decoder(name: str = "cnn", weights: Path | None = None, runtime: str = "auto") -> LedDecoder:
    """Build a decoder by name.

    Args:
        name: `cnn`, `vgg16` or `classical`.
        weights: `.safetensors` (torch), `.onnx` (ONNX Runtime) or, for `classical`, a JSON
            `{"thresholds": {...}}` of `ClassicalConfig` fields; None: the shipped file (vgg16
            has none) or, for `classical`, the default thresholds.
        runtime: `torch`, `onnx`, or `auto` (ONNX Runtime on a CPU: 0.32 vs 1.00 ms a crop at
            batch 32, BENCHMARKS.md; torch with CUDA) — for the shipped cnn.

    Raises:
        ConfigError: unknown name or runtime. WeightsError: missing or bad weights.
    """
    if name not in DECODER_NAMES:
        raise ConfigError(f"decoder {name!r}; allowed: {', '.join(DECODER_NAMES)}")
    if runtime not in RUNTIMES:
        raise ConfigError(f"runtime {runtime!r}; allowed: {', '.join(RUNTIMES)}")
    if name == "classical":
        from detectors.classical import ClassicalConfig, ClassicalDecoder

        if weights is None:
            return ClassicalDecoder()
        path = require_file(weights, "classical decoder thresholds")
        try:
            thresholds = json.loads(path.read_text())["thresholds"]
        except (ValueError, KeyError, TypeError):  # ValueError: not UTF-8 or not JSON
            raise WeightsError(f"classical decoder thresholds {path}: not a JSON file with a 'thresholds' "
                               "mapping") from None
        if not isinstance(thresholds, dict):
            raise WeightsError(f"classical decoder thresholds {path}: 'thresholds' must be a mapping")
        reject_unknown(thresholds, [f.name for f in fields(ClassicalConfig)], f"classical decoder thresholds {path}",
                       WeightsError)
        try:
            return ClassicalDecoder(ClassicalConfig(**thresholds))
        except ConfigError as err:
            raise WeightsError(f"classical decoder thresholds {path} are not valid: {err}") from None
    if weights is None:
        if name == "vgg16":
            raise WeightsError("vgg16 is not shipped (too large): pass its weights (--weights PATH.safetensors)")
        if runtime == "auto":
            use_torch = _auto_uses_torch(CNN_WEIGHTS, CNN_ONNX)
        else:
            use_torch = runtime == "torch"
        weights = CNN_WEIGHTS if use_torch else CNN_ONNX
    weights = Path(weights)
    if runtime == "torch" and weights.suffix == ".onnx":  # it would run on ONNX Runtime, not as asked
        raise ConfigError(f"runtime 'torch' runs safetensors weights; {weights} is an ONNX export (runtime 'onnx')")
    if weights.suffix == ".onnx":
        from detectors.network_decoder import OnnxDecoder

        decoder = OnnxDecoder(weights)
    elif weights.suffix == ".safetensors":
        from detectors.network_decoder import TorchDecoder

        decoder = TorchDecoder.load(weights)
    else:
        raise WeightsError(f"decoder weights {weights}: expected .safetensors or .onnx")
    if decoder.name != name:
        raise WeightsError(f"decoder weights {weights} hold a {decoder.name} network, not {name}")
    return decoder


def load_default_detector(weights: Path | None = None, runtime: str = "auto", threads: int | None = None,
                          mirror_filter: str | Path | None = SHIPPED, imgsz: int | None = None):
    """The shipped YOLO detector (or `weights`), its robot and tower boxes passed through a mirror-image filter.

    `auto` takes the ONNX export on a CPU (ONNX Runtime at the stride-padded frame size runs
    a 320×240 frame in about a third of the time of ultralytics' `.pt` path: 14 vs 40 ms on
    one thread, BENCHMARKS.md) and the `.pt` where a CUDA GPU is present or no `.onnx` ships;
    the shipped filter's runtime is chosen by the same rule.

    Args:
        threads: ONNX Runtime intra-op threads (None: one per core).
        imgsz: the detector's input size, as `detectors.detector.load_detector` takes it (None: the
            size the weights were trained at).
        mirror_filter: `SHIPPED` (the string `"shipped"`): the shipped filter when the detector is the
            shipped one, by default or named by its path (it learned that detector's boxes; `.pt` gets the
            torch filter, `.onnx` the ONNX one), none behind other weights; any other path
            (`.safetensors` or `.onnx`): that filter; None: the detector alone.

    Raises:
        WeightsError: missing or bad weights.
    """
    from detectors.detector import load_detector

    if runtime not in RUNTIMES:
        raise ConfigError(f"runtime {runtime!r}; allowed: {', '.join(RUNTIMES)}")
    if weights is None:
        if runtime == "auto":
            use_torch = _auto_uses_torch(DETECTOR_PT, DETECTOR_ONNX)
        else:
            use_torch = runtime == "torch"
        weights = DETECTOR_PT if use_torch else DETECTOR_ONNX
    if mirror_filter == SHIPPED:  # the path named may be the shipped detector's: it keeps its filter
        mirror_filter = {DETECTOR_PT: MIRROR_WEIGHTS, DETECTOR_ONNX: MIRROR_ONNX}.get(Path(weights).resolve())
    if mirror_filter is not None:
        from detectors.mirror_filter import load_mirror_filter

        mirror = load_mirror_filter(Path(mirror_filter), threads=threads)  # a bad filter fails before the detector
    detector = load_detector(Path(weights), imgsz=imgsz, threads=threads)
    if mirror_filter is None:
        return detector
    from detectors.mirror_filter import FilteredDetector

    return FilteredDetector(detector, mirror)
