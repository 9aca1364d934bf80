"""Tests of detectors/shipped.py: decoders by name, and the errors for bad names and weights."""

import json

import pytest

from detectors.classical import ClassicalDecoder
from detectors.shipped import load_decoder
from ledcomm.errors import ConfigError, WeightsError


class TestLoadDecoder:
    def test_classical_default_and_json(self, tmp_path):
        assert isinstance(load_decoder("classical"), ClassicalDecoder)
        path = tmp_path / "t.json"
        path.write_text(json.dumps({"thresholds": {"lit_value": 70.0}}))
        assert load_decoder("classical", path).config.lit_value == 70.0

    def test_bad_classical_json(self, tmp_path):
        path = tmp_path / "t.json"
        path.write_text(json.dumps({"thresholds": {"lit_value": 999.0}}))
        with pytest.raises(WeightsError, match="not valid"):
            load_decoder("classical", path)

    @pytest.mark.parametrize(("content", "message"), [
        (b"\x83\x00binary", "not a JSON file with a 'thresholds' mapping"),
        (b'{"thresholds": [1]}', "'thresholds' must be a mapping"),
        (b'{"thresholds": {"foo": 1}}', "unknown key.s. foo; allowed: lit_value"),
        (b'{"thresholds": {"tower_aspect": Infinity}}', "tower_aspect=inf must be a finite number"),
        (b'{"thresholds": {"refine_px": 2.5}}', "refine_px=2.5 must be an integer"),
        (b'{"thresholds": {"margin": "0.2"}}', "margin='0.2' must be a finite number"),
    ])
    def test_classical_thresholds_files_are_checked(self, tmp_path, content, message):
        path = tmp_path / "t.json"
        path.write_bytes(content)
        with pytest.raises(WeightsError, match=message):
            load_decoder("classical", path)

    def test_trained_weights_by_name(self, tiny_decoder):
        assert load_decoder("cnn", tiny_decoder.weights).name == "cnn"
        with pytest.raises(WeightsError, match="hold a cnn network, not vgg16"):
            load_decoder("vgg16", tiny_decoder.weights)

    def test_unknown_name_and_runtime(self):
        with pytest.raises(ConfigError, match="allowed: cnn, vgg16, classical"):
            load_decoder("resnet")
        with pytest.raises(ConfigError, match="runtime 'tpu'"):
            load_decoder("cnn", runtime="tpu")

    def test_vgg16_is_not_shipped(self):
        with pytest.raises(WeightsError, match="vgg16 is not shipped"):
            load_decoder("vgg16")

    def test_auto_takes_the_onnx_cnn_on_a_cpu(self):
        import torch

        from detectors.network_decoder import OnnxDecoder, TorchDecoder

        dec = load_decoder("cnn")
        assert isinstance(dec, TorchDecoder if torch.cuda.is_available() else OnnxDecoder)
        assert isinstance(load_decoder("cnn", runtime="torch"), TorchDecoder)
        assert isinstance(load_decoder("cnn", runtime="onnx"), OnnxDecoder)

    def test_wrong_suffix(self, tmp_path):
        with pytest.raises(WeightsError, match="expected .safetensors or .onnx"):
            load_decoder("cnn", tmp_path / "w.pt")


class TestLoadDefaultDetector:
    def test_auto_takes_the_onnx_export_on_a_cpu_behind_the_shipped_mirror_filter(self):
        import torch

        from detectors.detector import OnnxDetector, UltralyticsDetector
        from detectors.mirror_filter import FilteredDetector, OnnxMirrorFilter
        from detectors.shipped import DETECTOR_ONNX, DETECTOR_PT, MIRROR_ONNX, MIRROR_WEIGHTS, load_default_detector

        det = load_default_detector()
        assert isinstance(det, FilteredDetector)
        if torch.cuda.is_available():
            assert isinstance(det.inner, UltralyticsDetector) and det.inner.path == DETECTOR_PT
            assert det.mirror.path == MIRROR_WEIGHTS
        else:
            assert isinstance(det.inner, OnnxDetector) and det.inner.path == DETECTOR_ONNX
            assert det.inner.stride == 32  # the shipped export has a free frame size: 320×240 runs at 320×256
            assert isinstance(det.mirror, OnnxMirrorFilter) and det.mirror.path == MIRROR_ONNX
        on_torch = load_default_detector(runtime="torch")
        assert isinstance(on_torch.inner, UltralyticsDetector) and on_torch.mirror.path == MIRROR_WEIGHTS
        on_onnx = load_default_detector(runtime="onnx")
        assert isinstance(on_onnx.inner, OnnxDetector) and on_onnx.mirror.path == MIRROR_ONNX

    def test_the_filter_stands_only_behind_the_shipped_detector_unless_named(self, tmp_path):
        import shutil

        from detectors.detector import OnnxDetector
        from detectors.mirror_filter import FilteredDetector
        from detectors.shipped import DETECTOR_ONNX, MIRROR_WEIGHTS, load_default_detector

        assert isinstance(load_default_detector(mirror_filter=None), OnnxDetector)
        assert isinstance(load_default_detector(DETECTOR_ONNX, mirror_filter=None), OnnxDetector)
        other = shutil.copyfile(DETECTOR_ONNX, tmp_path / "yolo.onnx")  # other weights: it learned the shipped boxes
        assert isinstance(load_default_detector(other), OnnxDetector)
        named = load_default_detector(DETECTOR_ONNX, mirror_filter=MIRROR_WEIGHTS)
        assert isinstance(named, FilteredDetector) and named.mirror.path == MIRROR_WEIGHTS

    def test_the_shipped_detector_named_by_its_path_keeps_the_shipped_filter(self, monkeypatch):
        from detectors.detector import OnnxDetector, UltralyticsDetector
        from detectors.mirror_filter import FilteredDetector, OnnxMirrorFilter
        from detectors.perception import Perception
        from detectors.shipped import DETECTOR_ONNX, DETECTOR_PT, MIRROR_ONNX, MIRROR_WEIGHTS, load_default_detector

        monkeypatch.chdir(DETECTOR_ONNX.parent)
        for path in (DETECTOR_ONNX, str(DETECTOR_ONNX), "yolo.onnx", DETECTOR_ONNX.parent / ".." / "weights/yolo.onnx"):
            det = load_default_detector(path)
            assert isinstance(det, FilteredDetector) and isinstance(det.inner, OnnxDetector)
            assert isinstance(det.mirror, OnnxMirrorFilter) and det.mirror.path == MIRROR_ONNX
        on_torch = load_default_detector(DETECTOR_PT)
        assert isinstance(on_torch.inner, UltralyticsDetector) and on_torch.mirror.path == MIRROR_WEIGHTS
        perception = Perception(detector=DETECTOR_ONNX, decoder="classical")
        assert isinstance(perception.detector, FilteredDetector) and perception.detector.mirror.path == MIRROR_ONNX

    def test_the_filter_drops_only_robot_and_tower_boxes(self, hard_dataset):
        import numpy as np

        from datasets.io import read_png
        from detectors.evaluate import load_detection_truth
        from detectors.shipped import load_default_detector
        from sim_render.classes import LED_TOWER, ROBOT

        frames = [read_png(p) for p in load_detection_truth(hard_dataset, "train")[0][:30]]
        plain = load_default_detector(mirror_filter=None).detect_arrays(frames, conf=0.05)
        filtered = load_default_detector().detect_arrays(frames, conf=0.05)
        dropped = 0
        for (b0, s0, c0), (b1, s1, c1) in zip(plain, filtered, strict=True):
            kept = [i for i, box in enumerate(b0.tolist()) if box in b1.tolist()]
            assert len(kept) == len(b1)  # nothing added, nothing moved
            assert s0[kept].tolist() == s1.tolist() and c0[kept].tolist() == c1.tolist()
            gone = np.setdiff1d(np.arange(len(b0)), kept)
            assert np.isin(c0[gone], [ROBOT, LED_TOWER]).all()  # only robots and towers are judged
            dropped += len(gone)
        assert dropped > 0 and sum(len(b) for b, _, _ in filtered) > dropped

    def test_bad_arguments_are_named(self, tmp_path):
        from detectors.shipped import load_default_detector

        with pytest.raises(ConfigError, match="runtime 'tpu'"):
            load_default_detector(runtime="tpu")
        with pytest.raises(WeightsError, match="mirror filter weights .*m.onnx not found"):
            load_default_detector(mirror_filter=tmp_path / "m.onnx")
        with pytest.raises(WeightsError, match="mirror filter weights none not found"):
            load_default_detector(mirror_filter="none")  # a string other than "shipped" is a path


class TestShippedMirrorFilter:
    def test_the_export_is_the_trained_filter(self):
        from detectors.mirror_filter import OnnxMirrorFilter, load_mirror_filter
        from detectors.shipped import MIRROR_ONNX, MIRROR_WEIGHTS

        torch_filter, onnx_filter = load_mirror_filter(MIRROR_WEIGHTS), load_mirror_filter(MIRROR_ONNX)
        assert isinstance(onnx_filter, OnnxMirrorFilter) and onnx_filter.config == torch_filter.config
        assert torch_filter.config.tau == 0.35  # make weights: --tau 0.35, chosen on validation renders
        import numpy as np

        frame = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)
        boxes = np.array([[10, 10, 60, 90], [100, 50, 130, 120], [150, 20, 300, 230]], float)
        classes = np.array([0, 4, 0])
        np.testing.assert_allclose(onnx_filter.probability(frame, boxes, classes),
                                   torch_filter.probability(frame, boxes, classes), atol=1e-5)


def test_the_shipped_weights_fit_the_size_budget():
    from detectors.shipped import WEIGHTS_DIR

    files = [p for p in WEIGHTS_DIR.iterdir() if p.suffix in (".safetensors", ".onnx", ".pt")]
    assert {p.name for p in files} >= {"cnn.safetensors", "cnn.onnx", "yolo.pt", "yolo.onnx", "mirror.onnx"}
    assert sum(p.stat().st_size for p in files) <= 15_000_000
