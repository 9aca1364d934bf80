"""Tests of detectors/perception.py: camera geometry, the temporal filter, the pipeline on real renders."""

import math

import numpy as np
import pytest

from detectors.perception import CUT_TOWER_ASPECT, CameraModel, Perception, TemporalFilter, whole_tower_box
from detectors.types import ImageError, Observation
from ledcomm.errors import ConfigError, WeightsError


class TestCameraModel:
    def test_bearing_sign_and_edge(self):
        cam = CameraModel(width=320, height=240, hfov_deg=60.0)
        assert cam.bearing(160.0) == 0.0
        assert cam.bearing(0.0) == pytest.approx(math.radians(30.0))
        assert cam.bearing(320.0) == pytest.approx(-math.radians(30.0))

    def test_distance_from_height(self):
        cam = CameraModel(width=320, height=240, hfov_deg=60.0)
        px = cam.fx * 0.08 / 2.0  # an 8 cm tower 2 m ahead
        assert cam.distance_from_height((150, 100, 170, 100 + px), 0.08) == pytest.approx(2.0, rel=1e-3)

    def test_distance_on_floor(self):
        cam = CameraModel(width=320, height=240, hfov_deg=60.0, mount_height_m=0.15)
        v = 120 + cam.fx * 0.15 / 1.5  # a floor point 1.5 m ahead
        assert cam.distance_on_floor((150, 100, 170, v)) == pytest.approx(1.5, rel=1e-3)
        assert math.isnan(cam.distance_on_floor((150, 10, 170, 100)))  # above the horizon

    def test_centred_adds_the_cameras_place_ahead_of_the_robot(self):
        assert CameraModel().centred(1.0, 0.3) == pytest.approx((1.0, 0.3))
        cam = CameraModel(forward_m=0.1)
        assert cam.centred(1.0, 0.0) == pytest.approx((1.1, 0.0))
        assert cam.centred(1.0, math.pi / 2) == pytest.approx((math.hypot(0.1, 1.0), math.atan2(1.0, 0.1)))

    def test_invalid(self):
        with pytest.raises(ConfigError, match="hfov_deg"):
            CameraModel(hfov_deg=180.0)
        with pytest.raises(ConfigError, match="forward_m"):
            CameraModel(forward_m=-0.01)


class TestWholeTowerBox:
    cam = CameraModel(width=320, height=240)

    def test_uncut_and_side_cut_boxes_keep_their_height(self):
        assert whole_tower_box((100, 50, 130, 110), self.cam) == (100, 50, 130, 110)
        _, y1, _, y2 = whole_tower_box((0, 50, 20, 110), self.cam)  # cut at the side: its height is whole
        assert (y1, y2) == (50, 110)

    def test_a_box_cut_at_the_bottom_is_completed_from_its_width(self):
        x1, y1, x2, y2 = whole_tower_box((100, 180, 150, 240), self.cam)
        assert (x1, y1, x2) == (100, 180, 150) and y2 - y1 == pytest.approx(50 / CUT_TOWER_ASPECT)

    def test_a_corner_cut_box_is_at_least_as_tall_as_its_width_says(self):
        x1, y1, x2, y2 = whole_tower_box((0, 0, 40, 50), self.cam)
        assert y2 == 50 and y2 - y1 == pytest.approx(40 / CUT_TOWER_ASPECT)
        assert whole_tower_box((0, 0, 10, 200), self.cam) == (0, 0, 10, 200)  # already taller


def _probs(symbols, p=0.9):
    out = np.full((8, 7), (1 - p) / 6)
    out[np.arange(8), symbols] = p
    return out


class TestTemporalFilter:
    def test_vote_fixes_one_bad_frame(self):
        filt = TemporalFilter(k=3)
        good = [0, 1, 2, 3, 4, 5, 0, 1]
        bad = [0, 1, 2, 3, 4, 5, 0, 2]
        box = (10.0, 10.0, 20.0, 40.0)
        for _ in range(2):
            filt.update([box], [_probs(good)])
        ids, voted = filt.update([(11.0, 10.0, 21.0, 40.0)], [_probs(bad, 0.6)])
        assert voted[0].argmax(-1).tolist() == good and ids == [0]

    def test_separate_tracks_and_expiry(self):
        filt = TemporalFilter(k=3, max_missed=1)
        a, b = (0.0, 0.0, 10.0, 30.0), (100.0, 0.0, 110.0, 30.0)
        ids, _ = filt.update([a, b], [_probs([0] * 8), _probs([1] * 8)])
        assert ids == [0, 1]
        filt.update([], [])
        filt.update([], [])
        ids, _ = filt.update([a], [_probs([0] * 8)])
        assert ids == [2]  # the old track expired

    def test_k1_passes_through(self):
        p = _probs([3] * 8, 0.5)
        _, voted = TemporalFilter(k=1).update([(0.0, 0.0, 5.0, 5.0)], [p])
        np.testing.assert_allclose(voted[0], p, rtol=1e-5)

    def test_invalid(self):
        with pytest.raises(ConfigError, match="k 0"):
            TemporalFilter(k=0)


class TestPerception:
    def test_observations_on_real_frames(self, dataset, tiny_detector, tiny_decoder):
        from datasets.io import read_png

        frames = [read_png(p) for p in sorted((dataset / "images" / "train").glob("*.png"))[:3]]
        perception = Perception(detector=tiny_detector[1], decoder=tiny_decoder.weights, conf=0.01, temporal_k=3)
        out = perception.perceive(frames)
        assert len(out) == 3
        assert all(isinstance(o, Observation) for obs in out for o in obs)
        for obs in out:
            for o in obs:
                assert o.distance_m > 0 and -math.pi <= o.bearing_rad <= math.pi
                if o.kind == "robot" and o.frame is not None:
                    assert (o.message is None) == (o.decode_error is not None)
                    assert len(o.row_confidence) == 8

    def test_cuts_towers_the_way_its_decoder_was_trained(self, dataset, tiny_detector, tiny_decoder, tmp_path):
        from datasets.crops import TAPERED_GEOMETRY
        from datasets.manifest import crop_geometry
        from detectors.cnn import build_network
        from detectors.decoder_config import DecoderConfig
        from detectors.network_decoder import save_network

        old = save_network(build_network(DecoderConfig(crop_geometry=TAPERED_GEOMETRY)), tmp_path / "old")
        assert Perception(detector=tiny_detector[1], decoder=old).geometry == TAPERED_GEOMETRY
        trained = Perception(detector=tiny_detector[1], decoder=tiny_decoder.weights).geometry
        assert trained == crop_geometry(dataset) != TAPERED_GEOMETRY

    def test_bad_frames(self, tiny_detector, tiny_decoder):
        perception = Perception(detector=tiny_detector[1], decoder=tiny_decoder.weights)
        with pytest.raises(ImageError, match="grayscale"):
            perception.perceive(np.zeros((240, 320), np.uint8))
        with pytest.raises(ImageError, match="uint8"):
            perception.perceive(np.zeros((240, 320, 3), np.float32))
        with pytest.raises(ConfigError, match="stream_ids"):
            perception.perceive([np.zeros((240, 320, 3), np.uint8)], stream_ids=[0, 1])
        with pytest.raises(ConfigError, match="min_row_confidence 1.5"):
            Perception(detector=tiny_detector[1], decoder=tiny_decoder.weights, min_row_confidence=1.5)
        with pytest.raises(ConfigError, match="decoder 'foo': expected cnn, classical, or a weights file"):
            Perception(detector=tiny_detector[1], decoder="foo")
        with pytest.raises(WeightsError, match="give its weights file as the decoder"):
            Perception(detector=tiny_detector[1], decoder="vgg16")
