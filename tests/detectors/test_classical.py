"""Tests of detectors/classical.py: the OpenCV baseline on synthetic and real crops."""

import numpy as np
import pytest

from detectors.classical import REFERENCE_HUES_DEG, ClassicalConfig, ClassicalDecoder, fit_thresholds
from detectors.train_decoder import load_crops
from ledcomm.errors import ConfigError
from ledcomm.palette import NOT_VISIBLE, PALETTE


def _painted_crop(symbols, h=96, w=32):
    """A crop with the 8-row band where the crop geometry puts it, each row painted its reference colour."""
    crop = np.full((h, w, 3), 30, np.uint8)
    dec = ClassicalDecoder()
    top, bottom = dec.band((h, w), np.zeros((h, w), bool))
    edges = np.linspace(top, bottom, 9)
    for r, s in enumerate(symbols):
        if s != NOT_VISIBLE:
            crop[int(round(edges[r])) + 1 : int(round(edges[r + 1])) - 1, 6:26] = PALETTE[s].camera_rgb
    return crop


class TestClassical:
    def test_reference_hues_are_distinct(self):
        assert len(np.unique(np.round(REFERENCE_HUES_DEG))) == 6

    def test_reads_painted_rows(self):
        symbols = [0, 1, 2, 3, 4, 5, NOT_VISIBLE, 0]
        out = ClassicalDecoder().decode(_painted_crop(symbols))
        assert out.symbols[0].tolist() == symbols
        np.testing.assert_allclose(out.probs.sum(-1), 1.0, atol=1e-5)

    def test_dark_crop_is_not_visible(self):
        out = ClassicalDecoder().decode(np.zeros((2, 96, 32, 3), np.uint8))
        assert (out.symbols == NOT_VISIBLE).all()

    def test_beats_chance_on_real_crops(self, dataset):
        crops = load_crops(dataset, "train")
        pred = ClassicalDecoder().decode(crops.images).symbols
        scored = crops.heights_px >= 24
        assert (pred[scored] == crops.rows[scored]).mean() > 0.3  # chance is 1/7

    def test_bad_threshold(self):
        with pytest.raises(ConfigError, match="column_fraction"):
            ClassicalConfig(column_fraction=0.0)

    def test_fit_thresholds_picks_best_grid_point(self):
        crops = np.stack([_painted_crop([0, 1, 2, 3, 4, 5, 0, 1]), _painted_crop([5, 4, 3, 2, 1, 0, 5, 4])])
        rows = np.array([[0, 1, 2, 3, 4, 5, 0, 1], [5, 4, 3, 2, 1, 0, 5, 4]])
        config, acc = fit_thresholds(crops, rows, {"lit_value": (20.0, 250.0)})
        assert config.lit_value == 20.0 and acc == 1.0
