"""The network LED decoders in torch: the small `cnn` and the `vgg16` reference.

Both end the same way: features (N, C, H', W') → one feature vector per LED row (the
feature map is cut into 8 horizontal bands, each averaged and max-pooled across the
band) → a 1-D convolution across rows for context → one linear head per row (7 classes).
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


def _band_tables(cells: int, rows: int, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    """Cut `cells` feature rows into `rows` equal bands (fractional at the edges when they do not divide).

    Returns:
        weights: (rows, cells), each band's share of each cell, rows summing to 1 (for the band mean).
        mask: (rows, cells), 0 where a cell overlaps the band and -inf elsewhere (for the band max).
    """
    edges = [r * cells / rows for r in range(rows + 1)]
    overlap = [[max(0.0, min(edges[r + 1], i + 1) - max(edges[r], i)) for i in range(cells)] for r in range(rows)]
    weights = torch.tensor(overlap, device=device)
    weights = weights / weights.sum(dim=1, keepdim=True)
    mask = torch.where(weights > 1e-6, 0.0, float("-inf"))
    return weights, mask


class RowHeads(nn.Module):
    """Feature map (N, C, H', W') → logits (N, rows, classes), one linear head per row."""

    def __init__(self, channels: int, rows: int, classes: int, hidden: int = 64) -> None:
        super().__init__()
        self.rows = rows
        self.context = nn.Sequential(nn.Conv1d(2 * channels, hidden, 3, padding=1), nn.ReLU(inplace=True))
        self.weight = nn.Parameter(torch.randn(rows, hidden, classes) * hidden**-0.5)
        self.bias = nn.Parameter(torch.zeros(rows, classes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        weights, mask = _band_tables(x.shape[2], self.rows, x.device)
        mean = x.mean(dim=3) @ weights.T  # (N, C, rows)
        peak = (x.amax(dim=3).unsqueeze(2) + mask).amax(dim=3)  # (N, C, rows)
        per_row = torch.cat([mean, peak], dim=1)  # (N, 2C, rows)
        feats = self.context(per_row)  # (N, hidden, rows)
        return torch.einsum("nfr,rfc->nrc", feats, self.weight) + self.bias


class CnnDecoderNet(nn.Module):
    """Small decoder: 5 conv stages (stride 1, 2, 1, 2, 1), ~22 M multiply-adds at 96×32, width 16."""

    def __init__(self, config: DecoderConfig) -> None:
        super().__init__()
        w = config.width
        self.trunk = nn.Sequential(
            _conv(3, w, 1), _conv(w, 2 * w, 2), _conv(2 * w, 2 * w, 1), _conv(2 * w, 4 * w, 2), _conv(4 * w, 4 * w, 1)
        )
        self.heads = RowHeads(4 * w, config.rows, config.classes)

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
        self.features = nn.Sequential(*keep)
        self.heads = RowHeads(512, config.rows, config.classes, hidden=128)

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
