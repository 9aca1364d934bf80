"""`ledcomm bench`: signal robustness sweeps, plots, report and channel model (light module; work is lazy)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ledcomm.atomic import output_path
from ledcomm.errors import ConfigError


def _weights_item(text: str) -> tuple[str, Path]:
    name, sep, path = text.partition("=")
    if not sep or not name.strip() or not path.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=PATH (e.g. vgg16=runs/vgg16.safetensors), got {text!r}")
    return name.strip(), Path(path.strip())


def _names(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of `ledcomm bench`."""
    from detectors.bench_sweeps import SWEEP_NAMES

    p.epilog = (f"factors and grids: {', '.join(SWEEP_NAMES)}\n"
                "outputs in OUT: results.json, summary.md, channel.json, plots/*.png, points/ (one file per scene "
                "point; a rerun resumes).\n\n"
                "example: ledcomm bench --out runs/bench --quick --decoders cnn,classical --factors distance,ambient")
    p.add_argument("--out", type=output_path, required=True, metavar="DIR",
                   help="output directory (resumed when it exists)")
    p.add_argument("--quick", action="store_true", help="small sweeps and 8 samples per point (CI size)")
    p.add_argument("--decoders", type=_names, default=None, metavar="A,B",
                   help="decoders: cnn, vgg16, classical (default: cnn, classical, and every decoder given --weights)")
    p.add_argument("--weights", type=_weights_item, action="append", default=[], metavar="NAME=PATH",
                   help="weights of a decoder (repeatable); vgg16 needs one, cnn defaults to the shipped weights")
    p.add_argument("--detector", type=Path, default=None, metavar="PATH",
                   help="detector weights (.pt or .onnx; default: the shipped detector)")
    p.add_argument("--no-detector", action="store_true",
                   help="bench the decoders on true tower boxes only (no recall or end-to-end figures)")
    from detectors.cli import add_detector_imgsz_argument, add_mirror_filter_arguments

    add_detector_imgsz_argument(p, "end to end")
    add_mirror_filter_arguments(p, "their towers are read", "--detector")
    p.add_argument("--factors", type=_names, default=None, metavar="A,B", help="factors and grids (default: all)")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help="samples per point (default: 8 with --quick, else 100)")
    p.add_argument("--workers", type=int, default=1, metavar="K", help="processes rendering points (default 1)")
    p.add_argument("--channel-decoder", default=None, metavar="NAME",
                   help="decoder the channel model describes (default: cnn when benched)")
    p.add_argument("--no-temporal", action="store_true", help="skip the frames-until-read sweep")
    p.add_argument("--fps", type=float, default=30.0, help="camera rate of the temporal sweep (default 30)")


def config_from_args(args: argparse.Namespace):
    """A `BenchConfig` from parsed arguments (validated; raises ConfigError / WeightsError)."""
    from detectors.bench import BenchConfig
    from detectors.cli import mirror_filter_choice

    weights: dict[str, Path] = {}
    for name, path in args.weights:
        if name in weights:
            raise ConfigError(f"weights: {name} given twice")
        weights[name] = path
    if args.no_detector and args.detector is not None:
        raise ConfigError("--detector and --no-detector exclude each other")
    if args.no_detector and args.mirror_filter is not None:
        raise ConfigError("--mirror-filter and --no-detector exclude each other")
    if args.no_detector and args.detector_imgsz is not None:
        raise ConfigError("--detector-imgsz and --no-detector exclude each other")
    return BenchConfig(
        out=args.out, quick=args.quick, decoders=None if args.decoders is None else tuple(args.decoders),
        weights=weights, detector=args.detector, mirror_filter=mirror_filter_choice(args),
        detector_imgsz=args.detector_imgsz, end_to_end=not args.no_detector,
        factors=None if args.factors is None else tuple(args.factors), samples=args.samples, workers=args.workers,
        seed=args.seed, channel_decoder=args.channel_decoder, temporal=not args.no_temporal, fps=args.fps,
        progress=True,
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """`ledcomm bench`: run (or resume) the bench and print where the outputs are."""
    from detectors.bench import run_bench

    config = config_from_args(args)
    result = run_bench(config)
    r = result.results
    check = r["channel"]["check"]
    data = {"out": str(result.out), "files": [str(f) for f in result.files], "timing": r["timing"],
            "channel_check_passed": check["passed"], "summary": str(result.out / "summary.md")}
    if getattr(args, "json", False):
        print(json.dumps(data))
    else:
        print((result.out / "summary.md").read_text())
        print(f"wrote {len(result.files)} files to {result.out}")
    return 0
