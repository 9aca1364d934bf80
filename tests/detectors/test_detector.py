"""Tests of detectors/detector.py and yolo_env.py: offline YOLO training, ONNX export, pre/post-processing."""

import os

import numpy as np
import pytest

from detectors.detector import (
    OnnxDetector,
    check_onnx_output,
    export_detector_onnx,
    letterbox,
    load_detector,
    nms,
    postprocess,
    prepare_frame,
    prepare_frames,
    train_detector,
)
from detectors.types import Detection, ImageError
from detectors.yolo_env import configure_offline
from ledcomm.errors import ConfigError, DatasetError, OutputError, WeightsError


class TestOfflineEnv:
    def test_sets_offline_variables_and_font(self, tmp_path):
        old = os.environ.get("YOLO_CONFIG_DIR")
        try:
            folder = configure_offline(tmp_path / "yolo")
            assert os.environ["YOLO_OFFLINE"] == "true" and os.environ["YOLO_AUTOINSTALL"] == "false"
            assert (folder / "Ultralytics" / "Arial.ttf").stat().st_size > 100_000
        finally:
            if old is None:
                os.environ.pop("YOLO_CONFIG_DIR", None)
            else:
                os.environ["YOLO_CONFIG_DIR"] = old


class TestPrepareFrames:
    @pytest.mark.parametrize(("frame", "message"), [
        (np.zeros((240, 320), np.uint8), "grayscale"),
        (np.zeros((240, 320, 1), np.uint8), "grayscale"),
        (np.zeros((240, 320, 3), np.float32), "uint8"),
        (np.zeros((240, 320, 4), np.uint8), r"\(H, W, 3\)"),
        (np.zeros((0, 320, 3), np.uint8), "empty"),
    ])
    def test_bad(self, frame, message):
        with pytest.raises(ImageError, match=message):
            prepare_frames(frame)

    def test_batch(self):
        assert len(prepare_frames(np.zeros((3, 24, 32, 3), np.uint8))) == 3

    def test_one_frame(self):
        frame = np.arange(24 * 32 * 3, dtype=np.uint8).reshape(24, 32, 3)
        assert (prepare_frame(frame[:, ::-1]) == frame[:, ::-1]).all()
        assert prepare_frame(frame[:, ::-1]).flags.c_contiguous
        with pytest.raises(ImageError, match=r"one frame \(H, W, 3\) expected, got a batch of shape \(2, 24, 32, 3\)"):
            prepare_frame(np.stack([frame, frame]))
        with pytest.raises(ImageError, match="got dtype float64"):
            prepare_frame(frame.astype(float))


class TestExportTarget:
    def test_an_export_writes_an_onnx_file_other_than_its_source(self, tmp_path):
        assert check_onnx_output(tmp_path / "w.pt", tmp_path / "w.onnx", "export") == tmp_path / "w.onnx"
        with pytest.raises(OutputError, match="export .*w.pt must end in .onnx"):
            check_onnx_output(tmp_path / "w.pt", tmp_path / "w.pt", "export")
        with pytest.raises(OutputError, match="export .*w.onnx is the weights being exported; give another .onnx"):
            check_onnx_output(tmp_path / "w.onnx", tmp_path / "sub" / ".." / "w.onnx", "export")

    @pytest.mark.parametrize("out", ["yolo.pt", "yolo.bin"])
    def test_the_detector_export_never_overwrites_its_checkpoint(self, tmp_path, out):
        import shutil

        from detectors.shipped import DETECTOR_PT

        pt = shutil.copyfile(DETECTOR_PT, tmp_path / "yolo.pt")
        before = pt.read_bytes()
        with pytest.raises(OutputError, match=f"detector ONNX export .*{out} must end in .onnx"):
            export_detector_onnx(pt, tmp_path / out)
        assert pt.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["yolo.pt"]


class TestLetterboxAndNms:
    def test_letterbox_pads_to_square(self):
        img, scale, pad = letterbox(np.zeros((240, 320, 3), np.uint8), 320)
        assert img.shape == (320, 320, 3) and scale == 1.0 and pad == (0, 40)
        assert img[0, 0, 0] == 114 and img[100, 100, 0] == 0

    def test_letterbox_with_stride_pads_to_the_next_multiple(self):
        img, scale, pad = letterbox(np.zeros((240, 320, 3), np.uint8), 320, stride=32)
        assert img.shape == (256, 320, 3) and scale == 1.0 and pad == (0, 8)
        img, scale, pad = letterbox(np.zeros((480, 640, 3), np.uint8), 320, stride=32)
        assert img.shape == (256, 320, 3) and scale == 0.5 and pad == (0, 8)

    def test_nms_keeps_best_of_overlapping(self):
        boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [50, 50, 60, 60]], float)
        assert nms(boxes, np.array([0.5, 0.9, 0.7]), 0.5).tolist() == [1, 2]

    def test_postprocess_maps_back_to_frame(self):
        raw = np.zeros((4 + 5, 2), np.float32)
        raw[:4, 0] = [160, 100, 20, 40]  # cx, cy, w, h in letterboxed pixels
        raw[4 + 2, 0] = 0.8  # class 2
        boxes, scores, classes = postprocess(raw, 0.25, 1.0, (0, 40), (240, 320))
        np.testing.assert_allclose(boxes, [[150, 40, 170, 80]])
        assert classes.tolist() == [2] and scores[0] == pytest.approx(0.8)


class TestTrainDetector:
    def test_training_lowers_the_loss(self, dataset, tmp_path):
        """From scratch, 15 epochs at 128 px on 30 renders: the training loss (box + cls + dfl) falls."""
        import csv

        out = train_detector(dataset, tmp_path / "yolo.pt", imgsz=128, epochs=15, batch=4, workers=0, device="cpu")
        with open(out.with_suffix(".results.csv"), newline="") as f:
            rows = [{k.strip(): float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        assert len(rows) == 15
        loss = [r["train/box_loss"] + r["train/cls_loss"] + r["train/dfl_loss"] for r in rows]
        first, last = np.mean(loss[:3]), np.mean(loss[-3:])
        assert last < 0.93 * first, loss  # still warming up at the end, yet ~15 % lower (a frozen net: ~0 %)

    def test_tiny_training_runs_offline_and_exports(self, tiny_detector, dataset):
        from datasets.io import read_png

        pt, onnx_path = tiny_detector
        assert pt.stat().st_size > 1_000_000 and onnx_path.stat().st_size > 1_000_000
        frame = read_png(next((dataset / "images" / "val").glob("*.png")))
        dets = OnnxDetector(onnx_path).detect(frame, conf=0.0)[0]
        assert all(isinstance(d, Detection) for d in dets)
        torch_dets = load_detector(pt, imgsz=64).detect(frame, conf=0.0)[0]
        assert all(isinstance(d, Detection) for d in torch_dets)

    def test_onnx_runs_the_frame_as_ultralytics_does(self, tiny_detector, dataset):
        """Free-size export: a wide frame is padded only to the stride, like ultralytics' `.pt` path."""
        from datasets.io import read_png

        pt, onnx_path = tiny_detector
        det = OnnxDetector(onnx_path)
        frame = read_png(next((dataset / "images" / "val").glob("*.png")))
        wide = np.ascontiguousarray(frame[: frame.shape[0] // 2])  # 2.7:1 → 64×24, runs at 64×32
        assert det.stride == 32 and det.letterbox(wide)[0].shape[:2] == (32, 64)
        ours = sorted((d.confidence for d in det.detect(wide, conf=0.0)[0]), reverse=True)
        theirs = sorted((d.confidence for d in load_detector(pt, imgsz=64).detect(wide, conf=0.0)[0]), reverse=True)
        k = min(len(ours), len(theirs), 20)
        assert k >= 5
        np.testing.assert_allclose(ours[:k], theirs[:k], rtol=1e-3, atol=1e-6)

    def test_both_runtimes_take_the_trained_size_unless_told_another(self, tiny_detector, dataset):
        from datasets.io import read_png

        pt, onnx_path = tiny_detector
        assert load_detector(pt).imgsz == 64 and load_detector(onnx_path).imgsz == 64
        frame = read_png(next((dataset / "images" / "val").glob("*.png")))
        big = load_detector(onnx_path, imgsz=128)
        h, w = frame.shape[:2]
        assert big.imgsz == 128 and big.letterbox(frame)[0].shape[:2] == (-(-round(h * 128 / w) // 32) * 32, 128)
        ours = sorted((d.confidence for d in big.detect(frame, conf=0.0)[0]), reverse=True)
        theirs = sorted((d.confidence for d in load_detector(pt, imgsz=128).detect(frame, conf=0.0)[0]), reverse=True)
        at_64 = sorted((d.confidence for d in load_detector(onnx_path).detect(frame, conf=0.0)[0]), reverse=True)
        assert len(ours) >= 5 and len(theirs) >= 5
        # torch and ONNX at 128 alike (an untrained net's near-equal scores may swap boxes in NMS: compare the best)
        np.testing.assert_allclose(ours[:2], theirs[:2], rtol=1e-3, atol=1e-6)
        assert not np.allclose(ours[:2], at_64[:2], rtol=1e-2)  # and not what 64 gives

    @pytest.mark.parametrize("imgsz", [100, 0, 2048, True, 320.0])
    def test_an_input_size_yolo_cannot_take_is_refused(self, tiny_detector, imgsz):
        for weights in tiny_detector:
            with pytest.raises(ConfigError, match=r"imgsz .*: must be a multiple of 32 in 32\.\.1280"):
                load_detector(weights, imgsz=imgsz)

    def test_a_fixed_size_export_runs_at_its_size_only(self, tiny_detector, tmp_path):
        import onnx

        model = onnx.load(str(tiny_detector[1]))
        for d, v in zip(model.graph.input[0].type.tensor_type.shape.dim, (1, 3, 64, 64), strict=True):
            d.dim_value = v  # the height and width fixed, as a non-dynamic export has them
        fixed = tmp_path / "fixed.onnx"
        onnx.save(model, str(fixed))
        assert load_detector(fixed).imgsz == 64 and load_detector(fixed, imgsz=64).imgsz == 64
        with pytest.raises(ConfigError, match="fixed-size export: it runs at imgsz 64 only, not 128"):
            load_detector(fixed, imgsz=128)

    def test_onnx_batches_give_the_boxes_of_one_frame_at_a_time(self, tiny_detector, dataset):
        """Frames of one size run as one batch, others in their own: each frame's boxes as if run alone."""
        from datasets.io import read_png

        det = OnnxDetector(tiny_detector[1])
        frames = [read_png(p) for p in sorted((dataset / "images" / "val").glob("*.png"))[:3]]
        frames.insert(1, np.ascontiguousarray(frames[0][: frames[0].shape[0] // 2]))  # another size between them
        together = det.detect_arrays(frames, conf=0.0)
        assert len(together) == 4 and all(len(t[0]) > 0 for t in together)
        for frame, batched in zip(frames, together, strict=True):
            for ours, alone in zip(batched, det.detect_arrays(frame, conf=0.0)[0], strict=True):
                np.testing.assert_array_equal(ours, alone)

    def test_half_weights_onnx_is_smaller_and_checked(self, tiny_detector, tmp_path):
        import onnx

        out = export_detector_onnx(tiny_detector[0], tmp_path / "half.onnx", imgsz=64, half_weights=True)
        assert out.stat().st_size < 0.6 * tiny_detector[1].stat().st_size
        assert OnnxDetector(out).imgsz == 64
        assert len(onnx.load(str(out)).graph.value_info) == 0  # shape notes ONNX Runtime infers itself
        import onnxruntime as ort

        x = np.random.default_rng(0).random((1, 3, 64, 64), dtype=np.float32)
        full, half = (ort.InferenceSession(str(p)).run(None, {"images": x})[0] for p in (tiny_detector[1], out))
        np.testing.assert_allclose(half, full, rtol=0.02, atol=0.05)  # the same outputs, to float16 storage

    def test_second_stage_continues_the_first(self, tiny_detector, dataset, tmp_path):
        import torch
        from ultralytics import YOLO

        def weights(model, keys=None):
            state = model.model.state_dict()
            return torch.cat([state[k].flatten().float() for k in keys or state if k.endswith(".weight")])

        pt = tiny_detector[0]
        # another seed than the first stage's, so a run that ignored `init` would start elsewhere
        out = train_detector(dataset, tmp_path / "stage2.pt", imgsz=64, epochs=1, batch=8, workers=0, device="cpu",
                             init=pt, seed=5)
        torch.manual_seed(123)
        random = YOLO("yolo11n.yaml")  # 80 classes: compare the layers of equal shape
        ours = YOLO(str(pt)).model.state_dict()
        keys = [k for k, v in random.model.state_dict().items() if k in ours and ours[k].shape == v.shape]
        first, second, fresh = weights(YOLO(str(pt)), keys), weights(YOLO(str(out)), keys), weights(random, keys)
        # a few steps from the first stage's weights stay near them; a fresh network is far away
        assert (second - first).norm() < 0.5 * (fresh - first).norm()
        with pytest.raises(WeightsError, match="not found"):
            train_detector(dataset, tmp_path / "x.pt", imgsz=64, epochs=1, init=tmp_path / "missing.pt")

    @staticmethod
    def _killed_after_first_save(monkeypatch, dataset, out, kwargs, after_save=lambda trainer: None):
        """Run `train_detector` until ultralytics has saved its first checkpoint, then stop it as a kill
        would (`after_save(trainer)` runs first: what else the kill leaves)."""
        from ultralytics.engine.trainer import BaseTrainer

        real = BaseTrainer.save_model

        def dies(trainer):
            real(trainer)
            after_save(trainer)
            raise KeyboardInterrupt

        with monkeypatch.context() as m:
            m.setattr(BaseTrainer, "save_model", dies)
            with pytest.raises(KeyboardInterrupt):
                train_detector(dataset, out, **kwargs)

    def test_killed_run_resumes_from_its_last_epoch(self, dataset, tmp_path, monkeypatch, capsys):
        import csv

        saves = []
        out = tmp_path / "yolo.pt"
        kwargs = dict(imgsz=64, epochs=2, batch=8, workers=0, device="cpu", seed=3)
        self._killed_after_first_save(monkeypatch, dataset, out, kwargs, lambda trainer: saves.append(trainer.epoch))
        work = tmp_path / ".yolo-train"
        assert saves == [0] and (work / "run" / "weights" / "last.pt").is_file() and not out.exists()
        assert train_detector(dataset, out, **kwargs) == out.absolute()
        assert "resuming" in capsys.readouterr().err
        with out.with_suffix(".results.csv").open() as fh:
            epochs = [int(float(row["epoch"])) for row in csv.DictReader(fh, skipinitialspace=True)]
        assert epochs == [1, 2]  # epoch 1 from the killed run, epoch 2 from the resumed one
        assert not work.exists()  # a finished run leaves only its weights and history
        assert len(load_detector(out).detect([np.zeros((64, 64, 3), np.uint8)])) == 1  # loads and runs

    def test_cpu_training_uses_every_core_and_the_loader_workers_asked_for(self, dataset, tmp_path, monkeypatch):
        """ultralytics alone trains on cpu_count - 1 torch threads (one on a 2-core machine) and no loader workers,
        whatever was asked."""
        import torch
        from ultralytics.engine.trainer import BaseTrainer

        from ledcomm.cores import available_cores

        steps = []
        real = BaseTrainer.optimizer_step

        def counted(trainer):
            steps.append((torch.get_num_threads(), trainer.train_loader.num_workers))
            real(trainer)

        monkeypatch.setattr(BaseTrainer, "optimizer_step", counted)
        out = tmp_path / "yolo.pt"
        kwargs = dict(imgsz=64, epochs=2, batch=8, device="cpu", seed=3)
        caller = torch.get_num_threads()
        torch.set_num_threads(available_cores() + 1)  # the caller's own setting, neither ours nor ultralytics'
        try:
            self._killed_after_first_save(monkeypatch, dataset, out, {**kwargs, "workers": 1, "threads": 1})
            assert torch.get_num_threads() == available_cores() + 1  # given back after the kill too
            fresh = len(steps)
            assert train_detector(dataset, out, **kwargs) == out.absolute()  # defaults: every core, no CPU workers
            assert torch.get_num_threads() == available_cores() + 1
        finally:
            torch.set_num_threads(caller)
        assert 0 < fresh < len(steps)  # steps of the first run and of the resumed one
        assert set(steps[:fresh]) == {(1, 1)} and set(steps[fresh:]) == {(available_cores(), 0)}

    def test_a_run_killed_after_its_training_ended_publishes_its_best(self, dataset, tmp_path, monkeypatch, capsys):
        """ultralytics marks last.pt finished (epoch -1) before its final validation; a kill from there on left
        a run that resuming could not go on with."""
        import shutil

        out = tmp_path / "yolo.pt"
        kwargs = dict(imgsz=64, epochs=1, batch=8, workers=0, device="cpu", seed=3)
        real = shutil.copyfile

        def killed_publishing(src, dst, *a, **k):
            if str(src).endswith("best.pt") and ".yolo.pt.tmp" in str(dst):
                raise KeyboardInterrupt
            return real(src, dst, *a, **k)

        with monkeypatch.context() as m:
            m.setattr(shutil, "copyfile", killed_publishing)
            with pytest.raises(KeyboardInterrupt):
                train_detector(dataset, out, **kwargs)
        assert not out.exists() and (tmp_path / ".yolo-train" / "run" / "weights" / "best.pt").is_file()
        assert train_detector(dataset, out, **kwargs) == out.absolute()
        assert "had finished training; taking its best checkpoint" in capsys.readouterr().err
        assert not (tmp_path / ".yolo-train").exists() and out.with_suffix(".results.csv").is_file()
        assert len(load_detector(out).detect([np.zeros((64, 64, 3), np.uint8)])) == 1

    def test_a_checkpoint_the_kill_left_half_written_starts_afresh(self, dataset, tmp_path, monkeypatch, capsys):
        out = tmp_path / "yolo.pt"
        kwargs = dict(imgsz=64, epochs=1, batch=8, workers=0, device="cpu", seed=3)
        # what a kill in the middle of ultralytics' write leaves
        self._killed_after_first_save(monkeypatch, dataset, out, kwargs,
                                      lambda trainer: (trainer.wdir / "last.pt").write_bytes(b""))
        assert train_detector(dataset, out, **kwargs) == out.absolute()
        assert "last.pt is damaged (" in capsys.readouterr().err
        assert len(load_detector(out).detect([np.zeros((64, 64, 3), np.uint8)])) == 1

    def test_run_folder_of_other_settings_is_not_resumed(self, dataset, tmp_path, capsys):
        work = tmp_path / ".yolo-train"
        (work / "run" / "weights").mkdir(parents=True)
        (work / "run" / "weights" / "last.pt").write_bytes(b"never unpickled")
        (work / "settings.json").write_text('{"seed": 99}')
        out = train_detector(dataset, tmp_path / "yolo.pt", imgsz=64, epochs=1, batch=8, workers=0, device="cpu")
        err = capsys.readouterr().err
        assert out.is_file() and "resuming" not in err and not work.exists()
        assert "holds a killed run of other settings (differs in: batch, data, epochs, imgsz" in err

    def test_failed_training_keeps_weights(self, tmp_path):
        out = tmp_path / "yolo.pt"
        out.write_bytes(b"good weights")
        (tmp_path / "broken").mkdir()
        with pytest.raises(DatasetError, match="data.yaml"):
            train_detector(tmp_path / "broken", out, imgsz=64, epochs=1)
        assert out.read_bytes() == b"good weights"

    def test_what_would_fail_inside_ultralytics_fails_first_and_leaves_nothing(self, dataset, tmp_path):
        import shutil

        import torch

        out = tmp_path / "yolo.pt"
        with pytest.raises(ConfigError, match=r"--device 'tpu': expected cpu, cuda, cuda:N, N"):
            train_detector(dataset, out, imgsz=64, epochs=1, device="tpu")
        if not torch.cuda.is_available():
            with pytest.raises(ConfigError, match="--device 0: no CUDA GPU is available"):
                train_detector(dataset, out, imgsz=64, epochs=1, device="0")
        fake = tmp_path / "fake.pt"
        torch.save({"a": 1}, fake)
        with pytest.raises(WeightsError, match=f"detector weights {fake} cannot be loaded"):
            train_detector(dataset, out, imgsz=64, epochs=1, init=fake)
        no_val = tmp_path / "no_val"
        shutil.copytree(dataset, no_val)
        for folder in ("images", "labels"):
            for f in (no_val / folder / "val").iterdir():
                f.unlink()
        with pytest.raises(DatasetError, match="no val images; the detector trains on train and validates on val"):
            train_detector(no_val, out, imgsz=64, epochs=1)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["fake.pt", "no_val"]  # no .yolo-train/ left

    def test_bad_arguments(self, tmp_path):
        with pytest.raises(ConfigError, match="imgsz 100"):
            train_detector(tmp_path, tmp_path / "y.pt", imgsz=100)
        with pytest.raises(ConfigError, match=r"must end in \.pt"):
            train_detector(tmp_path, tmp_path / "y.onnx", imgsz=64)


class TestLoadDetector:
    def test_truncated_pt(self, tiny_detector, tmp_path):
        bad = tmp_path / "cut.pt"
        bad.write_bytes(tiny_detector[0].read_bytes()[:5000])
        with pytest.raises(WeightsError, match="truncated or not an ultralytics checkpoint"):
            load_detector(bad)

    def test_foreign_onnx(self, tmp_path):
        bad = tmp_path / "x.onnx"
        bad.write_bytes(b"garbage")
        with pytest.raises(WeightsError, match="cannot be loaded"):
            load_detector(bad)

    def test_unknown_suffix_and_missing(self, tmp_path):
        with pytest.raises(WeightsError, match="expected a .pt"):
            load_detector(tmp_path / "w.bin")
        with pytest.raises(WeightsError, match="not found"):
            load_detector(tmp_path / "none.pt")
