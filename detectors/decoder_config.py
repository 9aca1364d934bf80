"""`DecoderConfig`: what a trained network decoder is (architecture, input size and crop geometry), as JSON.

Kept free of torch so that the ONNX Runtime path (the robot) can read it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from datasets.crops import DEFAULT_GEOMETRY, CropGeometry
from detectors.safetensors_io import config_inside
from ledcomm.errors import ConfigError, WeightsError, in_file, reject_unknown, require_file
from ledcomm.frame import N_ROWS
from ledcomm.palette import N_CLASSES
from ledcomm.values import is_integer

NETWORK_ARCHS: tuple[str, ...] = ("cnn", "vgg16")
FORMAT = "ledcomm-led-decoder"
FORMAT_VERSION = 1

UNRECORDED_GEOMETRY = CropGeometry(width=32, height=96, margin=0.2, pad_value=0, tower_aspect=0.56, aspect_taper=0.0)
"""The crops of a decoder whose config names no geometry (written before configs recorded it)."""


@dataclass(frozen=True)
class DecoderConfig:
    """Architecture of a network LED decoder.

    Attributes:
        arch: `cnn` (small default) or `vgg16` (reference).
        input_height: crop height in pixels the network takes; a multiple of 8 in 32..512
            (default: `datasets.crops.DEFAULT_GEOMETRY`, 96).
        input_width: crop width in pixels; a multiple of 8 in 8..512 (default 32).
        width: channels of the first `cnn` stage (doubles twice); ignored by `vgg16`. 4..128.
        rows: LED rows (8). classes: classes per row (7).
        crop_geometry: how the crops it reads are cut from a frame (the training data's;
            inference must cut them the same way). Default: `DEFAULT_GEOMETRY` at the input
            size. A config file without one was written before decoders recorded it, when
            every crop was cut with a fixed aspect of 0.56 (`UNRECORDED_GEOMETRY`).
    """

    arch: str = "cnn"
    input_height: int = 96
    input_width: int = 32
    width: int = 16
    rows: int = N_ROWS
    classes: int = N_CLASSES
    crop_geometry: CropGeometry | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.arch, str) or self.arch not in NETWORK_ARCHS:
            raise ConfigError(f"decoder arch {self.arch!r}; allowed: {', '.join(NETWORK_ARCHS)}")
        for name in ("input_height", "input_width", "width", "rows", "classes"):
            if not is_integer(getattr(self, name)):  # 96.0 passed the ranges, then torch and OpenCV failed on it
                raise ConfigError(f"{name} {getattr(self, name)!r}: must be an integer")
        if not (32 <= self.input_height <= 512 and self.input_height % 8 == 0):
            raise ConfigError(f"input_height {self.input_height}: must be a multiple of 8 in 32..512")
        if not (8 <= self.input_width <= 512 and self.input_width % 8 == 0):
            raise ConfigError(f"input_width {self.input_width}: must be a multiple of 8 in 8..512")
        if not 4 <= self.width <= 128:
            raise ConfigError(f"width {self.width}: must be in 4..128")
        if self.rows != N_ROWS or self.classes != N_CLASSES:
            raise ConfigError(f"a decoder reads {N_ROWS} rows of {N_CLASSES} classes, got {self.rows}x{self.classes}")
        if self.crop_geometry is None:
            geometry = replace(DEFAULT_GEOMETRY, width=self.input_width, height=self.input_height)
            object.__setattr__(self, "crop_geometry", geometry)
        if not isinstance(self.crop_geometry, CropGeometry):
            raise ConfigError(f"crop_geometry must be a CropGeometry, got {type(self.crop_geometry).__name__}")
        size = (self.crop_geometry.height, self.crop_geometry.width)
        if size != self.input_size:
            raise ConfigError(f"crop geometry {size[0]}x{size[1]} differs from the input size "
                              f"{self.input_height}x{self.input_width}")

    def same_network(self, other: DecoderConfig) -> bool:
        """True when `other` describes the same network (its crop geometry may differ)."""
        return replace(self, crop_geometry=other.crop_geometry) == other

    @property
    def input_size(self) -> tuple[int, int]:
        """(height, width) in pixels."""
        return (self.input_height, self.input_width)

    def to_json(self) -> dict:
        """JSON-ready dict, with the format tag."""
        return {"format": FORMAT, "format_version": FORMAT_VERSION, **asdict(self)}

    @classmethod
    def from_json(cls, data: dict) -> DecoderConfig:
        """Inverse of `to_json`.

        Raises:
            WeightsError: not a ledcomm decoder config, or an invalid one.
        """
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise WeightsError(f"not a ledcomm LED decoder config (expected format {FORMAT!r})")
        if data.get("format_version") != FORMAT_VERSION:
            version = data.get("format_version")
            raise WeightsError(f"decoder config format_version {version}; supported: {FORMAT_VERSION}")
        names = [f.name for f in fields(cls)]
        reject_unknown(data, ["format", "format_version", *names], "decoder config", WeightsError)
        values = {k: v for k, v in data.items() if k in names}
        try:
            if "crop_geometry" in values:
                values["crop_geometry"] = CropGeometry.from_dict(values["crop_geometry"])
            else:
                size = {"height": values.get("input_height", 96), "width": values.get("input_width", 32)}
                values["crop_geometry"] = replace(UNRECORDED_GEOMETRY, **size)
            return cls(**values)
        except (ConfigError, TypeError) as err:
            raise WeightsError(f"invalid decoder config: {err}") from None


def config_path(weights: Path) -> Path:
    """The JSON config that sits beside a weights file: `x.safetensors` / `x.onnx` → `x.json`."""
    return Path(weights).with_suffix(".json")


def read_config(weights: Path) -> DecoderConfig:
    """The config of a decoder weights file: the one a `.safetensors` file holds in its metadata
    (`save_network` puts it there, so weights and config are replaced together), else the JSON
    beside it (`.onnx` files, and `.safetensors` files written before the config went inside).

    Raises:
        WeightsError: the weights file or its config is missing, not JSON, or not a decoder config.
    """
    weights = require_file(weights, "decoder weights")  # before its config: the JSON beside is not what is missing
    inside = config_inside(weights, "decoder weights")
    if inside is not None:
        with in_file(weights):
            return DecoderConfig.from_json(inside)
    path = config_path(weights)
    if not path.is_file():
        raise WeightsError(f"decoder config {path} not found (it must sit beside {Path(weights).name})")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise WeightsError(f"decoder config {path} is not valid JSON: {err}") from None
    with in_file(path):
        return DecoderConfig.from_json(data)
