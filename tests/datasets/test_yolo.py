"""Tests of datasets/yolo.py: label lines, data.yaml and check_yolo_folder."""

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from datasets.yolo import check_yolo_folder, data_yaml_text, yolo_line
from ledcomm.errors import DatasetError
from sim_render.classes import CLASS_NAMES


def _folder(root, labels=None):
    """A minimal YOLO folder: one train image with the given label text, empty val."""
    (root / "data.yaml").write_text(data_yaml_text(root))
    for split in ("train", "val"):
        (root / "images" / split).mkdir(parents=True)
        (root / "labels" / split).mkdir(parents=True)
    (root / "images" / "train" / "000000.png").write_bytes(b"png")
    (root / "labels" / "train" / "000000.txt").write_text(labels if labels is not None else
                                                          yolo_line(0, (10, 20, 50, 60), 320, 240))
    return root


class TestYoloLine:
    def test_normalised_cxcywh(self):
        assert yolo_line(4, (0, 0, 320, 240), 320, 240) == "4 0.500000 0.500000 1.000000 1.000000\n"
        assert yolo_line(1, (32, 24, 64, 48), 320, 240) == "1 0.150000 0.150000 0.100000 0.100000\n"

    @pytest.mark.parametrize("cls, box, text", [
        (5, (0, 0, 1, 1), "class 5 out of range 0..4"),
        (0, (0, 0, 321, 10), "not inside the 320x240 image"),
        (0, (5, 5, 5, 10), "positive area"),
    ])
    def test_invalid(self, cls, box, text):
        with pytest.raises(DatasetError, match=text):
            yolo_line(cls, box, 320, 240)


    @given(st.integers(1, 2000), st.integers(1, 2000), st.data())
    def test_round_trip_to_pixels(self, width, height, data):
        x1 = data.draw(st.floats(0, width - 1))
        y1 = data.draw(st.floats(0, height - 1))
        x2 = data.draw(st.floats(x1 + 0.5, width).filter(lambda v: v > x1))
        y2 = data.draw(st.floats(y1 + 0.5, height).filter(lambda v: v > y1))
        cls, cx, cy, w, h = yolo_line(2, (x1, y1, x2, y2), width, height).split()
        assert cls == "2"
        cx, cy, w, h = float(cx) * width, float(cy) * height, float(w) * width, float(h) * height
        tol = 1e-6 * max(width, height)
        assert abs(cx - w / 2 - x1) <= tol and abs(cx + w / 2 - x2) <= tol
        assert abs(cy - h / 2 - y1) <= tol and abs(cy + h / 2 - y2) <= tol


class TestDataYaml:
    def test_layout(self, tmp_path):
        data = yaml.safe_load(data_yaml_text(tmp_path))
        assert data["path"] == str(tmp_path.absolute()) and "download" not in data
        assert (data["train"], data["val"], data["nc"]) == ("images/train", "images/val", 5)
        assert [data["names"][i] for i in range(5)] == list(CLASS_NAMES)
        assert all(n.isascii() for n in CLASS_NAMES)


class TestCheckYoloFolder:
    def test_good_folder(self, tmp_path):
        summary = check_yolo_folder(_folder(tmp_path))
        assert summary.images == {"train": 1, "val": 0} and summary.boxes["robot"] == 1
        assert sum(summary.boxes.values()) == 1

    def test_empty_label_is_background(self, tmp_path):
        assert check_yolo_folder(_folder(tmp_path, labels="")).images["train"] == 1

    def test_missing_label(self, tmp_path):
        _folder(tmp_path)
        (tmp_path / "images" / "train" / "000001.png").write_bytes(b"png")
        with pytest.raises(DatasetError, match=r"000001\.png: image has no label file"):
            check_yolo_folder(tmp_path)

    def test_orphan_label(self, tmp_path):
        _folder(tmp_path)
        (tmp_path / "labels" / "train" / "000009.txt").write_text("")
        with pytest.raises(DatasetError, match=r"000009\.txt: label file has no image"):
            check_yolo_folder(tmp_path)

    @pytest.mark.parametrize("line, text", [
        ("7 0.5 0.5 0.1 0.1", r"000000\.txt:1: class id 7 out of range 0\.\.4"),
        ("0 0.5 0.5 0.1", r"000000\.txt:1: expected 5 fields"),
        ("0 0.99 0.5 0.1 0.1", r"000000\.txt:1: box .* reaches outside the image"),
        ("0 0.5 0.5 0 0.1", r"000000\.txt:1: box needs finite values and w, h > 0"),
        ("a 0.5 0.5 0.1 0.1", r"000000\.txt:1: fields must be an int class"),
    ])
    def test_bad_label_lines(self, tmp_path, line, text):
        _folder(tmp_path, labels=line + "\n")
        with pytest.raises(DatasetError, match=text):
            check_yolo_folder(tmp_path)

    def test_bad_data_yaml(self, tmp_path):
        _folder(tmp_path)
        data = yaml.safe_load((tmp_path / "data.yaml").read_text())
        data["download"] = "http://example.invalid/x.zip"
        (tmp_path / "data.yaml").write_text(yaml.safe_dump(data))
        with pytest.raises(DatasetError, match="has a 'download' key"):
            check_yolo_folder(tmp_path)
        data.pop("download")
        data["names"] = {0: "rat", 1: "robot", 2: "grain", 3: "charger", 4: "led_tower"}
        (tmp_path / "data.yaml").write_text(yaml.safe_dump(data))
        with pytest.raises(DatasetError, match="'names' must be"):
            check_yolo_folder(tmp_path)
        data["names"], data["path"] = list(CLASS_NAMES), "relative/dir"
        (tmp_path / "data.yaml").write_text(yaml.safe_dump(data))
        with pytest.raises(DatasetError, match="'path' must be an absolute folder"):
            check_yolo_folder(tmp_path)

    def test_missing_data_yaml(self, tmp_path):
        with pytest.raises(DatasetError, match=r"data\.yaml: missing"):
            check_yolo_folder(tmp_path)
