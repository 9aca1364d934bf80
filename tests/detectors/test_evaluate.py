"""Tests of detectors/evaluate.py: the evaluate figures on a real dataset, and bad datasets."""

import shutil

import pytest

from detectors.evaluate import evaluate, evaluate_decoder, read_yolo_labels
from detectors.shipped import load_decoder
from ledcomm.errors import ConfigError, DatasetError

TOP_KEYS = ("row_accuracy", "message_accuracy", "undetected_error_rate", "map50", "reflection_fp_rate")


class TestEvaluate:
    def test_all_figures(self, dataset, tiny_decoder, tiny_detector):
        out = evaluate(dataset, decoder="cnn", weights=tiny_decoder.weights, detector_weights=tiny_detector[1],
                       progress=False)
        assert all(k in out for k in TOP_KEYS)
        assert 0.0 <= out["row_accuracy"] <= 1.0 and 0.0 <= out["map50"] <= 1.0
        assert 0.0 <= out["reflection_fp_rate"] <= 1.0
        d = out["decoder"]["details"]
        assert d["row_accuracy"]["ci95"][0] <= d["row_accuracy"]["value"] <= d["row_accuracy"]["ci95"][1]
        assert len(out["decoder"]["size_bins"]) == 5
        wrong = 1.0 - d["row_accuracy"]["value"]
        breakdown = out["decoder"]["error_breakdown"]
        assert breakdown["errors"]["rows"] == pytest.approx(wrong * d["row_accuracy"]["n"])
        assert sum(v["errors"] for v in breakdown["by_cut"].values()) == breakdown["errors"]["rows"]
        assert sum(v["crops"] for v in breakdown["by_cut"].values()) == d["crops"]
        assert set(out["detector"]["per_class_ap50"]) == {"robot", "rat", "grain", "charger", "led_tower"}

    def test_figures_match_a_plain_recount(self, dataset, tiny_decoder):
        """Row accuracy and the message count, recounted crop by crop from the labels and the decoder's reads."""
        import json

        import numpy as np

        from datasets.io import read_png
        from datasets.manifest import crop_geometry

        dec = load_decoder("cnn", tiny_decoder.weights)
        assert dec.geometry == crop_geometry(dataset)  # so the crop files are what evaluate scores
        right = rows = messages = 0
        for split in ("train", "val"):
            with open(dataset / "crops" / f"{split}.jsonl") as f:
                labels = [r for r in map(json.loads, f) if r["height_px"] >= 24]
            read = dec.decode(np.stack([read_png(dataset / "crops" / split / r["crop"]) for r in labels])).symbols
            for r, got in zip(labels, read, strict=True):
                truth = [6 if s < 0 else s for s in r["rows"]]
                right += sum(int(a) == b for a, b in zip(got, truth, strict=True))
                rows += 8
                messages += r["message"] is not None and -1 not in r["rows"]
        d = evaluate(dataset, decoder="cnn", weights=tiny_decoder.weights, with_detector=False,
                     progress=False)["decoder"]["details"]
        assert d["row_accuracy"]["n"] == rows and d["row_accuracy"]["value"] == pytest.approx(right / rows)
        assert d["message_accuracy"]["n"] == messages > 0

    def test_classical_decoder_only(self, dataset):
        out = evaluate(dataset, decoder="classical", with_detector=False, progress=False)
        assert out["map50"] is None and out["row_accuracy"] > 0.3

    def test_missing_label_file(self, dataset, tiny_detector, tmp_path):
        broken = tmp_path / "broken"
        shutil.copytree(dataset, broken)
        next((broken / "labels" / "val").glob("*.txt")).unlink()
        with pytest.raises(DatasetError, match=r"\.txt: listed in the dataset card but missing"):
            evaluate(broken, decoder="classical", detector_weights=tiny_detector[1], progress=False)

    def test_a_changed_file_is_named_before_scoring(self, dataset, tmp_path):
        changed = tmp_path / "changed"
        shutil.copytree(dataset, changed)
        image = next((changed / "images" / "val").glob("*.png"))
        image.write_bytes(image.read_bytes()[:-10])
        with pytest.raises(DatasetError, match=rf"{image.name}: content differs from the dataset card"):
            evaluate(changed, decoder="classical", with_detector=False, progress=False)

    def test_not_a_dataset(self, tmp_path):
        with pytest.raises(DatasetError, match="manifest.json: missing"):
            evaluate(tmp_path, decoder="classical")
        (tmp_path / "manifest.json").write_text("{not json")
        with pytest.raises(DatasetError, match="corrupt dataset card"):
            evaluate(tmp_path, decoder="classical")

    def test_bad_split(self, dataset):
        with pytest.raises(ConfigError, match="split 'test'"):
            evaluate_decoder(load_decoder("classical"), dataset, split="test")

    def test_malformed_label(self, tmp_path):
        path = tmp_path / "a.txt"
        path.write_text("0 0.5 0.5\n")
        with pytest.raises(DatasetError, match="a.txt:1"):
            read_yolo_labels(path, 320, 240)

    @pytest.mark.parametrize(("line", "message"), [
        ("9 0.5 0.5 0.1 0.1", "class id 9 out of range 0..4"),
        ("-1 0.5 0.5 0.1 0.1", "class id -1 out of range"),
        ("0 nan 0.5 0.5 0.5", "box needs finite values"),
        ("0 -3 7 -0.5 0.1", "box needs finite values and w, h > 0"),
        ("0 0.9 0.5 0.4 0.1", "box '0 0.9 0.5 0.4 0.1' reaches outside the image"),
    ])
    def test_labels_out_of_range(self, tmp_path, line, message):
        path = tmp_path / "a.txt"
        path.write_text(f"1 0.5 0.5 0.2 0.2\n{line}\n")
        with pytest.raises(DatasetError, match=f"a.txt:2: {message}"):
            read_yolo_labels(path, 320, 240)
        path.write_text("1 0.5 0.5 0.2 0.2\n")
        boxes, classes = read_yolo_labels(path, 320, 240)
        assert boxes.tolist() == [[128.0, 96.0, 192.0, 144.0]] and classes.tolist() == [1]
