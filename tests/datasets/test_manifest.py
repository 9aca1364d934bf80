"""Tests of datasets/manifest.py: the dataset card of a real dataset, corrupt cards, verification."""

import json
import shutil

import pytest

from datasets.manifest import FORMAT, SCORED_MIN_HEIGHT_PX, load_manifest, verify_dataset
from datasets.records import crop_records
from ledcomm.errors import DatasetError
from sim_render.classes import CLASS_NAMES


class TestCard:
    def test_keys(self, dataset):
        card = load_manifest(dataset)
        assert card["format"] == FORMAT and card["classes"] == list(CLASS_NAMES)
        assert card["spec"]["seed"] == 5 and card["spec"]["images"] == 12 and card["preset"] == "nominal"
        assert set(card["run"]) >= {"started_utc", "finished_utc", "seconds", "workers"}
        assert "data.yaml" not in card["files"] and "crops/train.jsonl" in card["files"]

    def test_counts_match_histograms_and_records(self, dataset):
        card = load_manifest(dataset)
        counts, hist = card["counts"], card["histograms"]
        for split in ("train", "val"):
            assert sum(hist["labels"][split].values()) == counts["labels"][split]
            records = crop_records(dataset, split)
            assert len(records) == counts["crops"][split]
            assert sum(r["height_px"] >= SCORED_MIN_HEIGHT_PX for r in records) == counts["crops_scored"][split]
        n_crops = sum(counts["crops"].values())
        assert sum(hist["crop_rows"].values()) == 8 * n_crops
        for key in ("distance_m", "bearing_rad", "ambient", "blur_px", "occlusion", "exposure", "height_px"):
            assert sum(hist["crop_conditions"][key]["counts"]) == n_crops, key
        assert sum(hist["reflected_objects"].values()) == counts["reflected_objects"]

    def test_file_table_covers_every_file(self, dataset):
        card = load_manifest(dataset)
        on_disk = {p.relative_to(dataset).as_posix() for p in dataset.rglob("*") if p.is_file()}
        assert on_disk - set(card["files"]) == {"data.yaml", "manifest.json", ".ledcomm-lock"}


class TestLoadManifest:
    @pytest.mark.parametrize("text, message", [
        ("{not json", "corrupt dataset card, not valid JSON"),
        ('{"format": "other"}', "corrupt dataset card, not a 'ledcomm-dataset' manifest"),
        ('{"format": "ledcomm-dataset", "format_version": 1}', "missing key"),
        ("[1, 2]", "not a 'ledcomm-dataset' manifest"),
    ])
    def test_corrupt(self, tmp_path, text, message):
        (tmp_path / "manifest.json").write_text(text)
        with pytest.raises(DatasetError, match=message):
            load_manifest(tmp_path)

    def test_missing(self, tmp_path):
        with pytest.raises(DatasetError, match=r"manifest\.json: missing"):
            load_manifest(tmp_path)

    def test_future_version(self, dataset, tmp_path):
        card = load_manifest(dataset)
        card["format_version"] = 99
        (tmp_path / "manifest.json").write_text(json.dumps(card))
        with pytest.raises(DatasetError, match="dataset format version 99"):
            load_manifest(tmp_path)


    @pytest.mark.parametrize("change, message", [
        ({"format_version": True}, "dataset format version True"),
        ({"counts": {"crops": [9, 2]}}, r"counts.crops must map splits to counts, got \[9, 2\]"),
        ({"counts": {"images": {"train": "5"}}}, "counts.images must map splits to counts"),
    ])
    def test_hand_edited_fields(self, dataset, tmp_path, change, message):
        (tmp_path / "manifest.json").write_text(json.dumps({**load_manifest(dataset), **change}))
        with pytest.raises(DatasetError, match=message):
            load_manifest(tmp_path)


class TestVerifyDataset:
    def test_good(self, dataset):
        assert verify_dataset(dataset)["spec"]["seed"] == 5

    def test_a_card_listing_a_file_outside_the_folder_is_refused(self, dataset, tmp_path):
        import shutil

        copy = tmp_path / "ds"
        shutil.copytree(dataset, copy)
        card = load_manifest(copy)
        outside = tmp_path / "elsewhere.txt"
        outside.write_text("x")
        from datasets.io import sha256_file

        card["files"]["../elsewhere.txt"] = sha256_file(outside)  # the right hash: it passed before
        (copy / "manifest.json").write_text(json.dumps(card))
        with pytest.raises(DatasetError, match=r"lists '../elsewhere.txt', a file outside the dataset folder"):
            verify_dataset(copy)

    def test_changed_and_missing_file(self, dataset, tmp_path):
        copy = tmp_path / "copy"
        shutil.copytree(dataset, copy)
        image = sorted((copy / "images" / "train").glob("*.png"))[0]
        image.write_bytes(image.read_bytes() + b"x")
        with pytest.raises(DatasetError, match=rf"{image.name}: content differs from the dataset card"):
            verify_dataset(copy)
        image.unlink()
        with pytest.raises(DatasetError, match=rf"{image.name}: listed in the dataset card but missing"):
            verify_dataset(copy)
