"""Tests of detectors/cli.py through the `ledcomm` entry point: train-decoder, evaluate, decode on images."""

import json
import math

import numpy as np
import pytest

from datasets.io import read_png, write_png
from detectors.cli import decode_image
from ledcomm.cli import main


class TestTrainDecoderCommand:
    def test_trains_and_exports(self, dataset, tmp_path, capsys):
        out = tmp_path / "cnn.safetensors"
        code = main(["train-decoder", "--data", str(dataset), "--out", str(out), "--epochs", "1", "--export", "onnx",
                     "--half-onnx", "--half-weights", "--json"])
        assert code == 0
        result = json.loads(capsys.readouterr().out)
        assert out.is_file() and (tmp_path / "cnn.onnx").is_file() and result["epochs_run"] == 1
        assert "rows_changed" in json.loads(out.with_suffix(".train.json").read_text())["half_weights"]

    def test_a_validation_split_with_no_whole_message_is_reported_not_a_crash(self, tmp_path, capsys):
        """Its message accuracy is NaN (None in the result): the summary line failed to format it, exit 1 after
        the weights were written."""
        from datasets.generate import DatasetSpec, generate
        from detectors.scoring import message_in_view
        from detectors.train_decoder import load_crops
        from sim_render.config import load_config

        data = tmp_path / "few"
        generate(DatasetSpec(config=load_config("nominal"), n_images=5, seed=3, train_fraction=0.8, preset="nominal"),
                 data, workers=1)
        val = load_crops(data, "val")
        assert len(val) and not message_in_view(val.rows, val.messages).any()  # the case this test is about
        out = tmp_path / "cnn.safetensors"
        assert main(["train-decoder", "--data", str(data), "--out", str(out), "--epochs", "1"]) == 0
        assert "message accuracy n/a (no validation crop shows a whole message)" in capsys.readouterr().out
        assert out.is_file()

    def test_user_error_exit_2(self, tmp_path, capsys):
        code = main(["train-decoder", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "x")])
        assert code == 2 and "not found" in capsys.readouterr().err

    @pytest.mark.parametrize("extra, message", [
        (["--device", "tpu"], "--device 'tpu': expected cpu, cuda"),
        (["--half-onnx"], "give --export onnx with it"),
        (["--data", "{data}", "{data}"], "given twice (its images would count double)"),
    ])
    def test_device_and_export_options_are_checked(self, dataset, tmp_path, capsys, extra, message):
        out = tmp_path / "cnn.safetensors"
        extra = [a.format(data=dataset) for a in extra]
        assert main(["train-decoder", "--data", str(dataset), "--out", str(out), "--epochs", "1", *extra]) == 2
        assert message in capsys.readouterr().err and not out.exists()

    @pytest.mark.parametrize("extra, message", [
        (["--lr", "inf"], "--lr: must be a finite number > 0, got inf"),
        (["--lr", "nan"], "--lr: must be a finite number > 0, got nan"),
        (["--seed", "-1"], "--seed: must be in [0, 2**63 - 1], got -1"),
        (["--seed", str(2**64)], "--seed: must be in [0, 2**63 - 1]"),
    ])
    def test_numbers_out_of_range_are_refused_by_the_parser(self, dataset, tmp_path, capsys, extra, message):
        out = tmp_path / "cnn.safetensors"
        with pytest.raises(SystemExit) as stop:
            main(["train-decoder", "--data", str(dataset), "--out", str(out), "--epochs", "1", *extra])
        err = capsys.readouterr().err
        assert stop.value.code == 2 and message in err and "Traceback" not in err and not out.exists()

    @pytest.mark.parametrize("out, message", [
        ("{tmp}/file/cnn.safetensors", "is a file, not a folder"),
        ("{tmp}/cnn.pt", "must end in .safetensors"),
        ("{tmp}", "is a folder; give a file name"),
    ])
    def test_an_unwritable_out_fails_before_training(self, dataset, tmp_path, capsys, out, message):
        (tmp_path / "file").write_text("x")
        code = main(["train-decoder", "--data", str(dataset), "--out", out.format(tmp=tmp_path), "--epochs", "1"])
        err = capsys.readouterr().err
        assert code == 2 and message in err and "Traceback" not in err
        assert not list(tmp_path.glob("**/*.safetensors")) and not list(tmp_path.glob("**/*.train.json"))


class TestEvaluateCommand:
    def test_json_keys(self, dataset, tiny_decoder, tiny_detector, capsys):
        code = main(["evaluate", str(dataset), "--weights", str(tiny_decoder.weights), "--detector-weights",
                     str(tiny_detector[1]), "--json"])
        assert code == 0
        result = json.loads(capsys.readouterr().out)
        for key in ("row_accuracy", "message_accuracy", "undetected_error_rate", "map50", "reflection_fp_rate"):
            assert key in result
        from datasets.io import sha256_file

        weights = tiny_decoder.weights.absolute()
        assert result["decoder_weights"] == {"path": str(weights), "sha256": sha256_file(weights)}  # which decoder
        assert result["detector"]["imgsz"] == 64  # the size the tiny detector was trained at

    def test_the_detector_runs_at_the_size_asked_for(self, dataset, tiny_decoder, capsys):
        from detectors.shipped import DETECTOR_ONNX

        args = ["evaluate", str(dataset), "--weights", str(tiny_decoder.weights), "--detector-weights",
                str(DETECTOR_ONNX), "--json"]
        assert main(args) == 0
        trained = json.loads(capsys.readouterr().out)["detector"]
        assert trained["imgsz"] == 320 and trained["map50"] > 0.3
        assert main([*args, "--imgsz", "128"]) == 0
        smaller = json.loads(capsys.readouterr().out)["detector"]
        assert smaller["imgsz"] == 128 and smaller["images"] == trained["images"]
        assert smaller["map50"] < trained["map50"]  # frames shrunk to 128 px: fewer small objects found
        assert main([*args, "--imgsz", "100"]) == 2
        err = capsys.readouterr().err
        assert "imgsz 100: must be a multiple of 32 in 32..1280" in err and "Traceback" not in err

    def test_figures_over_no_crops_are_null_in_strict_json(self, capsys):
        import argparse

        from detectors.cli import _emit

        _emit(argparse.Namespace(json=True), {"row_accuracy": float("nan"), "bins": [{"n": 0, "acc": math.inf}]}, "")
        strict = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
        assert strict == {"row_accuracy": None, "bins": [{"n": 0, "acc": None}]}

    def test_an_image_the_detector_cannot_read_is_named(self, dataset):
        from detectors.evaluate import evaluate_detector
        from detectors.types import ImageError
        from ledcomm.errors import DatasetError

        class Refusing:
            def detect_arrays(self, image, conf):
                raise ImageError("frame 0 is empty or too small (1x1; at least 8x8)")

        with pytest.raises(DatasetError, match=r"images/train/\d+\.png: the detector cannot read this image \(frame 0"):
            evaluate_detector(Refusing(), dataset, progress=False)

    def test_table_says_where_the_errors_are(self, dataset, tiny_decoder, capsys):
        assert main(["evaluate", str(dataset), "--weights", str(tiny_decoder.weights), "--no-detector"]) == 0
        out = capsys.readouterr().out
        assert "wrong rows" in out and "by row visibility: 0.0-0.3" in out and "by frame-edge cut: uncut" in out

    def test_detector_options_without_the_detector(self, dataset, capsys):
        assert main(["evaluate", str(dataset), "--no-detector", "--mirror-filter", "m.onnx"]) == 2
        assert "--no-detector scores the decoder only" in capsys.readouterr().err
        assert main(["evaluate", str(dataset), "--no-detector", "--imgsz", "416"]) == 2
        assert "--no-detector scores the decoder only" in capsys.readouterr().err

    def test_vgg16_without_weights(self, dataset, capsys):
        assert main(["evaluate", str(dataset), "--decoder", "vgg16", "--no-detector"]) == 2
        assert "vgg16 is not shipped" in capsys.readouterr().err

    def test_train_a_mirror_filter_then_score_through_it(self, hard_dataset, tmp_path, capsys):
        out = tmp_path / "mirror.safetensors"
        assert main(["train-mirror-filter", "--data", str(hard_dataset), "--out", str(out), "--epochs", "3",
                     "--tau", "0.6", "--export", "onnx", "--json"]) == 0
        report = json.loads(capsys.readouterr().out)
        assert out.is_file() and report["mirror_images"] > 0 and len(report["losses"]) == 3
        assert report["onnx"] == str(out.with_suffix(".onnx")) and out.with_suffix(".onnx").is_file()
        assert json.loads(out.with_suffix(".json").read_text())["tau"] == 0.6
        assert main(["evaluate", str(hard_dataset), "--mirror-filter", str(out)]) == 0
        torch_run = capsys.readouterr().out
        assert "through the mirror filter (tau 0.6)" in torch_run
        assert main(["evaluate", str(hard_dataset), "--mirror-filter", str(out.with_suffix(".onnx"))]) == 0
        onnx_run = capsys.readouterr().out
        assert onnx_run.splitlines()[-2:] == torch_run.splitlines()[-2:]  # the same boxes pass either way

    def test_train_mirror_filter_bad_arguments(self, hard_dataset, tmp_path, capsys):
        args = ["train-mirror-filter", "--data", str(hard_dataset), "--out", str(tmp_path / "m.safetensors")]
        assert main([*args, "--tau", "2"]) == 2 and "tau 2.0 out of [0, 1]" in capsys.readouterr().err
        with pytest.raises(SystemExit) as stop:
            main([*args, "--epochs", "0"])
        assert stop.value.code == 2 and "--epochs: must be > 0" in capsys.readouterr().err
        assert not (tmp_path / "m.safetensors").exists()

    def test_train_mirror_filter_checks_out_first(self, tmp_path, capsys):
        """A bad --out is named before the datasets are even looked at (box extraction takes minutes)."""
        (tmp_path / "m.onnx").mkdir()
        for out, message in ((tmp_path / "m.onnx", "is a folder"), (tmp_path / "b.onnx", "must end in .safetensors")):
            assert main(["train-mirror-filter", "--data", str(tmp_path / "none"), "--out", str(out)]) == 2
            assert message in capsys.readouterr().err

    def test_train_mirror_filter_needs_datasets(self, tmp_path, capsys):
        assert main(["train-mirror-filter", "--data", str(tmp_path), "--out", str(tmp_path / "m.safetensors")]) == 2
        assert "manifest.json: missing" in capsys.readouterr().err

    def test_the_shipped_mirror_filter_by_default_or_none(self, hard_dataset, capsys):
        assert main(["evaluate", str(hard_dataset), "--no-mirror-filter"]) == 0
        plain = capsys.readouterr().out
        assert "mirror filter" not in plain
        from detectors.mirror_filter import load_mirror_filter
        from detectors.shipped import MIRROR_ONNX

        assert main(["evaluate", str(hard_dataset)]) == 0
        tau = load_mirror_filter(MIRROR_ONNX).config.tau  # the shipped filter's threshold (make weights sets it)
        assert f"through the mirror filter (tau {tau:g})" in capsys.readouterr().out
        with pytest.raises(SystemExit) as stop:
            main(["evaluate", str(hard_dataset), "--no-mirror-filter", "--mirror-filter", "m.onnx"])
        assert stop.value.code == 2 and "not allowed with argument" in capsys.readouterr().err

    def test_a_missing_mirror_filter_fails_before_the_long_part(self, dataset, tmp_path, capsys):
        assert main(["evaluate", str(dataset), "--mirror-filter", str(tmp_path / "none.safetensors")]) == 2
        assert "mirror filter weights" in capsys.readouterr().err


class TestDecodeImage:
    def test_the_shipped_weights_read_what_the_labels_say(self, dataset):
        """The three tallest fully visible towers: as crops and within their whole frames, the right rows."""
        import json

        with open(dataset / "crops" / "train.jsonl") as f:
            labels = [json.loads(line) for line in f]
        tall = sorted((r for r in labels if min(r["row_visibility"]) == 1.0), key=lambda r: -r["height_px"])[:3]
        checked = 0
        for r in tall:
            rows = [6 if s < 0 else s for s in r["rows"]]  # a label's -1 (not visible) reads as 6 (off)
            crop = decode_image(dataset / "crops" / "train" / r["crop"])
            assert crop["towers"][0]["symbols"] == rows, r["crop"]
            if r["message"] is not None and -1 not in r["rows"]:  # a dead row hides the message it was part of
                assert crop["towers"][0]["message"] == r["message"]
                checked += 1
            frame = decode_image(dataset / "images" / "train" / r["image"])
            x0, y0, x1, y1 = r["box"]
            at = [t for t in frame["towers"] if t["box"][0] < (x0 + x1) / 2 < t["box"][2] and
                  t["box"][1] < (y0 + y1) / 2 < t["box"][3]]
            assert [t["symbols"] for t in at] == [rows], r["image"]
        assert checked >= 1

    def test_crop(self, dataset, tiny_decoder, tmp_path):
        crop = next((dataset / "crops" / "train").glob("*.png"))
        out = decode_image(crop, annotate=tmp_path / "a.png", weights=tiny_decoder.weights)
        assert out["kind"] == "crop" and len(out["towers"]) == 1 and len(out["towers"][0]["symbols"]) == 8
        assert read_png(tmp_path / "a.png").shape[0] > 96

    def test_frame(self, dataset, tiny_decoder, tiny_detector, tmp_path):
        frame = next((dataset / "images" / "train").glob("*.png"))
        out = decode_image(frame, annotate=tmp_path / "f.png", weights=tiny_decoder.weights,
                           detector_weights=tiny_detector[1])
        assert out["kind"] == "frame" and isinstance(out["text"], str)
        assert read_png(tmp_path / "f.png").shape == (480, 640, 3)

    def test_camera_options_scale_floor_distances(self, dataset, tiny_decoder):
        """Floor distances (rats, grain, chargers) are proportional to the camera height at zero pitch."""
        frames = sorted((dataset / "images" / "train").glob("*.png"))
        low = high = None
        for frame in frames:  # the first frame where the shipped detector finds an object on the floor
            low = decode_image(frame, weights=tiny_decoder.weights)
            if low["objects"]:
                high = decode_image(frame, weights=tiny_decoder.weights, camera_height_m=2 * 0.154)
                break
        assert low["objects"], "the shipped detector found nothing in the test frames"
        for a, b in zip(low["objects"], high["objects"], strict=True):
            assert b["bearing_rad"] == pytest.approx(a["bearing_rad"])
            assert b["distance_m"] == pytest.approx(2 * a["distance_m"], rel=1e-6)

    def test_bad_camera_option(self, dataset, capsys):
        frame = next((dataset / "images" / "train").glob("*.png"))
        assert main(["decode", str(frame), "--pitch", "75"]) == 2
        assert "pitch_deg 75.0 out of [-60, 60]" in capsys.readouterr().err

    def test_annotate_checks_its_path_and_never_overwrites_the_input(self, dataset, tmp_path, capsys):
        crop = tmp_path / "crop.png"
        crop.write_bytes(next((dataset / "crops" / "train").glob("*.png")).read_bytes())
        before = crop.read_bytes()
        (tmp_path / "file").write_text("x")
        for target, message in ((crop, "is the image being decoded"), (tmp_path, "is a folder"),
                                (tmp_path / "file" / "a.png", "is a file, not a folder"),
                                (tmp_path / "a.jpg", "must end in .png")):
            assert main(["decode", str(crop), "--annotate", str(target)]) == 2
            assert message in capsys.readouterr().err
        assert crop.read_bytes() == before and not (tmp_path / "a.jpg").exists()

    def test_image_options_with_row_letters(self, tmp_path, capsys):
        assert main(["decode", "g,y,g,r,r,r,y,y", "--annotate", str(tmp_path / "a.png")]) == 2
        assert "--annotate is for images" in capsys.readouterr().err

    def test_unreadable(self, tmp_path, capsys):
        bad = tmp_path / "x.png"
        bad.write_bytes(b"not a png")
        assert main(["decode", str(bad)]) == 2
        assert "not a readable image" in capsys.readouterr().err

    def test_a_strip_too_flat_for_a_frame_and_too_wide_for_a_crop_is_named(self, tmp_path, capsys):
        from datasets.io import write_png

        write_png(tmp_path / "strip.png", np.zeros((4, 500, 3), np.uint8))
        assert main(["decode", str(tmp_path / "strip.png")]) == 2
        assert capsys.readouterr().err == (f"ledcomm decode: error: {tmp_path / 'strip.png'}: 500x4 is too small for a "
                                           "camera frame (at least 8 px each way) and too wide for a tower crop\n")

    def test_grayscale_png_is_read_as_rgb(self, tmp_path, tiny_decoder):
        path = tmp_path / "g.png"
        write_png(path, np.repeat(np.full((96, 32, 1), 90, np.uint8), 3, axis=2))
        out = decode_image(path, weights=tiny_decoder.weights)
        assert out["kind"] == "crop" and "grey image: LED colours cannot be told apart" in out["warning"]
        write_png(path, np.random.default_rng(0).integers(0, 256, (96, 32, 3), dtype=np.uint8))
        assert "warning" not in decode_image(path, weights=tiny_decoder.weights)
