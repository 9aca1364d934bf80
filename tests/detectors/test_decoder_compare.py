"""Tests for benchmarks/decoder_compare.py: decoders side by side on the same crops, paired."""

import json
from dataclasses import replace

import numpy as np
import pytest

from datasets.crops import TAPERED_GEOMETRY
from detectors.cnn import widen
from detectors.network_decoder import load_network, save_network
from detectors.shipped import CNN_WEIGHTS as SHIPPED_DECODER
from ledcomm.errors import ConfigError


def test_a_widened_decoder_reads_what_it_did_and_costs_more(dataset, tmp_path, capsys, benchmark_script):
    bench = benchmark_script("decoder_compare")
    wide = save_network(widen(load_network(SHIPPED_DECODER), 24), tmp_path / "wide")
    out = tmp_path / "c.json"
    assert bench.main(["--weights", str(SHIPPED_DECODER), str(wide), "--data", str(dataset), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    narrow, wider = doc["decoders"]
    assert (narrow["width"], wider["width"]) == (16, 24)
    assert 20e6 < narrow["multiply_adds"] < 30e6 < wider["multiply_adds"]  # the cnn is ~24 M multiply-adds
    assert wider["parameters"] > narrow["parameters"] and narrow["ms_per_crop_batch1"] > 0
    (ds,) = doc["datasets"]
    first, second = ds["decoders"]
    assert ds["scored_crops"] > 0 and 0.5 < first["row_accuracy"] == second["row_accuracy"]
    assert second["row_accuracy_minus_first"] == {"value": 0.0, "ci95": [0.0, 0.0]}
    split = first["by_visibility"]
    assert [b["height_px"] for b in split] == [[24.0, 48.0], [48.0, 96.0], [96.0, None]]
    rows = sum(b[k]["rows"] for b in split for k in ("half_visible", "other"))
    errors = sum(b[k]["errors"] for b in split for k in ("half_visible", "other"))
    assert rows == 8 * ds["scored_crops"]
    assert errors == round((1 - first["row_accuracy"]) * rows)
    assert "rows +0.00 pts [+0.00, +0.00]" in capsys.readouterr().out


def test_paired_difference_is_the_mean_gain_with_its_interval(benchmark_script):
    bench = benchmark_script("decoder_compare")
    a = np.zeros((200, 8), bool)
    b = a.copy()
    b[:50, 0] = True  # 50 of 1,600 rows gained
    d = bench.paired_difference(a, b, np.random.default_rng(0))
    assert d["value"] == pytest.approx(50 / 1600)
    assert d["ci95"][0] < d["value"] < d["ci95"][1] and d["ci95"][0] > 0


def test_decoders_of_another_crop_geometry_are_refused(dataset, tmp_path, benchmark_script):
    bench = benchmark_script("decoder_compare")
    net = load_network(SHIPPED_DECODER)
    net.config = replace(net.config, crop_geometry=TAPERED_GEOMETRY)
    other = save_network(net, tmp_path / "other")
    with pytest.raises(ConfigError, match="crops cut different ways"):
        bench.compare([SHIPPED_DECODER, other], [dataset])


def test_an_unwritable_out_is_refused_before_the_work(tmp_path, benchmark_script, capsys):
    bench = benchmark_script("decoder_compare")
    assert bench.main(["--weights", str(SHIPPED_DECODER), "--data", str(tmp_path / "none"), "--out",
                       str(tmp_path)]) == 2
    assert "decoder_compare.py: error: --out" in capsys.readouterr().err


def test_half_visible_split_counts_rows_by_band_and_size(benchmark_script):
    bench = benchmark_script("decoder_compare")
    ok = np.array([[True, False, True, True, True, True, True, False]] * 2)
    vis = np.array([[0.5, 0.4, 1.0, 1.0, 0.0, 0.0, 0.69, 0.95]] * 2)
    split = bench.half_visible_split(ok, vis, np.array([30.0, 200.0]))
    small, middle, large = split
    assert small["half_visible"] == {"rows": 3, "errors": 1, "row_accuracy": 2 / 3}
    assert small["other"] == {"rows": 5, "errors": 1, "row_accuracy": 0.8}
    assert middle["half_visible"]["rows"] == 0 and middle["half_visible"]["row_accuracy"] is None
    assert large["half_visible"] == small["half_visible"]


def test_a_views_arm_reads_the_first_decoder_averaged_over_its_views(dataset, tmp_path, capsys, benchmark_script):
    bench = benchmark_script("decoder_compare")
    out = tmp_path / "v.json"
    args = ["--weights", str(SHIPPED_DECODER), "--views", "plain", "--views", "plain,flip,up1", "--data", str(dataset)]
    assert bench.main([*args, "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert [d["weights"] for d in doc["decoders"]] == [str(SHIPPED_DECODER), f"{SHIPPED_DECODER} views plain",
                                                      f"{SHIPPED_DECODER} views plain+flip+up1"]
    first, plain, three = doc["datasets"][0]["decoders"]
    assert plain["row_accuracy"] == first["row_accuracy"] and plain["message_accuracy"] == first["message_accuracy"]
    assert 0.5 < three["row_accuracy"] <= 1.0 and "row_accuracy_minus_first" in three
    assert "views plain+flip+up1: rows" in capsys.readouterr().out


def test_views_average_the_probabilities_of_the_altered_crops(benchmark_script):
    bench = benchmark_script("decoder_compare")

    class Column:  # reads row r as class (pixel value of column 0, row r) % 7, for sure
        net, geometry = None, None

        def decode(self, crops):
            from detectors.led_decoder import DecoderOutput

            probs = np.zeros((len(crops), 8, 7), np.float32)
            for n, crop in enumerate(crops):
                probs[n, np.arange(8), crop[:8, 0, 0] % 7] = 1.0
            return DecoderOutput(probs)

    crop = np.zeros((1, 8, 2, 3), np.uint8)
    crop[0, :, 0, 0] = np.arange(8)  # column 0 holds 0..7, column 1 zeros: the mirror image reads all 0
    probs = bench.ViewAverage(Column(), ("plain", "flip")).decode(crop).probs[0]
    assert probs[3, 3] == probs[3, 0] == 0.5 and probs[0, 0] == 1.0
    down = bench.ViewAverage(Column(), ("down1",)).decode(crop).probs[0]
    assert down.argmax(-1).tolist() == [0, 0, 1, 2, 3, 4, 5, 6]  # moved down one row, the top one repeated


@pytest.mark.parametrize("text", ["plain,sideways", "flip,flip", ""])
def test_unknown_or_repeated_views_are_refused(text, benchmark_script):
    bench = benchmark_script("decoder_compare")
    with pytest.raises(ConfigError, match="--views"):
        bench.parse_views(text)
