"""`ledcomm render`: generate a dataset folder (detection images + LED tower crops) and/or a preview sheet.

Light at import: the heavy modules load inside `run`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ledcomm.atomic import check_output_file, output_path
from ledcomm.errors import ConfigError

EPILOG = """\
examples:
  ledcomm render --out data/nominal --images 2000 --seed 1 --workers 2
  ledcomm render --out data/hard --images 500 --preset hard --preview data/hard.png
  ledcomm render --preview sheet.png --preset hard          # 12 samples, no dataset

Rerunning the same command after an interruption finishes the dataset; a folder that
holds a dataset of another seed, size, split, preset or version is refused unless
--overwrite. Every file is the same for any --workers."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `ledcomm render` (the lead adds --seed and --json)."""
    parser.epilog = EPILOG
    parser.add_argument("--out", type=output_path, default=None, metavar="DIR",
                        help="dataset folder to write (created if missing)")
    parser.add_argument("--images", type=int, default=None, metavar="N",
                        help="number of images (required with --out; >= 1); with --preview alone, the samples "
                             "on the sheet (default 12)")
    parser.add_argument("--preset", default="nominal", metavar="NAME|FILE.yaml",
                        help="render preset (nominal, hard) or a YAML config file (default: nominal)")
    parser.add_argument("--workers", type=int, default=1, metavar="K",
                        help="rendering processes (default: 1); files are identical for any K")
    parser.add_argument("--split", type=float, default=0.9, metavar="F",
                        help="share of images that go to train, in (0, 1] (default: 0.9)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace a dataset of another spec (or a corrupt one) in DIR")
    parser.add_argument("--preview", type=Path, default=None, metavar="FILE.png",
                        help="also write a contact sheet of the first samples; alone, render --images samples "
                             "(default 12) to the sheet and no dataset")


def _check_args(args: argparse.Namespace) -> None:
    """User errors, found before anything is rendered or written."""
    if args.out is None and args.preview is None:
        raise ConfigError("give --out DIR to write a dataset and/or --preview FILE.png for a contact sheet")
    if args.out is not None and args.images is None:
        raise ConfigError("--images: required with --out (number of images, >= 1)")
    if args.images is not None and args.images < 1:
        raise ConfigError(f"--images: must be >= 1, got {args.images}")
    if args.workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {args.workers}")
    if not 0.0 < args.split <= 1.0:
        raise ConfigError(f"--split: the train fraction must be in (0, 1], got {args.split}")
    if args.seed < 0:
        raise ConfigError(f"--seed: must be >= 0 for a dataset, got {args.seed}")
    if args.preview is not None:
        if args.out is not None and args.preview.expanduser().resolve().is_relative_to(args.out.expanduser().resolve()):
            raise ConfigError(f"--preview {args.preview}: inside the dataset folder --out {args.out}, where it could "
                              "replace a dataset file; write the sheet elsewhere")
        check_output_file(args.preview.expanduser(), "--preview (the contact sheet)", (".png",))


def run(args: argparse.Namespace) -> int:
    """Run `ledcomm render`; returns the exit code (user errors raise `LedcommError`)."""
    _check_args(args)
    from datasets.generate import DatasetSpec, generate
    from datasets.preview import PREVIEW_SAMPLES, write_preview
    from sim_render.config import load_config

    config = load_config(args.preset)
    summary: dict = {"preset": str(args.preset), "seed": args.seed}
    if args.out is not None:
        spec = DatasetSpec(config=config, n_images=args.images, seed=args.seed, train_fraction=args.split,
                           preset=str(args.preset))
        result = generate(spec, args.out, workers=args.workers, overwrite=args.overwrite,
                          progress=sys.stderr.isatty())
        summary.update(result.to_json())
        empty = [split for split, n in result.counts["images"].items() if n == 0]
        if empty:
            summary["warnings"] = [f"no {split} images: YOLO training needs both splits (raise --images or "
                                   f"move --split away from {args.split})" for split in empty]
    if args.preview is not None:
        n = PREVIEW_SAMPLES if args.images is None else min(PREVIEW_SAMPLES, args.images)
        summary["preview"] = str(write_preview(config, args.seed, args.preview, n_samples=n))
        summary["preview_samples"] = n
    if args.json:
        print(json.dumps(summary))
    else:
        print(_text(summary))
        for warning in summary.get("warnings", []):
            print(f"ledcomm render: warning: {warning}", file=sys.stderr)
    return 0


def _text(summary: dict) -> str:
    lines = []
    if "out" in summary:
        c = summary["counts"]
        state = ("already complete" if summary["already_complete"]
                 else "resumed and finished" if summary["resumed"] else "written")
        lines.append(f"dataset {summary['out']}: {state} in {summary['seconds']:.1f} s "
                     f"({summary['workers']} worker(s))")
        lines.append(f"  images train {c['images']['train']}, val {c['images']['val']}; "
                     f"labels {c['labels']['train'] + c['labels']['val']}; "
                     f"crops {c['crops']['train'] + c['crops']['val']} "
                     f"({c['crops_scored']['train'] + c['crops_scored']['val']} scored); "
                     f"reflected objects {c['reflected_objects']}")
    if "preview" in summary:
        lines.append(f"preview {summary['preview']} ({summary['preview_samples']} samples)")
    return "\n".join(lines)
