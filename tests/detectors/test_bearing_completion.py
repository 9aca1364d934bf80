"""Tests for benchmarks/bearing_completion.py: completing frame-cut towers to the aspect their bearing gives."""

import json
import math

import numpy as np
import pytest

import datasets.crops as crop_module
from datasets.crops import CORNER_GEOMETRY
from detectors.evaluate import evaluate_decoder
from detectors.network_decoder import TorchDecoder
from detectors.shipped import CNN_WEIGHTS as SHIPPED_DECODER

UPRIGHT = [math.log(0.56), -1.5, 0.0]
"""Coefficients: the default aspect on the axis, widening off it as cos(bearing)^-1.5."""


def test_the_bearing_of_the_centre_is_zero_and_of_the_edge_half_the_field_of_view(benchmark_script):
    bench = benchmark_script("bearing_completion")
    assert bench.box_bearing(160.0, 320, 60.0) == pytest.approx(0.0)
    assert bench.box_bearing(320.0, 320, 60.0) == pytest.approx(math.radians(30.0))
    assert bench.box_bearing(0.0, 320, 60.0) == pytest.approx(-math.radians(30.0))


def test_a_tower_cut_at_one_side_is_completed_wider_than_the_upright_aspect_and_others_as_before(benchmark_script):
    bench = benchmark_script("bearing_completion")
    complete = bench.bearing_completion(UPRIGHT, 60.0)
    side = (300.0, 100.0, 320.0, 150.0)  # cut by the right edge: 20 px of a 50 px tall tower
    x1, y1, x2, y2 = complete(side, 320, 240, CORNER_GEOMETRY)
    default = crop_module.complete_clipped_box(side, 320, 240, CORNER_GEOMETRY)
    assert (x1, y1, y2) == (300.0, 100.0, 150.0)
    assert x2 - x1 > default[2] - default[0] == pytest.approx(0.56 * 50)
    bearing = bench.box_bearing(0.5 * (x1 + x2), 320, 60.0)
    assert x2 - x1 == pytest.approx(50 * 0.56 * math.cos(bearing) ** -1.5, rel=1e-3)
    for box in [(100.0, 50.0, 120.0, 90.0), (150.0, 0.0, 170.0, 20.0), (0.0, 0.0, 15.0, 30.0)]:  # uncut, top, corner
        assert complete(box, 320, 240, CORNER_GEOMETRY) == crop_module.complete_clipped_box(box, 320, 240,
                                                                                            CORNER_GEOMETRY)


def test_the_completion_is_swapped_for_the_block_only_even_when_it_fails(benchmark_script):
    bench = benchmark_script("bearing_completion")
    new = bench.bearing_completion(UPRIGHT, 60.0)
    with bench.completion(new):
        assert crop_module.complete_clipped_box is new
    assert crop_module.complete_clipped_box is bench.DEFAULT_COMPLETION
    with pytest.raises(RuntimeError), bench.completion(new):
        raise RuntimeError("boom")
    assert crop_module.complete_clipped_box is bench.DEFAULT_COMPLETION


def test_a_run_fits_the_aspect_fine_tunes_both_arms_and_reads_each_its_own_way(dataset, tmp_path, capsys,
                                                                               benchmark_script):
    bench = benchmark_script("bearing_completion")
    out = tmp_path / "b.json"
    assert bench.main(["--init", str(SHIPPED_DECODER), "--fit", str(dataset), "--train", str(dataset),
                       "--eval", str(dataset), "--workdir", str(tmp_path / "arms"), "--epochs", "1",
                       "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    c0, c1, c2 = doc["aspect_coefficients"]
    assert 0.45 < math.exp(c0) < 0.7 and all(np.isfinite([c1, c2]))
    (arms,) = doc["sets"].values()
    assert list(arms) == ["init, not retrained", "init, not retrained, cut the new way", "control", "bearing"]
    assert "row_accuracy_minus_control" not in arms["control"]
    assert all(-1 <= arms[a]["row_accuracy_minus_control"]["value"] <= 1 for a in arms if a != "control")
    ref = evaluate_decoder(TorchDecoder.load(SHIPPED_DECODER), dataset, split="all")
    assert arms["init, not retrained"]["row_accuracy"] == pytest.approx(ref["row_accuracy"])
    assert all((tmp_path / "arms" / f"{arm}.safetensors").is_file() for arm in ("control", "bearing"))
    assert "aspect fit" in capsys.readouterr().out


@pytest.mark.parametrize("bad", [["--hfov", "200"], ["--seed", "-1"], ["--lr", "inf"], ["--epochs", "0"]])
def test_bad_settings_are_refused_before_any_training(dataset, tmp_path, benchmark_script, bad):
    with pytest.raises(SystemExit) as exit_info:
        benchmark_script("bearing_completion").main(["--init", str(SHIPPED_DECODER), "--fit", str(dataset),
                                                     "--train", str(dataset), "--eval", str(dataset),
                                                     "--workdir", str(tmp_path / "arms"), *bad])
    assert exit_info.value.code == 2 and not (tmp_path / "arms").exists()


def test_an_out_that_cannot_be_written_is_refused_before_any_training(dataset, tmp_path, benchmark_script):
    (tmp_path / "blocker").write_text("a file")
    code = benchmark_script("bearing_completion").main(["--init", str(SHIPPED_DECODER), "--fit", str(dataset),
                                                        "--train", str(dataset), "--eval", str(dataset),
                                                        "--workdir", str(tmp_path / "arms"),
                                                        "--out", str(tmp_path / "blocker" / "b.json")])
    assert code == 2 and not (tmp_path / "arms").exists()
