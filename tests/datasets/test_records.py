"""Tests of datasets/records.py: reading crop and reflection lines back."""

import json
import shutil

import pytest

from datasets.records import crop_records, read_jsonl, reflection_records, row_labels, true_message
from ledcomm.codec import decode
from ledcomm.errors import DatasetError
from ledcomm.frame import LedFrame
from ledcomm.palette import NOT_VISIBLE


class TestCropRecords:
    def test_real_dataset(self, dataset):
        records = crop_records(dataset, "train") + crop_records(dataset, "val")
        assert records
        for r in records:
            assert len(r["rows"]) == 8 and len(r["row_visibility"]) == 8
            assert all(r["rows"][i] == -1 or r["rows"][i] == r["frame"][i] for i in range(8))
            message = true_message(r)
            if message is not None:
                assert decode(LedFrame(tuple(r["frame"]))) == message
            assert {"distance_m", "bearing_rad", "elevation_rad", "ambient", "reflection", "blur_px", "noise",
                    "occlusion", "exposure"} <= set(r["conditions"])

    def test_reflection_lines_one_per_image(self, dataset):
        lines = reflection_records(dataset, "train")
        assert len(lines) == len(list((dataset / "images" / "train").glob("*.png")))
        assert all(line["image"].endswith(".png") for line in lines)

    def test_bad_lines(self, tmp_path):
        (tmp_path / "crops").mkdir()
        path = tmp_path / "crops" / "train.jsonl"
        path.write_text('{"crop": "a.png"}\n')
        with pytest.raises(DatasetError, match=r"train\.jsonl:1: crop line lacks image"):
            crop_records(tmp_path, "train")
        good = {"crop": "a.png", "image": "a.png", "rows": [0] * 7 + [9], "row_visibility": [1.0] * 8,
                "valid_message": False, "message": None, "height_px": 3.0, "conditions": {}}
        path.write_text(json.dumps(good) + "\n")
        with pytest.raises(DatasetError, match=r"rows must be 8 ints in -1\.\.5"):
            crop_records(tmp_path, "train")
        path.write_text(json.dumps(good) + "\n[1]\n")
        with pytest.raises(DatasetError, match=r"train\.jsonl:2: expected a JSON object"):
            read_jsonl(path)
        path.write_text("{oops\n")
        with pytest.raises(DatasetError, match=r"train\.jsonl:1: not valid JSON"):
            read_jsonl(path)
        path.write_text("\n" + json.dumps({**good, "rows": [0] * 8}) + "\n\n" + json.dumps(good) + "\n")
        with pytest.raises(DatasetError, match=r"train\.jsonl:4: rows must be"):  # blank lines still count
            crop_records(tmp_path, "train")

    @pytest.mark.parametrize(("change", "message"), [
        ({"height_px": float("nan")}, "height_px must be a finite number >= 0, got nan"),  # was dropped unscored
        ({"height_px": -5}, "height_px must be a finite number >= 0, got -5"),
        ({"height_px": "big"}, "height_px must be a finite number >= 0, got 'big'"),
        ({"rows": [True] + [0] * 7}, "rows must be 8 ints"),
        ({"row_visibility": [float("nan")] + [1.0] * 7}, r"row_visibility must be 8 shares in \[0, 1\]"),
        ({"row_visibility": [7] + [1.0] * 7}, "row_visibility must be 8 shares"),
        ({"crop": "../val/a.png"}, "crop must be a file name in its split's crop folder"),
        ({"crop": 5}, "crop must be a file name"),
        ({"conditions": [1, 2]}, "conditions must be an object, got list"),
        ({"box": [1, 2, 3]}, "tower box must be 4 numbers"),
    ])
    def test_each_field_of_a_crop_line_is_checked(self, tmp_path, change, message):
        (tmp_path / "crops").mkdir()
        good = {"crop": "a.png", "image": "a.png", "rows": [0] * 8, "row_visibility": [1.0] * 8,
                "valid_message": False, "message": None, "height_px": 3.0, "conditions": {}, "box": [1, 2, 3, 4]}
        (tmp_path / "crops" / "train.jsonl").write_text(json.dumps(good) + "\n")
        assert len(crop_records(tmp_path, "train")) == 1
        (tmp_path / "crops" / "train.jsonl").write_text(json.dumps({**good, **change}) + "\n")
        with pytest.raises(DatasetError, match=rf"train\.jsonl:1: {message}"):
            crop_records(tmp_path, "train")

    def test_line_count_checked_against_card(self, dataset, tmp_path):
        copy = tmp_path / "copy"
        shutil.copytree(dataset, copy)
        path = copy / "crops" / "train.jsonl"
        lines = path.read_text().splitlines(keepends=True)
        path.write_text("".join(lines[:-1]))
        with pytest.raises(DatasetError, match=rf"{len(lines) - 1} crop lines, its dataset card lists {len(lines)}"):
            crop_records(copy, "train")

    def test_missing(self, tmp_path):
        with pytest.raises(DatasetError, match=r"val\.jsonl: missing"):
            crop_records(tmp_path, "val")


def test_row_labels():
    assert row_labels([0, -1, 5, -1, 1, 2, 3, 4]) == [0, NOT_VISIBLE, 5, NOT_VISIBLE, 1, 2, 3, 4]
