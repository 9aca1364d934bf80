"""Tests of detectors/perception.py: camera geometry, the temporal filter, the pipeline on real renders."""

import math

import numpy as np
import pytest

from detectors.detector import Detector
from detectors.perception import CUT_TOWER_ASPECT, CameraModel, Perception, TemporalFilter, whole_tower_box
from detectors.types import Detection, ImageError, Observation
from ledcomm.errors import ConfigError, StateError, WeightsError
from sim_render.classes import LED_TOWER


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

    def test_a_reset_filter_numbers_its_tracks_as_a_new_one(self):
        filt, box = TemporalFilter(k=3), (0.0, 0.0, 10.0, 30.0)
        filt.update([box], [_probs([0] * 8)])
        filt.reset()
        assert filt.update([box], [_probs([1] * 8)])[0] == TemporalFilter(k=3).update([box], [_probs([1] * 8)])[0]

    def test_k1_passes_through(self):
        p = _probs([3] * 8, 0.5)
        _, voted = TemporalFilter(k=1).update([(0.0, 0.0, 5.0, 5.0)], [p])
        np.testing.assert_allclose(voted[0], p, rtol=1e-5)

    def test_invalid(self):
        with pytest.raises(ConfigError, match="k 0"):
            TemporalFilter(k=0)
        with pytest.raises(ConfigError, match="k 2.5: must be an integer >= 1"):
            TemporalFilter(k=2.5)
        with pytest.raises(ConfigError, match="max_missed 1.5: must be an integer >= 0"):
            TemporalFilter(max_missed=1.5)
        with pytest.raises(ConfigError, match="min_iou '0.3': must be in"):
            TemporalFilter(min_iou="0.3")

    @pytest.mark.parametrize(("boxes", "probs", "message"), [
        ([(0, 0, 10, 10)], [], "1 boxes for 0 probability tables"),
        ([(0, 0, 10)], [np.full((8, 7), 1 / 7)], r"box 0 must be 4 finite numbers .*got \(0, 0, 10\)"),
        ([(0, 0, 10, math.nan)], [np.full((8, 7), 1 / 7)], "box 0 must be 4 finite numbers"),
        ([(0, 0, 10, 10)], [np.zeros((3, 3))], r"probabilities 0 must be \(8, 7\) in \[0, 1\], got shape \(3, 3\)"),
        ([(0, 0, 10, 10)], [np.full((8, 7), math.nan)], r"got shape \(8, 7\) with values outside"),
        ([(0, 0, 10, 10)], [np.full((8, 7), -0.1)], "with values outside"),
    ])
    def test_bad_towers_are_named_and_leave_the_tracks(self, boxes, probs, message):
        filt = TemporalFilter(k=3)
        good = _probs([3] * 8, 0.9)
        filt.update([(0.0, 0.0, 5.0, 5.0)], [good])
        with pytest.raises(StateError, match=message):
            filt.update(boxes, probs)
        ids, voted = filt.update([(0.0, 0.0, 5.0, 5.0)], [good])
        assert ids == [0] and np.argmax(voted[0], axis=1).tolist() == [3] * 8  # the same track goes on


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

    def test_shipped_perception_finds_and_reads_the_labelled_towers(self, dataset):
        """Every fully visible tower >= 24 px of the renders is found where its label puts it (the label's bearing
        is the camera's x angle, positive right; an observation's is positive left), and most read exactly."""
        import json

        from datasets.io import read_png

        with open(dataset / "crops" / "train.jsonl") as f:
            labels = [json.loads(line) for line in f]
        big = [r for r in labels if r["height_px"] >= 24 and min(r["row_visibility"]) == 1.0 and not r["reflected"]]
        images = sorted({r["image"] for r in big})
        assert len(big) >= 10
        out = Perception().perceive([read_png(dataset / "images" / "train" / name) for name in images])
        exact = 0
        for r in big:
            robots = [o for o in out[images.index(r["image"])] if o.kind == "robot"]
            near = min(robots, key=lambda o: abs(o.bearing_rad + r["conditions"]["bearing_rad"]))
            assert abs(near.bearing_rad + r["conditions"]["bearing_rad"]) < 0.08, (r["crop"], near)
            assert 0.5 < near.distance_m / r["conditions"]["distance_m"] < 2.0  # robot presets differ in size
            exact += near.frame is not None and list(near.frame.symbols) == r["frame"]
        assert exact >= 0.7 * len(big)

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
        with pytest.raises(ConfigError, match=r"stream_ids \[0\] given twice in one batch"):  # votes would mix
            perception.perceive([np.zeros((240, 320, 3), np.uint8)] * 2, stream_ids=[0, 0])
        for ids in (0, [[1]], ["a"]):
            with pytest.raises(ConfigError, match="stream_ids must be a list of integers, one camera id per frame"):
                perception.perceive([np.zeros((240, 320, 3), np.uint8)], stream_ids=ids)
        with pytest.raises(ConfigError, match="detector conf '0.5': must be a number in"):
            perception.detector.detect(np.zeros((240, 320, 3), np.uint8), conf="0.5")
        with pytest.raises(ImageError, match="frames: got None"):
            perception.detector.detect(None)
        with pytest.raises(ConfigError, match="min_row_confidence 1.5"):
            Perception(detector=tiny_detector[1], decoder=tiny_decoder.weights, min_row_confidence=1.5)
        with pytest.raises(ConfigError, match="decoder 'foo': expected cnn, classical, or a weights file"):
            Perception(detector=tiny_detector[1], decoder="foo")
        with pytest.raises(WeightsError, match="give its weights file as the decoder"):
            Perception(detector=tiny_detector[1], decoder="vgg16")


class _Blind(Detector):
    """Sees nothing: the tests hand their detections in."""

    def _detect(self, frames, conf):
        return [(np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64)) for _ in frames]


TOWER = Detection(LED_TOWER, (240.0, 50.0, 260.0, 90.0), 0.9)


class TestPerceptionInputs:
    @pytest.fixture(scope="class")
    @classmethod
    def decoder(cls):
        from detectors.classical import ClassicalDecoder

        return ClassicalDecoder()

    def test_a_frame_of_another_size_than_the_camera_models_is_named(self, decoder):
        perception = Perception(detector=_Blind(), decoder=decoder)
        small, big = np.zeros((240, 320, 3), np.uint8), np.zeros((480, 640, 3), np.uint8)
        with pytest.raises(ConfigError, match=r"frame 1 is 640x480 but the camera model is 320x240: .*pass "
                                              r"Perception\(camera=CameraModel\(width=640, height=480, ...\)\)"):
            perception.perceive([small, big])
        seen = perception.perceive(small, detections=[[TOWER]])[0][0]
        # the same view at twice the resolution reads the same once the camera model says so
        twice = Perception(detector=_Blind(), decoder=decoder, camera=CameraModel(width=640, height=480))
        again = twice.perceive(big, detections=[[Detection(LED_TOWER, (480.0, 100.0, 520.0, 180.0), 0.9)]])[0][0]
        assert again.distance_m == pytest.approx(seen.distance_m) and again.bearing_rad == pytest.approx(
            seen.bearing_rad)

    @pytest.mark.parametrize(("detections", "message"), [
        ([TOWER], r"detections\[0\] must be a list of Detection .one list per frame, as detect\(\) gives., got "
                  "Detection"),
        ([(np.array([[240, 50, 260, 90.0]]), np.array([0.9]), np.array([LED_TOWER]))],
         r"detections\[0\] must be a list of Detection .*detections\[0\]\[0\] is a ndarray"),
        ([[(LED_TOWER, (240, 50, 260, 90), 0.9)]], r"detections\[0\]\[0\] is a tuple"),
        ([[TOWER, Detection(LED_TOWER, (1000.0, 500.0, 1020.0, 540.0), 0.9)]],
         r"detections\[0\]\[1\] box \(1000.0, 500.0, 1020.0, 540.0\) lies wholly outside the 320x240 frame 0"),
        ([[TOWER], [TOWER]], "detections has 2 entries for 1 frames"),
        ([[Detection(LED_TOWER, (100.0, -1e5, 110.0, 100.0), 0.9)]],  # its crop would take about 20 GB
         r"detections\[0\]\[0\] box \(100.0, -100000.0, 110.0, 100.0\) reaches more than the frame's own size "
         r"beyond the 320x240 frame 0"),
        ([[Detection(LED_TOWER, (-1e6, -1e6, 1e6, 1e6), 0.9)]], r"reaches more than the frame's own size"),
    ])
    def test_malformed_detections_are_named(self, decoder, detections, message):
        with pytest.raises(ConfigError, match=message):
            Perception(detector=_Blind(), decoder=decoder).perceive(np.zeros((240, 320, 3), np.uint8),
                                                                   detections=detections)

    @pytest.mark.parametrize(("kwargs", "message"), [
        ({"temporal_k": 0}, "temporal_k 0: must be an integer >= 1 .1: no temporal filter."),
        ({"temporal_k": -2}, "temporal_k -2: must be an integer >= 1"),
        ({"temporal_k": 2.5}, "temporal_k 2.5: must be an integer >= 1"),
        ({"temporal_k": None}, "temporal_k None: must be an integer >= 1"),
        ({"min_tower_px": -1}, "min_tower_px -1: must be a finite number >= 0"),
        ({"min_tower_px": float("nan")}, "min_tower_px nan: must be a finite number >= 0"),
        ({"tower_height_m": float("inf")}, "tower_height_m inf must be a finite number > 0"),
        ({"tower_height_m": "0.08"}, "tower_height_m '0.08' must be a finite number > 0"),
        ({"conf": "0.5"}, r"perception conf '0.5' out of \[0, 1\]"),
        ({"conf": float("nan")}, r"perception conf nan out of \[0, 1\]"),
        ({"camera": {"width": 640}}, "perception camera must be a CameraModel, got dict"),
        ({"detector": 42}, "perception detector must be a Detector, a weights path or None, got int"),
        ({"decoder": 42}, "perception decoder must be an LedDecoder, a decoder name, a weights path or None, got int"),
    ])
    def test_bad_arguments_are_named_when_built(self, decoder, kwargs, message):
        with pytest.raises(ConfigError, match=message):
            Perception(**{"detector": _Blind(), "decoder": decoder, **kwargs})

    def test_good_arguments(self, decoder):
        perception = Perception(detector=_Blind(), decoder=decoder, temporal_k=np.int64(3), min_tower_px=0)
        assert perception.perceive(np.zeros((240, 320, 3), np.uint8), detections=[[TOWER]])[0][0].track_id == 0


@pytest.mark.parametrize("field, value", [("width", float("nan")), ("height", 0.5), ("width", "320"),
                                          ("hfov_deg", "60"), ("pitch_deg", float("nan")), ("mount_height_m", None)])
def test_a_camera_model_of_odd_numbers_is_refused(field, value):
    from detectors.perception import CameraModel

    with pytest.raises(ConfigError, match=f"camera {'resolution' if field in ('width', 'height') else field}"):
        CameraModel(**{field: value})
