"""torch `Dataset` of LED tower crops for training the decoders (the only module of ours that imports torch here).

Each item is `(crop, rows, meta)`:
* `crop`: float32 tensor (3, H, W), RGB in [0, 1] (after `transform`, if given);
* `rows`: int64 tensor (8,), the decoder class per row, 0..5 a colour, 6 (`NOT_VISIBLE`) for
  rows that are off, hidden, dead or under half visible;
* `meta`: dict that the default collate batches — `crop`, `image` (names), `height_px`,
  `scored` (tower >= 24 px tall), `valid_message`, `message` (`str(Message)` or ""),
  `row_visibility` (float32 (8,)) and the numeric `conditions`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from datasets.io import read_png
from datasets.layout import SPLITS, DatasetLayout
from datasets.manifest import SCORED_MIN_HEIGHT_PX, crop_geometry
from datasets.records import crop_records, row_labels, true_message
from ledcomm.errors import ConfigError, DatasetError


class CropDataset(Dataset):
    """LED tower crops of one split of a dataset folder.

    Args:
        root: the dataset folder.
        split: `"train"` or `"val"`.
        transform: optional hook `f(crop) -> crop` on the float tensor (3, H, W), e.g. augmentation.
        min_height_px: keep only crops whose tower is at least this tall in the full frame.

    Raises:
        ConfigError: unknown split or negative `min_height_px`.
        DatasetError: missing or malformed `crops/{split}.jsonl`; on reading a crop, one that is missing,
            unreadable, or not the size the dataset card's crop geometry gives (the file named).
    """

    def __init__(self, root: Path, split: str = "train", transform: Callable | None = None,
                 min_height_px: float = 0.0) -> None:
        if split not in SPLITS:
            raise ConfigError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
        if not min_height_px >= 0:
            raise ConfigError(f"min_height_px must be >= 0, got {min_height_px!r}")
        self.layout = DatasetLayout(root)
        self.split = split
        self.transform = transform
        self.records = [r for r in crop_records(self.layout.root, split) if r["height_px"] >= min_height_px]
        if self.layout.manifest.is_file():  # a finished dataset: every crop has its card's size
            geometry = crop_geometry(self.layout.root)
            self.size: tuple[int, int] | None = (geometry.height, geometry.width)
        else:
            self.size = None

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor, dict]:
        record = self.records[index]
        path = self.layout.crops(self.split) / record["crop"]
        try:
            image = read_png(path)
        except OSError:
            raise DatasetError(f"{path}: crop image missing or unreadable") from None
        if self.size is not None and image.shape[:2] != self.size:  # else torch's batching fails, naming no file
            raise DatasetError(f"{path}: crop is {image.shape[1]}x{image.shape[0]}, the dataset's crops are "
                               f"{self.size[1]}x{self.size[0]}")
        crop = torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1))).float().div_(255.0)
        if self.transform is not None:
            crop = self.transform(crop)
        rows = torch.tensor(row_labels(record["rows"]), dtype=torch.int64)
        message = true_message(record)
        meta = {
            "crop": record["crop"],
            "image": record["image"],
            "height_px": float(record["height_px"]),
            "scored": record["height_px"] >= SCORED_MIN_HEIGHT_PX,
            "valid_message": bool(record["valid_message"]),
            "message": "" if message is None else str(message),
            "row_visibility": torch.tensor(record["row_visibility"], dtype=torch.float32),
            "conditions": {k: float(v) for k, v in record["conditions"].items()
                           if isinstance(v, (int, float))},
        }
        return crop, rows, meta
