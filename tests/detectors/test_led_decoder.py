"""Tests of detectors/led_decoder.py: crop checks, resizing, DecoderOutput."""

import numpy as np
import pytest

from detectors.led_decoder import DecoderOutput, prepare_crops
from detectors.types import ImageError
from ledcomm.errors import ConfigError


class TestPrepareCrops:
    def test_single_crop_gets_batch_axis(self):
        out = prepare_crops(np.zeros((96, 32, 3), np.uint8))
        assert out.shape == (1, 96, 32, 3) and out.dtype == np.uint8

    def test_resizes_to_decoder_size(self):
        out = prepare_crops(np.full((2, 48, 20, 3), 200, np.uint8), (96, 32))
        assert out.shape == (2, 96, 32, 3) and int(out.max()) == 200

    def test_list_of_sizes(self):
        out = prepare_crops([np.zeros((50, 10, 3), np.uint8), np.zeros((200, 70, 3), np.uint8)], (96, 32))
        assert out.shape == (2, 96, 32, 3)

    def test_empty_batch(self):
        assert prepare_crops(np.zeros((0, 96, 32, 3), np.uint8), (96, 32)).shape == (0, 96, 32, 3)

    @pytest.mark.parametrize(
        ("crops", "message"),
        [
            (np.zeros((96, 32, 3), np.float32), "uint8"),
            (np.zeros((2, 96, 32, 3), np.float64), "dtype float64"),
            (np.zeros((96, 32), np.uint8), "grayscale"),
            (np.zeros((2, 96, 32, 1), np.uint8), "grayscale"),
            (np.zeros((2, 96, 32, 4), np.uint8), "3 channels"),
            (np.zeros((0, 32, 3), np.uint8), "empty"),
            (np.zeros((2, 0, 32, 3), np.uint8), "empty"),
            (np.zeros((1, 2, 96, 32, 3), np.uint8), "shape"),
        ],
    )
    def test_bad_input(self, crops, message):
        with pytest.raises(ImageError, match=message):
            prepare_crops(crops, (96, 32))

    def test_image_error_is_a_config_error(self):
        assert issubclass(ImageError, ConfigError)


class TestDecoderOutput:
    def test_symbols_and_frames(self):
        probs = np.zeros((2, 8, 7), np.float32)
        probs[0, :, 2] = 1.0
        probs[1, :, 6] = 0.9
        probs[1, :, 0] = 0.1
        out = DecoderOutput(probs)
        assert out.symbols.tolist() == [[2] * 8, [6] * 8]
        assert out.frames[1].has_off_rows and len(out) == 2
        np.testing.assert_allclose(out.row_confidence[1], 0.9)

    def test_read_sets_unsure_rows_to_not_visible_unless_one_alone(self):
        probs = np.full((3, 8, 7), 0.02, np.float32)
        probs[:, :, 3] = 0.88
        probs[:, 5] = [0.4, 0.35, 0.05, 0.05, 0.05, 0.05, 0.05]  # row 5: an unsure red
        probs[1, 2] = [0.05, 0.05, 0.45, 0.3, 0.05, 0.05, 0.05]  # crop 1, row 2: an unsure green too
        probs[2, 0] = [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.7]  # crop 2, row 0: not visible, sure
        probs[2, 7] = [0.05, 0.05, 0.05, 0.05, 0.05, 0.3, 0.45]  # crop 2, row 7: not visible, unsure
        out = DecoderOutput(probs)
        assert out.symbols[0].tolist() == [3, 3, 3, 3, 3, 0, 3, 3]
        assert out.read()[0].tolist() == [3, 3, 3, 3, 3, 0, 3, 3]  # the lone unsure colour is kept
        assert out.read()[1].tolist() == [3, 3, 6, 3, 3, 6, 3, 3]  # two unsure colours: both dropped
        assert out.read()[2].tolist() == [6, 3, 3, 3, 3, 0, 3, 6]  # unsure not-visible rows do not count
        assert out.read(0.0).tolist() == out.symbols.tolist()
        assert out.read(0.95).tolist() == [[6] * 8] * 3
        for bad in (float("nan"), 1.5, "0.7"):  # NaN read every row as sure
            with pytest.raises(ConfigError, match=r"min_confidence .*: must be a number in \[0, 1\]"):
                out.read(bad)

    def test_bad_shape(self):
        with pytest.raises(ImageError, match=r"\(N, 8, 7\)"):
            DecoderOutput(np.zeros((2, 8, 6)))
