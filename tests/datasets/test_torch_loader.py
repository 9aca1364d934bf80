"""Tests of datasets/torch_loader.py: the crop Dataset over a real dataset."""

import pytest
import torch
from torch.utils.data import DataLoader

from datasets.records import crop_records
from datasets.torch_loader import CropDataset
from ledcomm.errors import ConfigError, DatasetError


class TestCropDataset:
    def test_item(self, dataset):
        ds = CropDataset(dataset, "train")
        assert len(ds) == len(crop_records(dataset, "train")) > 0
        crop, rows, meta = ds[0]
        assert crop.shape == (3, 96, 32) and crop.dtype == torch.float32
        assert 0.0 <= float(crop.min()) and float(crop.max()) <= 1.0 and float(crop.max()) > 0.0
        assert rows.shape == (8,) and rows.dtype == torch.int64
        assert int(rows.min()) >= 0 and int(rows.max()) <= 6
        record = ds.records[0]
        assert [6 if r < 0 else r for r in record["rows"]] == rows.tolist()
        assert meta["crop"] == record["crop"] and meta["valid_message"] == record["valid_message"]
        assert meta["row_visibility"].shape == (8,)

    def test_batches_with_default_collate(self, dataset):
        loader = DataLoader(CropDataset(dataset, "train"), batch_size=4)
        crops, rows, meta = next(iter(loader))
        n = min(4, len(loader.dataset))
        assert crops.shape == (n, 3, 96, 32) and rows.shape == (n, 8)
        assert meta["height_px"].shape == (n,) and len(meta["crop"]) == n
        assert meta["conditions"]["distance_m"].shape == (n,)

    def test_transform_hook(self, dataset):
        ds = CropDataset(dataset, "train", transform=lambda x: 1.0 - x)
        plain = CropDataset(dataset, "train")
        assert torch.allclose(ds[0][0], 1.0 - plain[0][0])

    def test_min_height(self, dataset):
        all_ = CropDataset(dataset, "train")
        tall = CropDataset(dataset, "train", min_height_px=24.0)
        assert len(tall) == sum(r["height_px"] >= 24.0 for r in all_.records)
        assert all(m >= 24.0 for m in (r["height_px"] for r in tall.records))

    def test_errors(self, dataset, tmp_path):
        with pytest.raises(ConfigError, match="split must be one of train, val"):
            CropDataset(dataset, "test")
        with pytest.raises(ConfigError, match="min_height_px must be >= 0"):
            CropDataset(dataset, "train", min_height_px=-1)
        with pytest.raises(DatasetError, match=r"train\.jsonl: missing"):
            CropDataset(tmp_path, "train")

    def test_a_crop_of_another_size_is_named(self, dataset, tmp_path):
        """torch's batching used to fail on it with 'stack expects each tensor to be equal size', naming no file."""
        import shutil

        import numpy as np

        from datasets.io import write_png

        copy = tmp_path / "ds"
        shutil.copytree(dataset, copy)
        ds = CropDataset(copy, "train")
        path = copy / "crops" / "train" / ds.records[0]["crop"]
        write_png(path, np.zeros((20, 50, 3), np.uint8))
        with pytest.raises(DatasetError, match=rf"{path.name}: crop is 50x20, the dataset's crops are 32x96"):
            ds[0]
        assert ds[1][0].shape == (3, 96, 32)
