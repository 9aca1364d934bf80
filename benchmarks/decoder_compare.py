"""Decoders side by side on the same crops: rows and messages read, paired differences, cost.

Every decoder reads the same labelled tower crops of each dataset (cut the way the first
decoder was trained; all must agree). Per dataset and decoder: row accuracy and message
accuracy over the scored crops (tower >= 24 px, as `ledcomm evaluate` scores them, messages
decoded at the pipeline's row-confidence threshold), wrong messages that pass the check, and
— against the first decoder, paired by crop — the difference in row and message accuracy with
a 95 % bootstrap interval (crops resampled). The rows are also split at the label's 50 %
visibility line: rows 30–70 % visible ("half_visible") against the rest, per tower height bin.
Also each decoder's parameters, multiply-adds per crop and torch latency per crop at batch 1
and 32 (one thread), since the robot's Raspberry Pi must decode at camera rate.

`--views plain,flip` adds an arm that reads with the first decoder averaged over altered copies
of each crop (a test-time augmentation): `flip` its mirror image, `left1` / `right1` / `up1` /
`down1` the crop moved by one pixel (the edge repeated). Each `--views` is one more arm, paired
against the first decoder read plainly; its latency covers all its views.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/decoder_compare.py \\
        --weights detectors/weights/cnn.safetensors data/weights/exp_w24.safetensors \\
        --data data/eval_nominal_big data/eval_hard_big --out benchmarks/results/decoder_width.json
    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/decoder_compare.py --weights detectors/weights/cnn.safetensors \\
        --views plain,flip --views plain,flip,up1,down1 --data data/eval_nominal_big data/eval_hard_big \\
        --out benchmarks/results/decoder_views.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from cli_checks import check_datasets, check_weights, reports_errors  # beside the script

from detectors.scoring import paired_difference
from ledcomm.atomic import output_path


def multiply_adds(net, input_size: tuple[int, int]) -> int:
    """Multiply-adds of one crop through `net`'s conv and linear layers (forward hooks on a zero crop)."""
    import torch

    total = 0

    def count(module, inputs, output):
        nonlocal total
        if isinstance(module, torch.nn.Conv2d):
            k = module.kernel_size[0] * module.kernel_size[1] * module.in_channels // module.groups
            total += output.numel() * k
        elif isinstance(module, torch.nn.Linear):
            total += module.in_features * module.out_features

    hooks = [m.register_forward_hook(count) for m in net.modules() if isinstance(m, (torch.nn.Conv2d, torch.nn.Linear))]
    with torch.no_grad():
        net(torch.zeros(1, 3, *input_size))
    for h in hooks:
        h.remove()
    return total + net.body.heads.weight.numel()  # the per-row heads are an einsum, not a Linear


def latency_ms(decoder, crops: np.ndarray, batch: int, repeats: int = 30) -> float:
    """Median wall time per crop of `decoder.decode` at `batch` crops, ms."""
    x = np.ascontiguousarray(crops[:batch])
    decoder.decode(x)  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        decoder.decode(x)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times)) / len(x)


def _shift(crops: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """(N, H, W, 3) crops moved by (dy, dx) pixels, the edge rows / columns repeated into the gap."""
    h, w = crops.shape[1:3]
    rows = np.clip(np.arange(h) - dy, 0, h - 1)
    cols = np.clip(np.arange(w) - dx, 0, w - 1)
    return np.ascontiguousarray(crops[:, rows][:, :, cols])


VIEWS = {
    "plain": lambda x: x,
    "flip": lambda x: np.ascontiguousarray(x[:, :, ::-1]),
    "left1": lambda x: _shift(x, 0, -1),
    "right1": lambda x: _shift(x, 0, 1),
    "up1": lambda x: _shift(x, -1, 0),
    "down1": lambda x: _shift(x, 1, 0),
}
"""Test-time views of a batch of crops (`--views`)."""


def parse_views(text: str) -> tuple[str, ...]:
    """`plain,flip` → ("plain", "flip").

    Raises:
        ConfigError: an unknown, repeated or missing view name.
    """
    from ledcomm.errors import ConfigError

    names = tuple(v.strip() for v in text.split(","))
    bad = [v for v in names if v not in VIEWS]
    if bad or len(set(names)) != len(names):
        raise ConfigError(f"--views {text!r}: give distinct names from {', '.join(VIEWS)}, comma-separated")
    return names


class ViewAverage:
    """A decoder that reads each crop as `decoder` does, averaged over `views` of it (one batch)."""

    def __init__(self, decoder, views: tuple[str, ...]) -> None:
        self.decoder, self.views = decoder, views
        self.net, self.geometry = decoder.net, decoder.geometry

    def decode(self, crops: np.ndarray):
        from detectors.led_decoder import DecoderOutput

        probs = self.decoder.decode(np.concatenate([VIEWS[v](crops) for v in self.views])).probs
        return DecoderOutput(probs.reshape(len(self.views), len(crops), *probs.shape[1:]).mean(axis=0))


HALF_VISIBLE = (0.3, 0.7)
"""Rows whose visible share lies in [low, high): near the 50 % line where the label turns."""

HEIGHT_BINS_PX = (24.0, 48.0, 96.0, float("inf"))
"""Tower heights (px in the frame) the half-visible split is reported by, from the scored minimum."""


def half_visible_split(ok: np.ndarray, visibility: np.ndarray, heights_px: np.ndarray) -> list[dict]:
    """Per height bin: rows, errors and accuracy of the half-visible rows and of the others.

    Args:
        ok: bool (N, 8) row read right. visibility: (N, 8) visible shares. heights_px: (N,).
    """
    band = (visibility >= HALF_VISIBLE[0]) & (visibility < HALF_VISIBLE[1])
    height = np.broadcast_to(np.asarray(heights_px, float)[:, None], ok.shape)
    out = []
    for lo, hi in zip(HEIGHT_BINS_PX[:-1], HEIGHT_BINS_PX[1:], strict=True):
        size = (height >= lo) & (height < hi)
        entry = {"height_px": [lo, None if np.isinf(hi) else hi]}
        for name, mask in (("half_visible", band & size), ("other", ~band & size)):
            n = int(mask.sum())
            entry[name] = {"rows": n, "errors": int((~ok[mask]).sum()),
                           "row_accuracy": float(ok[mask].mean()) if n else None}
        out.append(entry)
    return out


def compare(weights: list[Path], data: list[Path], seed: int = 0, views: list[tuple[str, ...]] = ()) -> dict:
    """The figures of the module docstring: one arm per decoder of `weights`, then one per `views` (the first
    decoder averaged over those views of each crop)."""
    from detectors.evaluate import load_split_crops
    from detectors.led_decoder import MIN_ROW_CONFIDENCE
    from detectors.network_decoder import TorchDecoder
    from detectors.scoring import SCORED_MIN_HEIGHT_PX, decode_outcomes, message_in_view
    from ledcomm.errors import ConfigError

    decoders = [TorchDecoder.load(w) for w in weights]
    decoders += [ViewAverage(decoders[0], v) for v in views]
    labels = [str(w) for w in weights] + [f"{weights[0]} views {'+'.join(v)}" for v in views]
    geometry = decoders[0].geometry
    if any(d.geometry != geometry for d in decoders):
        raise ConfigError("the decoders read crops cut different ways; compare decoders of one crop geometry")
    rng = np.random.default_rng(seed)
    out = {"decoders": [], "datasets": []}
    for label, d in zip(labels, decoders, strict=True):
        net = d.net
        out["decoders"].append({"weights": label, "width": net.config.width,
                                "parameters": int(sum(p.numel() for p in net.parameters())),
                                "multiply_adds": multiply_adds(net, net.config.input_size)})
    for folder in data:
        crops = load_split_crops(folder, "all", geometry)
        scored = crops.heights_px >= SCORED_MIN_HEIGHT_PX
        in_view = scored & message_in_view(crops.rows, crops.messages)
        rows_ok, msg_ok, rows = [], [], []
        for d in decoders:
            result = d.decode(crops.images)
            rows_ok.append(result.symbols[scored] == crops.rows[scored])
            correct, undetected = decode_outcomes(result.read(MIN_ROW_CONFIDENCE), crops.messages)
            msg_ok.append(correct[in_view])
            rows.append({"row_accuracy": float(rows_ok[-1].mean()), "message_accuracy": float(msg_ok[-1].mean()),
                         "wrong_message_passing_check": int(undetected[scored].sum())})
            if crops.visibility is not None:
                rows[-1]["by_visibility"] = half_visible_split(rows_ok[-1], crops.visibility[scored],
                                                               crops.heights_px[scored])
        for k in range(1, len(decoders)):
            rows[k]["row_accuracy_minus_first"] = paired_difference(rows_ok[0], rows_ok[k], rng)
            rows[k]["message_accuracy_minus_first"] = paired_difference(msg_ok[0], msg_ok[k], rng)
        out["datasets"].append({"data": str(folder), "scored_crops": int(scored.sum()),
                                "valid_message_crops": int(in_view.sum()), "decoders": rows})
    sample = crops.images
    for entry, d in zip(out["decoders"], decoders, strict=True):
        entry["ms_per_crop_batch1"] = latency_ms(d, sample, 1)
        entry["ms_per_crop_batch32"] = latency_ms(d, sample, 32)
    return out


@reports_errors
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--weights", type=Path, nargs="+", required=True,
                   help="decoder .safetensors files; the first is the one the others are paired against")
    p.add_argument("--data", type=Path, nargs="+", required=True, help="labelled dataset folders (ledcomm render)")
    p.add_argument("--views", action="append", default=[], metavar="NAME,NAME",
                   help="one more arm: the first decoder averaged over these views of each crop "
                        f"({', '.join(VIEWS)}); repeat for more arms")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    p.add_argument("--out", type=output_path, default=None, help="write the figures here as JSON")
    args = p.parse_args(argv)
    import torch

    from ledcomm.atomic import atomic_write_bytes, check_output_file

    views = [parse_views(v) for v in args.views]
    if args.out is not None:
        check_output_file(args.out, "--out", (".json",))  # everything before the work, not after it
    for w in args.weights:
        check_weights(w, "--weights")
    check_datasets(args.data, "--data", holding="crops")
    torch.set_num_threads(1)
    result = compare(args.weights, args.data, args.seed, views)
    for e in result["decoders"]:
        print(f"{e['weights']}: width {e['width']}, {e['parameters']:,} parameters, "
              f"{e['multiply_adds'] / 1e6:.1f} M multiply-adds, {e['ms_per_crop_batch1']:.2f} ms/crop at batch 1, "
              f"{e['ms_per_crop_batch32']:.2f} at 32")
    for ds in result["datasets"]:
        print(f"{ds['data']} ({ds['scored_crops']} scored crops, {ds['valid_message_crops']} with a whole message):")
        for e, r in zip(result["decoders"], ds["decoders"], strict=True):
            line = (f"  {Path(e['weights']).name}: rows {100 * r['row_accuracy']:.2f} %, "
                    f"messages {100 * r['message_accuracy']:.2f} %, wrong passing {r['wrong_message_passing_check']}")
            for key, label in (("row_accuracy_minus_first", "rows"), ("message_accuracy_minus_first", "messages")):
                if key in r:
                    v, (lo, hi) = r[key]["value"], r[key]["ci95"]
                    line += f"; {label} {100 * v:+.2f} pts [{100 * lo:+.2f}, {100 * hi:+.2f}]"
            print(line)
            for b in r.get("by_visibility", []):
                lo, hi = b["height_px"]
                band, other = b["half_visible"], b["other"]
                size = f"{lo:g}+" if hi is None else f"{lo:g}-{hi:g}"
                print(f"    towers {size} px: rows 30-70 % visible "
                      f"{band['errors']} wrong of {band['rows']}, the others {other['errors']} of {other['rows']}")
    if args.out is not None:
        atomic_write_bytes(args.out, (json.dumps(result, indent=2) + "\n").encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
