"""Tests of benchmarks/corner_completion.py and benchmarks/detector_threshold.py on real renders."""

import json

import pytest


def test_corner_completion_reads_the_corner_crops_every_way(dataset, tiny_decoder, tmp_path, capsys, benchmark_script):
    from datasets.crops import cut_edges
    from datasets.records import crop_records
    from detectors.scoring import CUT_KINDS, cut_kinds

    records = [r for s in ("train", "val") for r in crop_records(dataset, s)]
    kinds = cut_kinds([cut_edges(r["box"], 320, 240) for r in records])
    corners = [r for r, k in zip(records, kinds, strict=True) if r["height_px"] >= 24 and CUT_KINDS[k] == "corner"]
    assert corners, "the fixture renders hold corner-cut towers"
    out = tmp_path / "cc.json"
    benchmark_script("corner_completion").main(["--weights", str(tiny_decoder.weights), "--data", str(dataset),
                                                "--scales", "1.1", "--out", str(out)])
    result = json.loads(out.read_text())["sets"][dataset.name]
    assert result["crops"] == len(corners) and result["rows"] == 8 * len(corners)
    assert set(result["row_accuracy"]) == {"as_cut", "least", "least_tapered", "true_box", "least_x1.1"}
    assert all(0.0 <= v <= 1.0 for v in result["row_accuracy"].values())
    share = result["height_share_median"]
    assert share["as_cut"] < 1.0 and share["as_cut"] <= share["least"]  # completion only grows a box
    assert f"{len(corners)} corner crops" in capsys.readouterr().out


def test_detector_threshold_falls_with_confidence(dataset, tmp_path, benchmark_script):
    out = tmp_path / "dt.json"
    benchmark_script("detector_threshold").main(["--data", str(dataset), "--out", str(out)])  # the shipped detector
    doc = json.loads(out.read_text())
    rows = doc["groups"]["nominal"]["at"]
    assert rows[0]["recall"]["robot"] > 0.5 and rows[0]["recall"]["led_tower"] > 0.3
    assert [r["threshold"] for r in rows] == sorted(r["threshold"] for r in rows) and rows[0]["threshold"] == 0.25
    for lo, hi in zip(rows[:-1], rows[1:], strict=True):  # a higher threshold keeps a subset of the detections
        assert hi["reflection_fp"] <= lo["reflection_fp"]
        for cls, value in lo["recall"].items():
            if value is not None:
                assert hi["recall"][cls] <= value + 1e-12
    assert doc["groups"]["nominal"]["images"] == len(list((dataset / "images" / "val").glob("*.png")))


@pytest.mark.parametrize("name", ["corner_completion", "detector_threshold"])
def test_needs_data(name, benchmark_script):
    with pytest.raises(SystemExit):
        benchmark_script(name).main([])
