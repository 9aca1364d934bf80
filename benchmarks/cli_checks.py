"""What the benchmark scripts share at their command line: counts refused by argparse, inputs checked before
the work, and one way to report a user error.

A benchmark runs for minutes to hours, so everything it will read or write is checked before it starts:
a count below its least value is argparse's usage error; a dataset folder that is missing, no finished
dataset or without images in the split it reads, a weights file that is missing, and an output path that
cannot be written (`ledcomm.atomic.check_output_file`) raise a `LedcommError`, which `reports_errors`
prints as one line, `<script>: error: <message>`, exit 2, as argparse does. The scripts are no package:
they import this module from beside them (Python puts a script's folder on `sys.path`; the tests' loader,
`benchmark_script`, does the same).
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from ledcomm.cli import EXIT_USAGE
from ledcomm.errors import DatasetError, LedcommError, require_file, require_folder


def at_least(low: int) -> Callable[[str], int]:
    """The argparse type of an integer >= `low`: a count (`--seeds`, `--repeats`: 1) or one where 0 means none
    (`--workers`, `--temporal-trials`: 0). argparse prints the refusal as its usage error (exit 2)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {value}")
        return value

    parse.__name__ = f"integer >= {low}"
    return parse


def reports_errors(main: Callable[[Sequence[str] | None], int]) -> Callable[[Sequence[str] | None], int]:
    """Decorate a script's `main(argv) -> exit code`: a `LedcommError` it raises (a missing dataset, bad weights,
    an output that cannot be written) is printed as `<script>: error: <message>` on stderr and `main` returns 2,
    argparse's code of a usage error. Any other exception keeps its traceback: it is a bug to report."""
    script = Path(main.__code__.co_filename).name

    @functools.wraps(main)
    def run(argv: Sequence[str] | None = None) -> int:
        try:
            return main(argv)
        except LedcommError as err:
            print(f"{script}: error: {err}", file=sys.stderr)
            return EXIT_USAGE

    return run


def check_datasets(folders: Iterable[Path | str], option: str, splits: Sequence[str] = ("train", "val"),
                   holding: str = "images") -> list[dict]:
    """The dataset cards of `folders` (`datasets.manifest.load_manifest`), each checked before the work.

    Args:
        folders: dataset folders (`ledcomm render`).
        option: the argument that named them, for messages (`--data`).
        splits: the splits the script reads.
        holding: what those splits must hold at least one of, per the card's counts: `images` or `crops`.

    Raises:
        DatasetError: `{option}: dataset folder X not found` (or a file), no finished dataset (no card, or a
            corrupt one), or `{option} X: no images in its val split`.
    """
    from datasets.manifest import load_manifest

    cards = []
    for folder in folders:
        require_folder(folder, f"{option}: dataset folder")
        card = load_manifest(Path(folder))
        if not sum(card["counts"].get(holding, {}).get(s, 0) for s in splits):
            where = f"{splits[0]} split" if len(splits) == 1 else f"{' and '.join(splits)} splits"
            raise DatasetError(f"{option} {folder}: no {holding} in its {where}")
        cards.append(card)
    return cards


def check_weights(path: Path | str | None, option: str) -> Path | None:
    """`path` when it is a file (None passes: the shipped weights), else `WeightsError`: `{option} X not found`."""
    return None if path is None else require_file(path, option)
