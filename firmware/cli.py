"""`ledcomm robot`: run one robot's runtime on a backend.

Backends are found by name in `BACKENDS` ("module:function", imported only when used), so
the robot never loads what it does not drive. `sim` runs the robot against the lab's
simulator (`swarm.robot_sim`); the hardware backends (WS2812B tower, Pi camera, serial
motor board, message bus) will register here too.
"""

from __future__ import annotations

import argparse
import importlib

from detectors.cli import add_detector_imgsz_argument, add_mirror_filter_arguments

BACKENDS: dict[str, str] = {"sim": "swarm.robot_sim:run_robot"}
"""Backend name → "module:function"; the function takes the parsed arguments, returns a summary dict."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `ledcomm robot` (the lead adds --seed and --json)."""
    parser.add_argument("--backend", choices=tuple(BACKENDS), default="sim", help="hardware backend (default sim)")
    parser.add_argument("--duration", type=float, default=60.0, help="seconds to run (default 60)")
    parser.add_argument("--rats", type=int, default=1, help="sim: rats in the arena (default 1)")
    parser.add_argument("--perception", choices=("camera", "channel", "oracle"), default=None,
                        help="sim: how the robot perceives (default camera with the shipped weights, else oracle)")
    parser.add_argument("--policy", choices=("egoistic", "empathetic"), default="empathetic",
                        help="decision policy (default empathetic)")
    parser.add_argument("--detector", default=None, help="sim camera: YOLO weights (default: the shipped ones)")
    add_detector_imgsz_argument(parser, "sim camera")
    add_mirror_filter_arguments(parser, "the sim camera reads them", "--detector")
    parser.add_argument("--decoder", default=None, help="sim camera: decoder name or weights (default: shipped cnn)")


def run(args: argparse.Namespace) -> int:
    """Run the robot until the duration ends; print a summary (JSON with --json)."""
    import json

    from ledcomm.errors import ConfigError

    target = BACKENDS.get(args.backend)
    if target is None:
        raise ConfigError(f"--backend {args.backend!r} unknown; allowed: {', '.join(BACKENDS)}")
    module, func = target.split(":")
    summary = getattr(importlib.import_module(module), func)(args)
    if getattr(args, "json", False):
        print(json.dumps(summary))
    else:
        for key, value in summary.items():
            print(f"{key}: {value}")
    return 0
