"""Shared fixtures of the detectors tests: small datasets of real renders and tiny trained models, once per session."""

import pytest

from datasets.generate import DatasetSpec, generate
from sim_render.config import load_config


@pytest.fixture(scope="session")
def dataset(tmp_path_factory):
    """40 real nominal renders at 320x240 (seed 77, 3/4 train); treat as read-only."""
    out = tmp_path_factory.mktemp("detectors") / "nominal"
    spec = DatasetSpec(config=load_config("nominal"), n_images=40, seed=77, train_fraction=0.75, preset="nominal")
    generate(spec, out, workers=1)
    return out


@pytest.fixture(scope="session")
def hard_dataset(tmp_path_factory):
    """60 hard-preset renders (glossy walls, seed 78, 9/10 train): some reflected robots fool the shipped detector."""
    out = tmp_path_factory.mktemp("reflections") / "hard"
    generate(DatasetSpec(config=load_config("hard"), n_images=60, seed=78, train_fraction=0.9, preset="hard"), out,
             workers=1)
    return out


@pytest.fixture(scope="session")
def tiny_decoder(dataset, tmp_path_factory):
    """A cnn decoder trained (no augmentation, 25 epochs) on `dataset`; the best validation epoch (TrainResult)."""
    from detectors.train_decoder import TrainConfig, train_decoder

    out = tmp_path_factory.mktemp("decoder") / "cnn.safetensors"
    config = TrainConfig(epochs=25, batch_size=16, lr=5e-3, patience=25, seed=3, augment=False)
    return train_decoder(dataset, out, config, progress=False)


@pytest.fixture(scope="session")
def tiny_detector(dataset, tmp_path_factory):
    """A YOLO detector trained for 1 epoch at imgsz 64 on `dataset`, and its ONNX export: (pt, onnx)."""
    from detectors.detector import export_detector_onnx, train_detector

    out = tmp_path_factory.mktemp("detector") / "yolo.pt"
    pt = train_detector(dataset, out, imgsz=64, epochs=1, batch=8, workers=0, device="cpu")
    return pt, export_detector_onnx(pt, imgsz=64)
