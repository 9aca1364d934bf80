"""ONNX weights that load but are broken (a NaN weight) or are another model's (other class names) are named,
never read as confident nonsense: the shipped files, altered in a temporary copy."""

import shutil
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import numpy_helper

from ledcomm.errors import WeightsError

WEIGHTS = Path(__file__).resolve().parents[2] / "detectors" / "weights"


def poisoned(name: str, tmp_path: Path) -> Path:
    """A copy of the shipped `name.onnx` (and its config) with one weight of its largest float tensor set to NaN."""
    model = onnx.load(str(WEIGHTS / f"{name}.onnx"))
    floats = [t for t in model.graph.initializer if numpy_helper.to_array(t).dtype.kind == "f"]
    target = max(floats, key=lambda t: numpy_helper.to_array(t).size)
    values = numpy_helper.to_array(target).copy()
    values.flat[0] = np.nan
    target.CopyFrom(numpy_helper.from_array(values, target.name))
    out = tmp_path / f"{name}.onnx"
    onnx.save(model, str(out))
    if (WEIGHTS / f"{name}.json").is_file():
        shutil.copy(WEIGHTS / f"{name}.json", tmp_path / f"{name}.json")
    return out


def test_a_decoder_with_a_nan_weight_says_so_where_it_read_every_row_as_red(tmp_path):
    from detectors.shipped import load_decoder

    decoder = load_decoder("cnn", poisoned("cnn", tmp_path))
    with pytest.raises(WeightsError, match="NaN or infinite probabilities"):
        decoder.predict_proba(np.full((2, 96, 48, 3), 128, np.uint8))


def test_a_mirror_filter_with_a_nan_weight_says_so_where_it_dropped_every_box(tmp_path):
    from detectors.mirror_filter import load_mirror_filter

    flt = load_mirror_filter(poisoned("mirror", tmp_path))
    frame = np.full((240, 320, 3), 90, np.uint8)
    with pytest.raises(WeightsError, match="mirror filter gave NaN or infinite logits"):
        flt.probability(frame, np.array([[100.0, 80.0, 140.0, 160.0]]), np.array([0]))


def test_a_detector_with_a_nan_weight_says_so_where_it_saw_nothing(tmp_path):
    from detectors.detector import OnnxDetector

    detector = OnnxDetector(poisoned("yolo", tmp_path))
    with pytest.raises(WeightsError, match="NaN or infinite outputs"):
        detector.detect(np.full((240, 320, 3), 90, np.uint8))


def test_a_detector_export_of_other_classes_is_refused(tmp_path):
    from detectors.detector import OnnxDetector

    model = onnx.load(str(WEIGHTS / "yolo.onnx"))
    for prop in model.metadata_props:
        if prop.key == "names":
            prop.value = "{0: 'person', 1: 'car', 2: 'dog', 3: 'cat', 4: 'bus'}"
    onnx.save(model, str(tmp_path / "other.onnx"))
    with pytest.raises(WeightsError, match=r"has classes \('person', 'car'"):
        OnnxDetector(tmp_path / "other.onnx")


@pytest.mark.parametrize("shape", [(8, 20000, 3), (20000, 8, 3)])
def test_a_frame_of_extreme_aspect_is_detected_in_not_a_crash(shape):
    """Its short side scaled to 0 px, and OpenCV failed; now it keeps one."""
    from detectors.detector import OnnxDetector

    [(boxes, scores, classes)] = OnnxDetector(WEIGHTS / "yolo.onnx").detect_arrays(np.zeros(shape, np.uint8))
    assert len(boxes) == len(scores) == len(classes)
