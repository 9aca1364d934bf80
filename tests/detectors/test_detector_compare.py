"""Tests for benchmarks/detector_compare.py: detectors side by side on the same images, paired."""

import json

import numpy as np

from detectors.scoring import ImageDetections, ImageTruth
from detectors.shipped import DETECTOR_ONNX
from sim_render.classes import RAT, ROBOT


def test_the_shipped_detector_against_itself_differs_by_nothing(dataset, tmp_path, capsys, benchmark_script):
    bench = benchmark_script("detector_compare")
    out = tmp_path / "c.json"
    args = ["--weights", str(DETECTOR_ONNX), str(DETECTOR_ONNX), "--mirror-filter", "none", "none",
            "--data", str(dataset), "--boots", "20", "--out", str(out)]
    assert bench.main(args) == 0
    (entry,) = json.loads(out.read_text())["datasets"].values()
    first, second = entry["detectors"]
    assert first["images"] == 40 and 0.3 < first["map50"] == second["map50"] <= 1.0
    assert entry["vs_first"][0]["map50"] == {"diff": 0.0, "ci95": [0.0, 0.0]}
    robots = first["recall_by_size"]["robot"]
    assert sum(b["boxes"] for b in robots.values()) > 0 and robots[">=48"]["recall"] > 0.8
    assert "vs first: mAP50 +0.0000" in capsys.readouterr().out


def test_recall_by_size_bins_true_boxes_by_their_shorter_side(benchmark_script):
    bench = benchmark_script("detector_compare")
    truth = ImageTruth(np.array([[0, 0, 5, 40], [50, 50, 80, 80], [100, 100, 110, 106]], float),
                       np.array([ROBOT, ROBOT, RAT]), np.zeros((0, 4)), np.zeros((0, 4)))
    dets = ImageDetections(np.array([[50, 50, 80, 80], [100, 100, 110, 106], [0, 0, 5, 40]], float),
                           np.array([0.9, 0.2, 0.9]), np.array([ROBOT, RAT, RAT]))
    got = bench.recall_by_size([dets], [truth])
    assert got["robot"]["4-8"] == {"boxes": 1, "recall": 0.0}  # found only as a rat
    assert got["robot"]["24-48"] == {"boxes": 1, "recall": 1.0}
    assert got["rat"]["4-8"] == {"boxes": 1, "recall": 0.0}  # under the pipeline's confidence
    assert got["grain"]["0-4"] == {"boxes": 0, "recall": None}


def test_one_detector_against_itself_at_another_input_size(dataset, tmp_path, capsys, benchmark_script):
    bench = benchmark_script("detector_compare")
    out = tmp_path / "s.json"
    args = ["--weights", str(DETECTOR_ONNX), str(DETECTOR_ONNX), "--mirror-filter", "none", "none",
            "--imgsz", "320", "416", "--data", str(dataset), "--boots", "20", "--out", str(out)]
    assert bench.main(args) == 0
    report = json.loads(out.read_text())
    (entry,) = report["datasets"].values()
    first, second = entry["detectors"]
    assert report["imgsz"] == [320, 416] and (first["imgsz"], second["imgsz"]) == (320, 416)
    assert first["map50"] != second["map50"] and entry["vs_first"][0]["map50"]["diff"] != 0.0
    assert "at 416 px: mAP50" in capsys.readouterr().out


def test_input_sizes_must_match_the_detectors(dataset, tmp_path, capsys, benchmark_script):
    import pytest

    bench = benchmark_script("detector_compare")
    with pytest.raises(SystemExit):
        bench.main(["--weights", str(DETECTOR_ONNX), "--imgsz", "320", "416", "--data", str(dataset)])
    assert "--imgsz gives 2 sizes for 1 detectors" in capsys.readouterr().err
