"""Tests of datasets/crops.py: the crop geometry shared by training and inference."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from datasets.crops import (
    CORNER_GEOMETRY,
    DEFAULT_GEOMETRY,
    TAPERED_GEOMETRY,
    CropGeometry,
    complete_clipped_box,
    crop_region,
    crop_tower,
)
from ledcomm.errors import ConfigError


def _frame(h=240, w=320):
    """A frame whose pixel values encode their own position (R = x, G = y)."""
    yy, xx = np.mgrid[0:h, 0:w]
    return np.stack([xx % 256, yy % 256, np.full_like(xx, 100)], axis=-1).astype(np.uint8)


class TestCropGeometry:
    def test_defaults_and_round_trip(self):
        g = CropGeometry()
        assert (g.width, g.height, g.margin, g.pad_value) == (32, 96, 0.2, 0)
        assert CropGeometry.from_dict(g.to_dict()) == g

    @pytest.mark.parametrize("kwargs, text", [
        ({"width": 2}, "crop width must be an int >= 4"),
        ({"height": 5}, "crop height must be an int >= 8"),
        ({"margin": -0.1}, "crop margin must be in [0, 2]"),
        ({"margin": True}, "crop margin must be in [0, 2], got True"),
        ({"pad_value": 300}, "crop pad_value must be an int in 0..255"),
        ({"tower_aspect": 0.0}, "crop tower_aspect must be None or a number in [0.05, 20]"),
        ({"aspect_taper": -1.0}, "crop aspect_taper must be a number in [0, 10]"),
        ({"aspect_taper": float("nan")}, "crop aspect_taper must be a number in [0, 10]"),
        ({"complete_corners": 1}, "crop complete_corners must be true or false"),
        ({"complete_corners": True, "tower_aspect": None}, "complete_corners needs a tower_aspect"),
    ])
    def test_invalid(self, kwargs, text):
        with pytest.raises(ConfigError, match=text.replace("[", r"\[").replace("]", r"\]")):
            CropGeometry(**kwargs)

    def test_card_from_before_box_completion(self):
        assert CropGeometry.from_dict({"width": 32, "height": 96, "margin": 0.2, "pad_value": 0}).tower_aspect is None

    def test_card_from_before_the_taper(self):
        old = {"width": 32, "height": 96, "margin": 0.2, "pad_value": 0, "tower_aspect": 0.56}
        assert CropGeometry.from_dict(old) == DEFAULT_GEOMETRY
        assert CropGeometry.from_dict(TAPERED_GEOMETRY.to_dict()) == TAPERED_GEOMETRY
        assert CropGeometry.from_dict(CORNER_GEOMETRY.to_dict()) == CORNER_GEOMETRY != DEFAULT_GEOMETRY

    def test_unknown_key(self):
        with pytest.raises(ConfigError, match=r"crop geometry: unknown key\(s\) [a-z_]+; allowed: width, height"):
            CropGeometry.from_dict({"width": 32, "depth": 3})


class TestCropRegion:
    def test_tall_box_keeps_aspect(self):
        # a 10 x 50 box: height rules, grown by 2 * 0.2
        x1, y1, x2, y2 = crop_region((100, 100, 110, 150))
        assert (y2 - y1) == 70 and (x2 - x1) == round(70 / 3)
        assert abs((x1 + x2) / 2 - 105) <= 1 and abs((y1 + y2) / 2 - 125) <= 1

    def test_wide_box_is_heightened_not_squeezed(self):
        x1, y1, x2, y2 = crop_region((0, 0, 60, 30), CropGeometry(margin=0.0))
        assert x2 - x1 == 60 and y2 - y1 == 180

    @pytest.mark.parametrize("box", [(10, 10, 10, 20), (10, 20, 15, 5), (0, 0, float("nan"), 3), (1, 2, 3),
                                     "1234", (True, 2, 3, 4), None])
    def test_degenerate_box(self, box):
        with pytest.raises(ConfigError, match="tower box must be"):
            crop_region(box)

    @settings(max_examples=60, deadline=None)
    @given(st.floats(-50, 400), st.floats(-50, 300), st.floats(0.5, 200), st.floats(0.5, 200),
           st.floats(0, 1))
    def test_region_contains_box_with_output_aspect(self, x, y, w, h, margin):
        g = CropGeometry(margin=margin)
        rx1, ry1, rx2, ry2 = crop_region((x, y, x + w, y + h), g)
        assert rx1 <= x + 1 and ry1 <= y + 1 and rx2 >= x + w - 1 and ry2 >= y + h - 1
        assert abs((rx2 - rx1) / (ry2 - ry1) - g.width / g.height) < 2.0 / (ry2 - ry1) + 1e-9


class TestCropTower:
    def test_shape_dtype(self):
        crop = crop_tower(_frame(), (150, 60, 170, 140))
        assert crop.shape == (96, 32, 3) and crop.dtype == np.uint8

    def test_content_comes_from_the_region(self):
        frame = _frame()
        crop = crop_tower(frame, (150, 60, 170, 140), CropGeometry(width=8, height=24, margin=0.0))
        rx1, ry1, rx2, ry2 = crop_region((150, 60, 170, 140), CropGeometry(width=8, height=24, margin=0.0))
        # red encodes x: the crop spans the region's columns left to right, green its rows top to bottom
        assert abs(int(crop[12, 0, 0]) - rx1) <= 4 and abs(int(crop[12, -1, 0]) - (rx2 - 1)) <= 4
        assert abs(int(crop[0, 4, 1]) - ry1) <= 4 and abs(int(crop[-1, 4, 1]) - (ry2 - 1)) <= 4
        assert np.all(np.diff(crop[12, :, 0].astype(int)) >= 0)

    def test_pads_outside_the_frame(self):
        g = CropGeometry(pad_value=7)
        crop = crop_tower(_frame(), (-20, -40, 0, 20), g)
        assert np.all(crop[:10, :5] == 7)
        assert crop[-1, -1, 2] == 100  # bottom-right reaches into the frame (blue is 100 everywhere)

    def test_small_tower_is_enlarged(self):
        crop = crop_tower(_frame(), (100.2, 100.7, 103.9, 112.1))
        assert crop.shape == (96, 32, 3)

    def test_deterministic(self):
        f = _frame()
        assert np.array_equal(crop_tower(f, (150.5, 60.3, 170, 140)), crop_tower(f, (150.5, 60.3, 170, 140)))

    def test_bad_image(self):
        with pytest.raises(ConfigError, match=r"needs a uint8 \(H, W, 3\) RGB image"):
            crop_tower(np.zeros((10, 10), np.uint8), (1, 1, 5, 5))
        with pytest.raises(ConfigError, match="needs a uint8"):
            crop_tower(np.zeros((10, 10, 3), np.float32), (1, 1, 5, 5))

    def test_default_geometry_is_the_documented_one(self):
        assert DEFAULT_GEOMETRY == CropGeometry(32, 96, 0.2, 0, 0.56, 0.0)

    def test_tower_cut_by_the_frame_keeps_its_rows_in_place(self):
        # a tower 40 wide, 80 tall (aspect 0.5) at the bottom edge of a 240-row frame: only
        # its top 50 rows are in view; its crop must equal the unclipped tower's crop with
        # the out-of-frame part padded
        g = CropGeometry(tower_aspect=0.5, aspect_taper=0.0)
        frame = _frame()
        tall = np.zeros((400, 320, 3), np.uint8)
        tall[:240] = frame
        full = crop_tower(tall, (100, 190, 140, 270), g)  # the whole tower; rows below 240 are black
        cut = crop_tower(frame, (100, 190, 140, 240), g)  # what a label or a detector gives
        assert np.array_equal(cut, full)
        naive = crop_tower(frame, (100, 190, 140, 240), CropGeometry(tower_aspect=None))
        assert not np.array_equal(naive, full)


class TestCompleteClippedBox:
    @pytest.mark.parametrize("box, expected", [
        ((100, 190, 140, 240), (100, 190, 140, 270)),   # bottom edge: grown down to 40 / 0.5
        ((100, 0, 140, 30), (100, -50, 140, 30)),       # top edge: grown up
        ((0, 50, 20, 130), (-20, 50, 20, 130)),         # left edge: grown left to 80 * 0.5
        ((300, 50, 320, 130), (300, 50, 340, 130)),     # right edge: grown right
        ((100, 50, 140, 130), (100, 50, 140, 130)),     # inside the frame: kept
        ((0, 0, 20, 30), (0, 0, 20, 30)),               # a corner (both axes cut): kept
        ((100, 0, 140, 240), (100, 0, 140, 240)),       # top and bottom: kept
        ((100, 150, 140, 240), (100, 150, 140, 240)),   # already as tall as its width implies
    ])
    def test_cases(self, box, expected):
        fixed = CropGeometry(tower_aspect=0.5, aspect_taper=0.0)
        assert complete_clipped_box(box, 320, 240, fixed) == pytest.approx(expected)

    @pytest.mark.parametrize("box, expected", [
        ((0, 0, 20, 30), (0, -10, 20, 30)),              # top-left, 20 x 30: grown up to 20 / 0.5
        ((300, 200, 320, 240), (300, 200, 320, 240)),    # bottom-right 20 x 40: already that tall and wide
        ((0, 200, 40, 240), (0, 200, 40, 280)),          # bottom-left 40 x 40: grown down to 80
        ((280, 0, 320, 100), (280, 0, 330, 100)),        # top-right 40 x 100: grown right to 50
        ((100, 0, 140, 240), (100, 0, 140, 240)),        # top and bottom, no side: still kept
        ((0, 50, 320, 60), (0, 50, 320, 60)),            # left and right, no top or bottom: kept
        ((0, 0, 200, 240), (0, 0, 200, 240)),            # three edges (top, bottom, left): kept
    ])
    def test_corners_grow_to_their_least_full_size(self, box, expected):
        g = CropGeometry(tower_aspect=0.5, aspect_taper=0.0, complete_corners=True)
        assert complete_clipped_box(box, 320, 240, g) == pytest.approx(expected)

    def test_corner_completion_follows_the_taper(self):
        g = replace(TAPERED_GEOMETRY, complete_corners=True)
        x1, y1, x2, y2 = complete_clipped_box((300, 0, 320, 10), 320, 240, g)  # top-right, 20 x 10
        assert (x1, x2, y2) == (300, 320, 10) and 10 - y1 == pytest.approx(g.tower_height(20, 240))
        x1, y1, x2, y2 = complete_clipped_box((0, 150, 30, 240), 320, 240, g)  # bottom-left, 30 x 90
        assert (y1, y2, x2) == (150, 240, 30) and 30 - x1 == pytest.approx(g.tower_width(90, 240))

    def test_corner_completion_leaves_one_edge_cuts_alone(self):
        g = CropGeometry(tower_aspect=0.5, aspect_taper=0.0, complete_corners=True)
        for box in ((100, 190, 140, 240), (0, 50, 20, 130), (100, 50, 140, 130)):
            assert complete_clipped_box(box, 320, 240, g) == complete_clipped_box(
                box, 320, 240, CropGeometry(tower_aspect=0.5))

    def test_a_completed_corner_moves_the_rows_toward_their_places(self):
        # a tower 40 x 80 (aspect 0.5, rows 10 px) whose bottom-left corner lies outside the frame:
        # only 30 x 50 of it is visible. Where each visible row's centre lands in the crop (0..1
        # of its height) should move toward where it lands in the whole tower's crop.
        g = CropGeometry(tower_aspect=0.5, aspect_taper=0.0, complete_corners=True)
        centres = 190 + 10 * (np.arange(5) + 0.5)

        def placed(box, geometry):
            _x1, y1, _x2, y2 = crop_region(complete_clipped_box(box, 320, 240, geometry), geometry)
            return (centres - y1) / (y2 - y1)

        whole = placed((-10, 190, 30, 270), g)
        plain = placed((0, 190, 30, 240), CropGeometry(tower_aspect=0.5))
        completed = placed((0, 190, 30, 240), g)
        assert np.abs(completed - whole).max() < 0.75 * np.abs(plain - whole).max()

    def test_without_an_aspect_every_box_is_kept(self):
        box = (100, 190, 140, 240)
        assert complete_clipped_box(box, 320, 240, CropGeometry(tower_aspect=None)) == box

    @pytest.mark.parametrize("box, size, text", [
        ((10, 20, 5, 40), (320, 240), "tower box must be finite with x1 < x2"),
        ((0, float("nan"), 10, 40), (320, 240), "tower box must be finite"),
        ((0, 20), (320, 240), "tower box must be 4 numbers"),
        ((0, 20, 10, 40), (0, 240), "frame size must be two positive integers"),
        ((0, 20, 10, 40), (320.0, 240), "frame size must be two positive integers"),
    ])
    def test_a_bad_box_or_frame_size_is_refused(self, box, size, text):
        with pytest.raises(ConfigError, match=text):
            complete_clipped_box(box, *size, CORNER_GEOMETRY)

    def test_near_towers_are_completed_relatively_taller(self):
        g = TAPERED_GEOMETRY
        far = complete_clipped_box((100, 230, 110, 240), 320, 240, g)   # 10 px wide
        near = complete_clipped_box((100, 140, 200, 240), 320, 240, g)  # 100 px wide
        far_aspect, near_aspect = 10 / (far[3] - far[1]), 100 / (near[3] - near[1])
        assert 0.58 < far_aspect < 0.6 and near_aspect < 0.5
        assert near[3] == pytest.approx(140 + 100 * (1 / 0.6 + 0.87 * 100 / 240))  # grown down, past the frame

    @pytest.mark.parametrize("taper", [0.0, 0.87, 3.0])
    def test_tower_width_inverts_tower_height(self, taper):
        g = CropGeometry(tower_aspect=0.6, aspect_taper=taper)
        for w in (3.0, 40.0, 150.0):
            assert g.tower_width(g.tower_height(w, 240), 240) == pytest.approx(w)
        side = complete_clipped_box((0, 50, 20, 50 + g.tower_height(60, 240)), 320, 240, g)  # cut at the left
        assert side[2] - side[0] == pytest.approx(60)


def test_a_box_far_larger_than_the_frame_is_refused_before_its_region_is_allocated():
    """(0, 0, 30000, 30000) on a 320x240 frame took 14.8 GiB; a tower the edge cuts stays well inside the limit."""
    frame = np.zeros((240, 320, 3), np.uint8)
    with pytest.raises(ConfigError, match=r"makes a 42000x126000 crop region, more than 4 times the 320x240 frame"):
        crop_tower(frame, (0, 0, 30000, 30000))
    assert crop_tower(frame, (300, 0, 320, 240)).shape == (DEFAULT_GEOMETRY.height, DEFAULT_GEOMETRY.width, 3)
