"""The network LED decoders in torch: the small `cnn` and the `vgg16` reference.

Both end the same way: a stride-8 feature map (N, C, H/8, W/8) → flattened → one shared
fully connected feature vector → one linear head per row (8 heads of 7 classes).
"""

from __future__ import annotations

import torch
from torch import nn

from detectors.decoder_config import DecoderConfig


def _conv(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class RowHeads(nn.Module):
    """Feature map (N, C, H', W') → logits (N, rows, classes): one shared feature vector, one head per row.

    The tower does not fill the crop evenly (its place depends on the box's aspect ratio
    and on clipping at the frame edge), so rows are not tied to fixed bands of the
    feature map: a fully connected layer sees every position and each row's head reads
    the row it needs from the shared vector.
    """

    def __init__(self, in_features: int, rows: int, classes: int, hidden: int = 128, dropout: float = 0.2) -> None:
        super().__init__()
        self.rows, self.classes = rows, classes
        self.shared = nn.Sequential(nn.Flatten(), nn.Dropout(dropout), nn.Linear(in_features, hidden),
                                    nn.ReLU(inplace=True))
        self.weight = nn.Parameter(torch.randn(rows, hidden, classes) * hidden**-0.5)
        self.bias = nn.Parameter(torch.zeros(rows, classes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        feats = self.shared(x)  # (N, hidden)
        return torch.einsum("nf,rfc->nrc", feats, self.weight) + self.bias


class CnnDecoderNet(nn.Module):
    """Small decoder: 6 conv stages (stride 1, 2, 1, 2, 1, 2), ~24 M multiply-adds at 96×32, width 16."""

    def __init__(self, config: DecoderConfig) -> None:
        super().__init__()
        w = config.width
        self.trunk = nn.Sequential(
            _conv(3, w, 1), _conv(w, 2 * w, 2), _conv(2 * w, 2 * w, 1), _conv(2 * w, 4 * w, 2), _conv(4 * w, 4 * w, 1),
            _conv(4 * w, 4 * w, 2),
        )
        cells = (config.input_height // 8) * (config.input_width // 8)
        self.heads = RowHeads(4 * w * cells, config.rows, config.classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.heads(self.trunk(x))


class Vgg16DecoderNet(nn.Module):
    """torchvision's VGG16 conv stack (weights=None) with its last two pools dropped (stride 8)."""

    def __init__(self, config: DecoderConfig) -> None:
        super().__init__()
        from torchvision.models import vgg16

        layers = list(vgg16(weights=None).features)
        pools = [i for i, m in enumerate(layers) if isinstance(m, nn.MaxPool2d)]
        keep = [m for i, m in enumerate(layers) if i not in pools[-2:]]
        self.features = nn.Sequential(*keep, nn.Conv2d(512, 64, 1), nn.ReLU(inplace=True))
        cells = (config.input_height // 8) * (config.input_width // 8)
        self.heads = RowHeads(64 * cells, config.rows, config.classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.heads(self.features(x))


class DecoderNet(nn.Module):
    """Wraps an architecture with input normalisation: uint8-range float (N, 3, H, W) → logits (N, 8, 7).

    The input is RGB in 0..255 (float); scaling lives inside the network so that torch,
    ONNX and every caller feed the same thing.
    """

    def __init__(self, config: DecoderConfig) -> None:
        super().__init__()
        self.config = config
        self.body = CnnDecoderNet(config) if config.arch == "cnn" else Vgg16DecoderNet(config)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x * (1.0 / 255.0) - 0.5)


def build_network(config: DecoderConfig) -> DecoderNet:
    """A freshly initialised network for `config`."""
    return DecoderNet(config)


def crops_to_tensor(crops) -> torch.Tensor:
    """uint8 (N, H, W, 3) numpy → float32 (N, 3, H, W) tensor in 0..255."""
    return torch.from_numpy(crops).permute(0, 3, 1, 2).float()
