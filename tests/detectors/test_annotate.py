"""Tests of detectors/annotate.py: pictures of what perception read, and the inputs they refuse."""

import numpy as np
import pytest

from detectors.annotate import annotate_crop, annotate_frame
from detectors.types import ImageError, Observation
from ledcomm.errors import ConfigError
from ledcomm.frame import LedFrame

FRAME = np.zeros((240, 320, 3), np.uint8)
CROP = np.full((96, 32, 3), 200, np.uint8)
ROWS = LedFrame((0, 1, 2, 3, 4, 5, 0, 1))
SEEN = Observation("robot", 0.1, 1.0, box=(10, 10, 20, 40), frame=ROWS)


class TestAnnotateCrop:
    def test_enlarges_the_crop_beside_its_rows(self):
        out = annotate_crop(CROP, ROWS, "x", scale=2)
        assert out.dtype == np.uint8 and out.shape == (2 * 96 + 40, 260, 3)
        assert (out[:192, :64] == 200).all()
        assert (annotate_crop(CROP[:, ::-1], tuple(ROWS.symbols), "x") == annotate_crop(CROP, ROWS, "x")).all()

    def test_float_crop_is_refused_not_drawn_black(self):
        with pytest.raises(ImageError, match="crop 0 must be uint8 RGB"):
            annotate_crop(CROP.astype(np.float32) / 255, ROWS, "x")

    @pytest.mark.parametrize(("crop", "message"), [
        (CROP[..., 0], "grayscale"),
        (CROP[:0], "empty"),
        (np.stack([CROP, CROP]), "annotate_crop draws one crop .H, W, 3., got a batch of 2"),
    ])
    def test_bad_crops(self, crop, message):
        with pytest.raises(ImageError, match=message):
            annotate_crop(crop, ROWS, "x")

    @pytest.mark.parametrize("scale", [0, -1, 1.5, 100000])  # 100000 asked OpenCV for terabytes
    def test_bad_scale(self, scale):
        with pytest.raises(ConfigError, match=f"annotate scale {scale}: must be an integer in 1..16"):
            annotate_crop(CROP, ROWS, "x", scale=scale)


class TestAnnotateFrame:
    def test_draws_the_box(self):
        out = annotate_frame(FRAME, [SEEN], scale=2)
        assert out.shape == (480, 640, 3) and out[20:81, 20].any()
        huge = Observation("rat", 0.0, 1.0, box=(10, 10, 20, 1e30))  # drawn clipped, not a cv2 error
        assert annotate_frame(FRAME, [huge]).shape == (480, 640, 3)

    def test_one_list_per_frame_is_refused(self):
        with pytest.raises(ConfigError, match=r"observations must be one frame's list, e.g. perceive\(...\)\[0\]"):
            annotate_frame(FRAME, [[SEEN]])
        with pytest.raises(ConfigError, match="observations.0. must be an Observation, got dict"):
            annotate_frame(FRAME, [{"box": (1, 2, 3, 4)}])

    @pytest.mark.parametrize(("image", "message"), [
        (FRAME.astype(np.float64), "must be uint8 RGB"),
        (FRAME > 0, "must be uint8 RGB"),
        (FRAME[..., 0], "grayscale"),
        (np.zeros((240, 320, 4), np.uint8), r"\(H, W, 3\)"),
        (np.stack([FRAME, FRAME]), "one frame .H, W, 3. expected, got a batch"),
    ])
    def test_bad_images(self, image, message):
        with pytest.raises(ImageError, match=message):
            annotate_frame(image, [SEEN])

    def test_bad_scale(self):
        with pytest.raises(ConfigError, match="annotate scale 0: must be an integer in 1..16"):
            annotate_frame(FRAME, [SEEN], scale=0)
