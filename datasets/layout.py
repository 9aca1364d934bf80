"""Where every file of a dataset folder lives (see DESIGN.md "On-disk formats").

One `DatasetLayout` names every path, so the writer, the loaders and the checkers agree:

```
DIR/data.yaml                     ultralytics YOLO config (absolute `path`, no `download:`)
DIR/images/{train,val}/NNNNNN.png full frames, RGB PNG
DIR/labels/{train,val}/NNNNNN.txt YOLO labels: `cls cx cy w h`, normalised, real objects only
DIR/crops/{train,val}/NNNNNN_tK.png   LED tower crops of real towers (see `datasets.crops`)
DIR/crops/{train,val}.jsonl       one JSON line per crop (truth and conditions)
DIR/reflections/{train,val}.jsonl one JSON line per image: reflected objects and towers
DIR/manifest.json                 the dataset card, written last: its presence means "complete"
DIR/.ledcomm-work/                resume state while a run is in progress (removed at the end)
DIR/.ledcomm-lock                 empty; a writer holds an flock on it (not part of the dataset)
```
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

SPLITS: tuple[str, ...] = ("train", "val")

IMAGE_SUFFIX = ".png"
LABEL_SUFFIX = ".txt"
MIN_INDEX_DIGITS = 6
"""Image names are zero-padded sample indices, at least this many digits."""

WORK_DIR_NAME = ".ledcomm-work"
LOCK_NAME = ".ledcomm-lock"
"""Empty file a writer holds an flock on, so two runs never write one folder at once; kept (hidden)."""

DATASET_ENTRIES: tuple[str, ...] = (
    "data.yaml",
    "manifest.json",
    "images",
    "labels",
    "crops",
    "reflections",
    WORK_DIR_NAME,
)
"""Every top-level entry a dataset owns; `--overwrite` removes these and nothing else."""


def index_digits(n_images: int) -> int:
    """Digits of the zero-padded image names for a dataset of `n_images` images."""
    return max(MIN_INDEX_DIGITS, len(str(max(n_images - 1, 0))))


@dataclass(frozen=True)
class DatasetLayout:
    """Paths inside one dataset folder.

    Attributes:
        root: the dataset folder (made absolute).
    """

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root).expanduser().absolute())

    @property
    def data_yaml(self) -> Path:
        return self.root / "data.yaml"

    @property
    def manifest(self) -> Path:
        return self.root / "manifest.json"

    @property
    def lock(self) -> Path:
        return self.root / LOCK_NAME

    @property
    def work(self) -> Path:
        return self.root / WORK_DIR_NAME

    @property
    def work_spec(self) -> Path:
        """Identity of the run in progress (written before any rendering)."""
        return self.work / "spec.json"

    def shard_record(self, shard: int) -> Path:
        """Completion marker of one shard: the per-sample records of all its samples."""
        return self.work / f"shard-{shard:06d}.json"

    def images(self, split: str) -> Path:
        return self.root / "images" / split

    def labels(self, split: str) -> Path:
        return self.root / "labels" / split

    def crops(self, split: str) -> Path:
        return self.root / "crops" / split

    def crops_jsonl(self, split: str) -> Path:
        return self.root / "crops" / f"{split}.jsonl"

    def reflections_jsonl(self, split: str) -> Path:
        return self.root / "reflections" / f"{split}.jsonl"

    def output_dirs(self) -> list[Path]:
        """Every folder the writer puts files in."""
        dirs = [self.root, self.work, self.root / "crops", self.root / "reflections"]
        for split in SPLITS:
            dirs += [self.images(split), self.labels(split), self.crops(split)]
        return dirs

    def relative(self, path: Path) -> str:
        """`path` relative to the root, POSIX style (the keys of the manifest's file table)."""
        return Path(path).relative_to(self.root).as_posix()
