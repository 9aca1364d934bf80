"""Tests of the `ledcomm train-detector` and `ledcomm train-decoder` options, each by its effect on what is trained or
saved, through the `ledcomm` entry point on the session's small real dataset."""

import csv
import json
import math

import pytest
import torch

from datasets.crops import CORNER_GEOMETRY
from datasets.manifest import crop_geometry
from datasets.records import crop_records
from detectors.cli import DETECTOR_EPOCHS
from detectors.cnn import Vgg16DecoderNet
from detectors.decoder_config import read_config
from detectors.detector import UltralyticsDetector, train_detector
from detectors.network_decoder import load_network
from ledcomm.cli import main
from ledcomm.errors import ConfigError

TINY_DETECTOR = ["--imgsz", "64", "--batch", "8", "--workers", "0", "--device", "cpu"]


def results_rows(pt):
    """The per-epoch rows of the `.results.csv` beside a trained detector."""
    with open(pt.with_suffix(".results.csv"), newline="") as f:
        return [{k.strip(): v for k, v in row.items()} for row in csv.DictReader(f)]


def one_line_error(err: str, message: str) -> bool:
    return message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


class TestTrainDetectorCommand:
    def test_a_tiny_run_writes_the_weights_and_their_results(self, dataset, tmp_path, capsys):
        out = tmp_path / "yolo.pt"
        assert main(["train-detector", "--data", str(dataset), "--out", str(out), "--epochs", "1", *TINY_DETECTOR,
                     "--json"]) == 0
        assert json.loads(capsys.readouterr().out) == {"weights": str(out)}
        UltralyticsDetector(out, imgsz=64, device="cpu")  # a whole checkpoint of the five classes
        assert [row["epoch"] for row in results_rows(out)] == ["1"]
        assert sorted(p.name for p in tmp_path.iterdir()) == ["yolo.pt", "yolo.results.csv"]  # run folder removed

    def test_hours_bounds_the_run_by_time_instead_of_epochs(self, dataset, tmp_path, capsys):
        out = tmp_path / "yolo.pt"
        # 0.0002 h is 0.72 s: ultralytics refits the epochs to the time after the first one, far fewer than 30
        assert main(["train-detector", "--data", str(dataset), "--out", str(out), "--hours", "0.0002",
                     *TINY_DETECTOR]) == 0
        assert capsys.readouterr().out.strip() == f"weights: {out}"
        rows = results_rows(out)
        assert 1 <= len(rows) < DETECTOR_EPOCHS and out.is_file()

    @pytest.mark.parametrize("extra, message", [
        (["--imgsz", "50"], "imgsz 50: must be a multiple of 32 in 32..1280"),
        (["--imgsz", "2048"], "imgsz 2048: must be a multiple of 32 in 32..1280"),
        (["--workers", "-1"], "--workers must be >= 0, got -1"),
        (["--half-onnx"], "give --export onnx with it"),
        (["--hours", "0.5"], "--epochs and --hours: give one"),
    ])
    def test_bad_values_exit_2_with_one_line(self, dataset, tmp_path, capsys, extra, message):
        out = tmp_path / "yolo.pt"
        assert main(["train-detector", "--data", str(dataset), "--out", str(out), "--epochs", "1", *extra]) == 2
        assert one_line_error(capsys.readouterr().err, message)
        assert not list(tmp_path.iterdir())

    def test_a_missing_data_folder_exits_2_with_one_line(self, tmp_path, capsys):
        missing = tmp_path / "none"
        code = main(["train-detector", "--data", str(missing), "--out", str(tmp_path / "yolo.pt"), "--epochs", "1"])
        assert code == 2
        assert one_line_error(capsys.readouterr().err, f"{missing}/data.yaml: missing (not a YOLO dataset folder)")
        assert not list(tmp_path.iterdir())

    @pytest.mark.parametrize("hours, message", [
        ("0", "must be a finite number > 0, got 0"),
        ("-0.5", "must be a finite number > 0, got -0.5"),
        ("nan", "must be a finite number > 0, got nan"),
        ("inf", "must be a finite number > 0, got inf"),
        ("soon", "expected a number, got 'soon'"),
    ])
    def test_hours_not_positive_is_refused_by_the_parser(self, dataset, tmp_path, capsys, hours, message):
        with pytest.raises(SystemExit) as stop:
            main(["train-detector", "--data", str(dataset), "--out", str(tmp_path / "yolo.pt"), "--hours", hours])
        assert stop.value.code == 2
        assert one_line_error(capsys.readouterr().err, f"argument --hours: {message}")
        assert not list(tmp_path.iterdir())

    @pytest.mark.parametrize("hours", [0.0, -1.0])
    def test_time_hours_not_positive_is_refused_by_the_function(self, dataset, tmp_path, hours):
        with pytest.raises(ConfigError, match=f"time_hours {hours}: must be > 0"):
            train_detector(dataset, tmp_path / "yolo.pt", imgsz=64, epochs=1, time_hours=hours)
        assert not list(tmp_path.iterdir())

    def test_threads_below_one_are_refused(self, dataset, tmp_path, capsys):
        with pytest.raises(SystemExit) as stop:
            main(["train-detector", "--data", str(dataset), "--out", str(tmp_path / "yolo.pt"), "--threads", "0"])
        assert stop.value.code == 2
        assert one_line_error(capsys.readouterr().err, "argument --threads: must be > 0, got 0")
        with pytest.raises(ConfigError, match="threads 0: must be >= 1"):
            train_detector(dataset, tmp_path / "yolo.pt", imgsz=64, epochs=1, threads=0)
        assert not list(tmp_path.iterdir())


def train(dataset, out, *extra) -> int:
    return main(["train-decoder", "--data", str(dataset), "--out", str(out), "--epochs", "1", "--seed", "3", *extra])


def report(out) -> dict:
    return json.loads(out.with_suffix(".train.json").read_text())


def refused_by_parser(dataset, tmp_path, capsys, extra, message) -> None:
    out = tmp_path / "cnn.safetensors"
    with pytest.raises(SystemExit) as stop:
        train(dataset, out, *extra)
    assert stop.value.code == 2
    assert one_line_error(capsys.readouterr().err, message)
    assert not out.exists()


class TestTrainDecoderOptions:
    def test_arch_vgg16_trains_and_saves_a_vgg16(self, dataset, tmp_path):
        out = tmp_path / "vgg.safetensors"
        assert train(dataset, out, "--arch", "vgg16", "--max-train-crops", "4", "--no-augment") == 0
        assert read_config(out).arch == "vgg16" and report(out)["config"]["arch"] == "vgg16"
        assert isinstance(load_network(out).body, Vgg16DecoderNet)

    def test_arch_unknown_is_refused(self, dataset, tmp_path, capsys):
        refused_by_parser(dataset, tmp_path, capsys, ["--arch", "resnet"], "argument --arch: invalid choice: 'resnet'")

    @pytest.mark.parametrize("n", [5, 10_000])
    def test_max_train_crops_trains_on_at_most_that_many(self, dataset, tmp_path, n):
        out = tmp_path / "cnn.safetensors"
        assert train(dataset, out, "--max-train-crops", str(n), "--no-augment") == 0
        available = len(crop_records(dataset, "train"))
        assert available > 5
        got = report(out)
        assert got["train_crops"] == min(n, available) and got["config"]["max_train_crops"] == n
        assert got["val_crops"] == len(crop_records(dataset, "val"))  # the budget is the training split's only

    @pytest.mark.parametrize("value, message", [("0", "must be > 0, got 0"), ("2.5", "expected an integer, got '2.5'")])
    def test_max_train_crops_not_positive_is_refused(self, dataset, tmp_path, capsys, value, message):
        refused_by_parser(dataset, tmp_path, capsys, ["--max-train-crops", value],
                          f"argument --max-train-crops: {message}")

    def test_no_augment_is_recorded_and_changes_the_training(self, dataset, tmp_path):
        runs = {name: tmp_path / f"{name}.safetensors" for name in ("plain", "plain_again", "augmented")}
        assert train(dataset, runs["plain"], "--no-augment") == 0
        assert train(dataset, runs["plain_again"], "--no-augment") == 0
        assert train(dataset, runs["augmented"]) == 0
        assert report(runs["plain"])["config"]["augment"] is False
        assert report(runs["augmented"])["config"]["augment"] is True
        weights = {name: load_network(path).state_dict() for name, path in runs.items()}
        assert all(torch.equal(v, weights["plain_again"][k]) for k, v in weights["plain"].items())  # seeded
        assert not all(torch.equal(v, weights["augmented"][k]) for k, v in weights["plain"].items())

    def test_no_augment_takes_no_value(self, dataset, tmp_path, capsys):
        refused_by_parser(dataset, tmp_path, capsys, ["--no-augment=yes"],
                          "argument --no-augment: ignored explicit argument 'yes'")

    def test_crops_corners_is_the_saved_crop_geometry(self, dataset, tmp_path):
        out = tmp_path / "cnn.safetensors"
        assert train(dataset, out, "--crops", "corners", "--no-augment") == 0
        assert crop_geometry(dataset) != CORNER_GEOMETRY  # so the option, not the data, set what is saved
        assert read_config(out).crop_geometry == CORNER_GEOMETRY
        assert json.loads(out.with_suffix(".json").read_text())["crop_geometry"]["complete_corners"] is True
        assert report(out)["config"]["crops"] == "corners"

    def test_crops_unknown_is_refused(self, dataset, tmp_path, capsys):
        refused_by_parser(dataset, tmp_path, capsys, ["--crops", "diagonal"],
                          "argument --crops: invalid choice: 'diagonal'")

    def test_visibility_weight_adds_its_loss_to_the_history_not_to_the_weights(self, dataset, tmp_path):
        plain, vis = tmp_path / "plain.safetensors", tmp_path / "vis.safetensors"
        assert train(dataset, plain, "--no-augment") == 0
        assert train(dataset, vis, "--no-augment", "--visibility-weight", "1.5") == 0
        got = report(vis)
        assert got["config"]["visibility_weight"] == 1.5
        assert all(math.isfinite(h["train_visibility_loss"]) and h["train_visibility_loss"] > 0
                   for h in got["history"])
        assert all("train_visibility_loss" not in h for h in report(plain)["history"])
        plain_state, vis_state = load_network(plain).state_dict(), load_network(vis).state_dict()
        assert plain_state.keys() == vis_state.keys()  # the auxiliary head is not saved
        assert not all(torch.equal(v, vis_state[k]) for k, v in plain_state.items())  # but it changed the training

    @pytest.mark.parametrize("value", ["-1", "nan", "inf"])
    def test_visibility_weight_negative_or_not_finite_exits_2(self, dataset, tmp_path, capsys, value):
        out = tmp_path / "cnn.safetensors"
        assert train(dataset, out, "--visibility-weight", value) == 2
        assert one_line_error(capsys.readouterr().err, "visibility_weight must be a finite number >= 0, got")
        assert not out.exists()

    def test_visibility_weight_not_a_number_is_refused(self, dataset, tmp_path, capsys):
        refused_by_parser(dataset, tmp_path, capsys, ["--visibility-weight", "lots"],
                          "argument --visibility-weight: invalid float value: 'lots'")


def test_a_busy_machine_is_named_before_cpu_training_takes_every_core(monkeypatch):
    import detectors.detector as detector
    import ledcomm.cores

    monkeypatch.setattr(ledcomm.cores, "available_cores", lambda: 2)
    monkeypatch.setattr(detector.os, "getloadavg", lambda: (1.4, 1.0, 0.5))
    note = detector.busy_machine_note(None, "cpu")
    assert note is not None and "load 1.4 on 2 cores" in note and "--threads 1" in note
    assert detector.busy_machine_note(1, "cpu") is None  # threads asked for
    assert detector.busy_machine_note(None, "0") is None  # a GPU
    monkeypatch.setattr(detector.os, "getloadavg", lambda: (0.2, 0.2, 0.2))
    assert detector.busy_machine_note(None, "cpu") is None
    monkeypatch.setattr(ledcomm.cores, "available_cores", lambda: 1)
    monkeypatch.setattr(detector.os, "getloadavg", lambda: (3.0, 3.0, 3.0))
    assert detector.busy_machine_note(None, "cpu") is None  # one core: one thread anyway
