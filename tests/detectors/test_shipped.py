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
    def test_auto_takes_the_onnx_export_on_a_cpu(self):
        import torch

        from detectors.detector import OnnxDetector, UltralyticsDetector
        from detectors.shipped import DETECTOR_ONNX, DETECTOR_PT, load_default_detector

        det = load_default_detector()
        if torch.cuda.is_available():
            assert isinstance(det, UltralyticsDetector) and det.path == DETECTOR_PT
        else:
            assert isinstance(det, OnnxDetector) and det.path == DETECTOR_ONNX
            assert det.stride == 32  # the shipped export has a free frame size: 320×240 runs at 320×256
        assert isinstance(load_default_detector(runtime="torch"), UltralyticsDetector)
        assert isinstance(load_default_detector(runtime="onnx"), OnnxDetector)

    def test_unknown_runtime(self):
        from detectors.shipped import load_default_detector

        with pytest.raises(ConfigError, match="runtime 'tpu'"):
            load_default_detector(runtime="tpu")


class TestShippedMirrorFilter:
    def test_the_export_is_the_trained_filter(self):
        from detectors.mirror_filter import OnnxMirrorFilter, load_mirror_filter
        from detectors.shipped import MIRROR_ONNX, MIRROR_WEIGHTS

        torch_filter, onnx_filter = load_mirror_filter(MIRROR_WEIGHTS), load_mirror_filter(MIRROR_ONNX)
        assert isinstance(onnx_filter, OnnxMirrorFilter) and onnx_filter.config == torch_filter.config
        assert torch_filter.config.tau == 0.5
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
