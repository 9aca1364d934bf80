"""Network LED decoders behind the `LedDecoder` interface: torch and ONNX Runtime.

Weights are `NAME.safetensors` (torch) or `NAME.onnx` (ONNX Runtime, no torch needed),
each with `NAME.json` (a `DecoderConfig`) beside it. Writes are atomic.
"""

from __future__ import annotations

import json
import warnings
from abc import abstractmethod
from pathlib import Path

import numpy as np

from detectors.decoder_config import DecoderConfig, config_path, read_config
from detectors.led_decoder import LedDecoder, prepare_crops
from detectors.onnx_session import open_session, store_weights_half
from ledcomm.atomic import atomic_path, atomic_write_bytes
from ledcomm.errors import ConfigError, WeightsError, require_file
from ledcomm.frame import N_ROWS
from ledcomm.palette import N_CLASSES
from ledcomm.values import is_integer

HALF_LOGIT_ATOL = 0.05
"""Largest logit difference allowed between torch and a float16-stored ONNX export."""


def _softmax(logits: np.ndarray) -> np.ndarray:
    z = logits - logits.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return (e / e.sum(axis=-1, keepdims=True)).astype(np.float32)


def write_config(weights: Path, config: DecoderConfig) -> None:
    """Write the JSON config beside `weights` (atomically)."""
    atomic_write_bytes(config_path(weights), (json.dumps(config.to_json(), indent=2) + "\n").encode())


def save_network(net, path: Path, half: bool = False) -> Path:
    """Save a `DecoderNet` as safetensors (its config in the metadata) + the JSON config beside it, atomically.

    Args:
        net: a `detectors.cnn.DecoderNet`.
        path: target `.safetensors` file (suffix added if missing).
        half: store the floating-point tensors as float16 (half the file); `load_network`
            reads them back into the float32 network.

    Returns:
        The weights path.
    """
    from detectors.safetensors_io import state_bytes

    path = Path(path)
    if path.suffix != ".safetensors":
        path = path.with_name(path.name + ".safetensors")
    state = {k: v.half() if half and v.is_floating_point() else v for k, v in net.state_dict().items()}
    config = json.dumps(net.config.to_json(), sort_keys=True)  # inside too: the file alone is always whole
    atomic_write_bytes(path, state_bytes(state, {"format": "ledcomm-led-decoder", "arch": net.config.arch,
                                                 "config": config}))
    write_config(path, net.config)
    return path


def load_network(path: Path):
    """Load a `DecoderNet` (eval mode) from safetensors + JSON config.

    Raises:
        WeightsError: missing, truncated or foreign file, or tensors that do not fit the config.
    """
    from detectors.cnn import build_network
    from detectors.safetensors_io import load_state

    path = require_file(path, "decoder weights")
    if path.suffix != ".safetensors":
        raise WeightsError(f"decoder weights {path}: torch loads a .safetensors file (an .onnx export is for "
                           "running, not for training on)")
    config = read_config(path)
    return load_state(build_network(config), path, "decoder weights")


class _NetworkDecoder(LedDecoder):
    """What the torch and ONNX Runtime decoders share: probabilities are the softmax of `logits`."""

    def logits(self, crops: np.ndarray) -> np.ndarray:
        """Raw logits (N, 8, 7) float32 of crops as `predict_proba` takes them (checked, resized to the input size).

        Raises:
            ImageError: not uint8 RGB, or empty images (`prepare_crops`).
        """
        batch = prepare_crops(crops, self.input_size)
        if len(batch) == 0:
            return np.zeros((0, N_ROWS, N_CLASSES), np.float32)
        return self._logits(batch)

    @abstractmethod
    def _logits(self, crops: np.ndarray) -> np.ndarray:
        """Raw logits (N, 8, 7) for checked crops (N, H, W, 3) uint8 of the input size, N >= 1."""

    def _predict(self, crops: np.ndarray) -> np.ndarray:
        return _softmax(self._logits(crops))


class TorchDecoder(_NetworkDecoder):
    """A `cnn` / `vgg16` network run in torch (CPU, or the GPU when asked)."""

    def __init__(self, net, device: str = "cpu", batch_size: int = 256) -> None:
        self.net = net.eval().to(device)
        self.device = device
        if not is_integer(batch_size) or batch_size < 1:
            raise ConfigError(f"decoder batch_size {batch_size!r}: must be an integer >= 1")
        self.batch_size = batch_size
        self.name = net.config.arch
        self.input_size = net.config.input_size
        self.geometry = net.config.crop_geometry

    @classmethod
    def load(cls, path: Path, device: str = "cpu") -> TorchDecoder:
        """Load from `NAME.safetensors` + `NAME.json` (see `load_network`)."""
        return cls(load_network(path), device=device)

    def _logits(self, crops: np.ndarray) -> np.ndarray:
        import torch

        from detectors.cnn import crops_to_tensor

        out = []
        with torch.inference_mode():
            for i in range(0, len(crops), self.batch_size):
                x = crops_to_tensor(crops[i : i + self.batch_size]).to(self.device)
                out.append(self.net(x).float().cpu().numpy())
        return np.concatenate(out)


class OnnxDecoder(_NetworkDecoder):
    """A network decoder run by ONNX Runtime: what the robot uses (no torch)."""

    def __init__(self, path: Path, threads: int | None = None) -> None:
        path = Path(path)
        config = read_config(path)
        h, w = config.input_size
        self.session = open_session(path, "ONNX decoder", threads, shapes=((3, h, w), (N_ROWS, N_CLASSES)))
        self.input_name = self.session.get_inputs()[0].name
        self.name = config.arch
        self.input_size = config.input_size
        self.geometry = config.crop_geometry
        self.config = config

    def _logits(self, crops: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(crops.transpose(0, 3, 1, 2), dtype=np.float32)
        return self.session.run(None, {self.input_name: x})[0]


def export_onnx(
    weights: Path, out: Path | None = None, check_crops: np.ndarray | None = None, atol: float = 1e-4,
    half_weights: bool = False,
) -> Path:
    """Export a safetensors decoder to ONNX (dynamic batch) and check it matches torch.

    Args:
        weights: `NAME.safetensors`.
        out: target `.onnx` (default: beside the weights; never the weights themselves); its config
            JSON is written beside it.
        check_crops: uint8 (N, H, W, 3) crops to compare on; default: 16 seeded random crops.
        atol: largest allowed absolute difference of logits.
        half_weights: store the weights as float16 (`onnx_session.store_weights_half`, half
            the file); the logits must then agree within `HALF_LOGIT_ATOL` and every row's
            class must be the same as torch's.

    Returns:
        The ONNX path.

    Raises:
        OutputError: `out` is not an `.onnx` file, or is `weights` (refused before any work).
        WeightsError: the exported model disagrees with torch by more than `atol`.
    """
    import torch

    from detectors.detector import check_onnx_output

    out = check_onnx_output(weights, out, "decoder ONNX export")
    net = load_network(weights)
    h, w = net.config.input_size
    if check_crops is None:
        check_crops = np.random.default_rng(0).integers(0, 256, size=(16, h, w, 3), dtype=np.uint8)
    check_crops = prepare_crops(check_crops, (h, w))  # bad crops refused before the export, not after it
    if half_weights:
        atol = max(atol, HALF_LOGIT_ATOL)
    with atomic_path(out, suffix=".tmp.onnx") as tmp:  # removed on any failure, moved onto `out` when checked
        with warnings.catch_warnings():  # the band tables are constants of the fixed input size, as intended
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            torch.onnx.export(
                net,
                (torch.zeros(2, 3, h, w),),
                str(tmp),
                input_names=["crops"],
                output_names=["logits"],
                dynamic_axes={"crops": {0: "batch"}, "logits": {0: "batch"}},
                opset_version=17,
                dynamo=False,
            )
        if half_weights:
            store_weights_half(tmp)
        write_config(tmp, net.config)
        try:
            ref = TorchDecoder(net).logits(check_crops)
            got = OnnxDecoder(tmp).logits(check_crops)
        finally:
            config_path(tmp).unlink()
        diff = float(np.abs(ref - got).max())
        flipped = int((ref.argmax(-1) != got.argmax(-1)).sum()) if half_weights else 0
        if diff > atol or flipped:
            why = f"logits differ by {diff:.2e} (> {atol:.0e})" if diff > atol else (
                f"{flipped} of {ref.shape[0] * ref.shape[1]} rows pick another class")
            raise WeightsError(f"ONNX export of {weights} disagrees with torch: {why}")
    write_config(out, net.config)
    return out
