"""Tests of benchmarks/corner_completion.py, detector_threshold.py, check_repair.py, reflection_filter.py and
bench_detector_train.py on real renders."""

import json

import numpy as np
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


def test_check_repair_finds_the_frame_one_row_away(benchmark_script):
    from ledcomm.codec import decode, encode
    from ledcomm.message import Message, SignalType

    repair = benchmark_script("check_repair").repair
    frame = encode(Message(SignalType.PATROLLING, (0.5,) * 9)).symbols
    probs = np.full((3, 8, 7), 0.01)
    for i in range(3):
        probs[i, np.arange(8), frame] = 0.93
    probs[1, 2] = 0.01
    probs[1, 2, (frame[2] + 1) % 6], probs[1, 2, frame[2]] = 0.6, 0.3  # a row misread, its true colour second
    probs[2, :, 6], probs[2, :, :6] = 0.9, 0.1 / 6  # nothing to read: every row not visible
    fixed, joint = repair(probs)
    assert fixed[0].tolist() == list(frame) and joint[0] == pytest.approx(0.93**8)
    assert fixed[1].tolist() == list(frame) and joint[1] == pytest.approx(0.93**7 * 0.3)  # the check picks the row
    assert decode(fixed[1].tolist()) == decode(list(frame))
    assert joint[2] < 1e-6  # a frame of guesses is all but impossible: a joint floor rejects it


def test_check_repair_scores_every_threshold_and_floor(dataset, tiny_decoder, tmp_path, capsys, benchmark_script):
    out = tmp_path / "cr.json"
    benchmark_script("check_repair").main(["--weights", str(tiny_decoder.weights), "--data", str(dataset),
                                           "--out", str(out)])
    group = json.loads(out.read_text())["groups"]["nominal"]
    at = group["at"]
    assert len(at) == 4 * 5 and group["scored_crops"] > 0
    for k in range(0, len(at), 5):
        plain, floors = at[k], at[k + 1:k + 5]
        assert plain["joint_floor"] is None and plain["repaired"] == 0
        assert [f["repaired"] for f in floors] == sorted((f["repaired"] for f in floors), reverse=True)
        assert all(f["message_accuracy"] >= plain["message_accuracy"] for f in floors)  # repairs only add reads
    assert "threshold  joint" in capsys.readouterr().out


def test_reflection_filter_learns_and_only_removes_boxes(hard_dataset, tmp_path, capsys, benchmark_script):
    from detectors.evaluate import evaluate_detector
    from detectors.shipped import load_default_detector

    dataset = hard_dataset
    out = tmp_path / "rf.json"
    benchmark_script("reflection_filter").main(["--train", str(dataset), "--eval", str(dataset), "--epochs", "4",
                                                "--taus", "0.3", "0.5", "0.7", "0.97", "--out", str(out)])
    doc = json.loads(out.read_text())
    assert doc["boxes"] > 100 and 0 < doc["mirror_images"] < doc["boxes"]
    assert doc["losses"][-1] < doc["losses"][0]  # it learned
    rows = doc["eval"][dataset.name]
    assert [r["tau"] for r in rows] == [None, 0.3, 0.5, 0.7, 0.97]
    plain = evaluate_detector(load_default_detector(mirror_filter=None), dataset, progress=False)
    assert rows[0]["map50"] == pytest.approx(plain["map50"]) and rows[0]["reflection_fp"] == plain["reflection_fp"]
    fooled = [r["reflection_fp"]["fooled"] for r in rows[1:]]
    assert fooled == sorted(fooled) and fooled[-1] <= rows[0]["reflection_fp"]["fooled"]  # a higher tau drops fewer
    assert "reflection FP" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["corner_completion", "detector_threshold", "check_repair", "reflection_filter",
                                  "bench_detector_train"])
def test_needs_data(name, benchmark_script):
    with pytest.raises(SystemExit):
        benchmark_script(name).main([])


def test_detector_training_speed_of_ultralytics_settings_and_ours(dataset, tmp_path, capsys, benchmark_script):
    from ledcomm.cores import available_cores

    out = tmp_path / "train.json"
    assert benchmark_script("bench_detector_train").main(["--data", str(dataset), "--imgsz", "64", "--batch", "8",
                                                          "--epochs", "1", "--repeats", "1", "--workers", "1",
                                                          "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    cores = available_cores()
    runs = [run for name in report["runs"] for run in report["runs"][name]]
    assert [(r["threads"], r["workers"]) for r in runs] == [(1, 0), (cores, 0), (cores, 1)]
    assert all(r["epochs"] == 1 and 0 < r["epochs_s"] < r["wall_s"] for r in runs)
    assert list(report["speedup"].values())[0] == 1.0 and all(v > 0 for v in report["speedup"].values())
    assert "ultralytics' own" in capsys.readouterr().out


def test_busy_cores_spin_for_the_block_only(benchmark_script):
    import multiprocessing

    bench = benchmark_script("bench_detector_train")
    with bench.busy_cores(2):
        spinning = multiprocessing.active_children()
        assert len(spinning) == 2 and all(p.is_alive() for p in spinning)
    assert not any(p.is_alive() for p in spinning) and not multiprocessing.active_children()
