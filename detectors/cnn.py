"""The network LED decoders in torch: the small `cnn` and the `vgg16` reference.

Both end the same way: a stride-8 feature map (N, C, H/8, W/8) → flattened → one shared
fully connected feature vector → one linear head per row (8 heads of 7 classes).
"""

from __future__ import annotations

from dataclasses import replace

import torch
from torch import nn

from detectors.decoder_config import DecoderConfig
from ledcomm.errors import ConfigError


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
        return self.classify(self.shared(x))

    def classify(self, feats: torch.Tensor) -> torch.Tensor:
        """The shared feature vectors (N, hidden) → logits (N, rows, classes)."""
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

    def shared_features(self, x: torch.Tensor) -> torch.Tensor:
        return self.heads.shared(self.trunk(x))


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

    def shared_features(self, x: torch.Tensor) -> torch.Tensor:
        return self.heads.shared(self.features(x))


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

    def shared_features(self, x: torch.Tensor) -> torch.Tensor:
        """The feature vector (N, hidden) every row's head reads: `classify` of it is `forward(x)`."""
        return self.body.shared_features(x * (1.0 / 255.0) - 0.5)

    def classify(self, feats: torch.Tensor) -> torch.Tensor:
        """Logits (N, 8, 7) of `shared_features`."""
        return self.body.heads.classify(feats)


def build_network(config: DecoderConfig) -> DecoderNet:
    """A freshly initialised network for `config`."""
    return DecoderNet(config)


def crops_to_tensor(crops) -> torch.Tensor:
    """uint8 (N, H, W, 3) numpy → float32 (N, 3, H, W) tensor in 0..255."""
    return torch.from_numpy(crops).permute(0, 3, 1, 2).float()


def widen(net: DecoderNet, width: int) -> DecoderNet:
    """A wider `cnn` that computes what `net` does: the warm start of a larger decoder.

    Each conv stage keeps the old filters in its first channels; the new filters see every
    input channel, and no old channel reads a new one, so at the start the new channels
    change no output (the heads' weights on them are zero). Training then grows them.
    Batch-norm statistics of the old channels are kept. The new filters are drawn from
    torch's seeded generator, as a fresh network's are.

    Raises:
        ConfigError: `net` is not a `cnn`, or `width` is not larger than its width.
    """
    old = net.config
    if old.arch != "cnn":
        raise ConfigError(f"only a cnn decoder can be widened, not {old.arch}")
    if width <= old.width:
        raise ConfigError(f"width {width}: a widened cnn must be wider than its width {old.width}")
    wide = DecoderNet(replace(old, width=width))
    with torch.no_grad():
        for small, big in zip(net.body.trunk, wide.body.trunk, strict=True):
            s_conv, s_bn, b_conv, b_bn = small[0], small[1], big[0], big[1]
            cout, cin = s_conv.weight.shape[:2]
            b_conv.weight[:cout, cin:] = 0.0
            b_conv.weight[:cout, :cin] = s_conv.weight
            for name in ("weight", "bias", "running_mean", "running_var"):
                getattr(b_bn, name)[:cout] = getattr(s_bn, name)
            b_bn.num_batches_tracked.copy_(s_bn.num_batches_tracked)
        s_heads, b_heads = net.body.heads, wide.body.heads
        s_fc, b_fc = s_heads.shared[2], b_heads.shared[2]
        channels = net.body.trunk[-1][0].weight.shape[0]
        cells = s_fc.weight.shape[1] // channels
        b_fc.weight.zero_()
        b_fc.weight.view(b_fc.weight.shape[0], -1, cells)[:, :channels] = s_fc.weight.view(-1, channels, cells)
        b_fc.bias.copy_(s_fc.bias)
        b_heads.weight.copy_(s_heads.weight)
        b_heads.bias.copy_(s_heads.bias)
    return wide.train(net.training)
