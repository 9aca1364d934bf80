"""detectors/mirror_filter.py: a second look at robot and tower boxes (labels, crops, training, weights)."""

import json

import numpy as np
import pytest

from detectors.mirror_filter import (
    FilteredDetector,
    MirrorFilter,
    MirrorFilterConfig,
    OnnxMirrorFilter,
    box_crops,
    build_net,
    export_mirror_onnx,
    judged,
    load_mirror_filter,
    mirror_labels,
    train_mirror_filter,
    training_boxes,
)
from detectors.safetensors_io import state_bytes
from detectors.scoring import ImageTruth
from ledcomm.errors import ConfigError, WeightsError
from sim_render.classes import GRAIN, LED_TOWER, RAT, ROBOT


@pytest.fixture(scope="module")
def trained(hard_dataset, tmp_path_factory):
    """A filter trained for 40 epochs (a second) on the hard fixture's boxes, saved; (filter, losses, path)."""
    from detectors.shipped import load_default_detector

    config = MirrorFilterConfig()
    x, y = training_boxes(load_default_detector(mirror_filter=None), [hard_dataset], config)
    mirror, losses = train_mirror_filter(x, y, config, epochs=40, seed=1)
    path = mirror.save(tmp_path_factory.mktemp("mirror") / "mirror.safetensors")
    return mirror, losses, path


class TestConfig:
    @pytest.mark.parametrize("field, value", [("size", 30), ("size", 0), ("margin", -0.1), ("tau", 1.5),
                                              ("min_score", float("nan")), ("width", 0), ("tau", True),
                                              ("width", True), ("margin", "x"), ("size", 32.0)])
    def test_bad_values_are_named(self, field, value):
        with pytest.raises(ConfigError, match=field):
            MirrorFilterConfig(**{field: value})


class TestLabels:
    def truth(self):
        return ImageTruth(boxes=np.array([[10, 10, 50, 60]], float), classes=np.array([ROBOT]),
                          reflected_robots=np.array([[200, 20, 240, 70], [12, 12, 50, 60]], float),
                          reflected_towers=np.array([[210, 20, 230, 40]], float))

    def test_real_mirror_and_neither(self):
        boxes = np.array([[11, 11, 50, 60], [201, 21, 240, 70], [100, 100, 120, 120], [210, 21, 230, 40],
                          [11, 11, 50, 60]], float)
        classes = np.array([ROBOT, ROBOT, ROBOT, LED_TOWER, LED_TOWER])
        # a real robot; a mirror image; nothing; a mirrored tower; a tower box on a real robot (no real tower): neither
        assert mirror_labels(boxes, classes, self.truth()).tolist() == [0, 1, -1, 1, -1]

    def test_a_mirror_image_over_a_real_robot_is_real(self):
        # the second reflected robot lies on the real one: a box there is the real robot
        assert mirror_labels(np.array([[12, 12, 50, 60]], float), np.array([ROBOT]), self.truth()).tolist() == [0]

    def test_no_boxes(self):
        assert mirror_labels(np.zeros((0, 4)), np.zeros(0, int), self.truth()).shape == (0,)

    def test_only_robots_and_towers_above_the_floor_score_are_judged(self):
        look = judged(np.array([ROBOT, LED_TOWER, RAT, GRAIN, ROBOT]), np.array([0.9, 0.06, 0.9, 0.9, 0.01]),
                      MirrorFilterConfig(min_score=0.05))
        assert look.tolist() == [True, True, False, False, False]


def test_crops_hold_the_box_with_its_margin_and_the_class_plane():
    frame = np.zeros((240, 320, 3), np.uint8)
    frame[100:140, 100:120] = (255, 0, 0)
    crops = box_crops(frame, np.array([[100, 100, 120, 140], [300, 0, 330, 30]], float),
                      np.array([ROBOT, LED_TOWER]), MirrorFilterConfig(size=16, margin=0.25))
    assert crops.shape == (2, 4, 16, 16) and crops.dtype == np.float32
    assert crops[0, 0, 8, 8] == pytest.approx(1.0) and crops[0, 0, 0, 0] == 0.0  # red inside, the margin outside
    assert crops[0, 3].max() == 0.0 and crops[1, 3].min() == 1.0  # the class plane
    assert np.isfinite(crops).all()  # a box past the frame's edge is cut at the edge


class TestTraining:
    def test_it_learns_and_finds_mirror_images(self, trained, hard_dataset):
        mirror, losses, _ = trained
        assert losses[-1] < 0.8 * losses[0]
        from detectors.shipped import load_default_detector

        x, y = training_boxes(load_default_detector(mirror_filter=None), [hard_dataset], mirror.config)
        p = mirror.crop_probability(x)
        assert p[y == 1].mean() > p[y == 0].mean() + 0.2  # mirror images look like mirror images to it

    def test_both_kinds_of_box_are_needed(self):
        x = np.zeros((4, 4, 32, 32), np.float32)
        with pytest.raises(ConfigError, match="0 mirror images"):
            train_mirror_filter(x, np.zeros(4, int))
        with pytest.raises(ConfigError, match="epochs"):
            train_mirror_filter(x, np.array([0, 1, 0, 1]), epochs=0)

    def test_the_same_seed_trains_the_same_filter(self):
        rng = np.random.default_rng(0)
        x, y = rng.random((64, 4, 32, 32), dtype=np.float32), np.tile([0, 1], 32)
        a, la = train_mirror_filter(x, y, epochs=2, seed=5)
        b, lb = train_mirror_filter(x, y, epochs=2, seed=5)
        assert la == lb and all(np.array_equal(v, b.net.state_dict()[k]) for k, v in a.net.state_dict().items())


class TestWeights:
    def test_round_trip(self, trained, hard_dataset):
        from datasets.io import read_png

        mirror, _, path = trained
        again = load_mirror_filter(path)
        frame = read_png(next((hard_dataset / "images" / "train").glob("*.png")))
        boxes, classes = np.array([[10, 10, 60, 90], [100, 50, 130, 120]], float), np.array([ROBOT, LED_TOWER])
        np.testing.assert_array_equal(again.probability(frame, boxes, classes),
                                      mirror.probability(frame, boxes, classes))
        assert again.config == mirror.config and json.loads(path.with_suffix(".json").read_text())["tau"] == 0.5

    def test_bad_files_are_named(self, trained, tmp_path):
        _, _, path = trained
        with pytest.raises(WeightsError, match="not found"):
            load_mirror_filter(tmp_path / "none.safetensors")
        cut = tmp_path / "cut.safetensors"
        cut.write_bytes(path.read_bytes()[:200])
        cut.with_suffix(".json").write_text(path.with_suffix(".json").read_text())
        with pytest.raises(WeightsError, match="truncated"):
            load_mirror_filter(cut)
        alone = tmp_path / "alone.safetensors"  # weights written before the config went inside them
        alone.write_bytes(state_bytes(load_mirror_filter(path).net.state_dict()))
        with pytest.raises(WeightsError, match="config .* not found"):
            load_mirror_filter(alone)
        alone.with_suffix(".json").write_text(json.dumps({"format": "ledcomm-led-decoder"}))
        with pytest.raises(WeightsError, match="not a mirror filter config"):
            load_mirror_filter(alone)
        doc = json.loads(path.with_suffix(".json").read_text())
        alone.with_suffix(".json").write_text(json.dumps({**doc, "width": 8}))
        with pytest.raises(WeightsError, match="has shape"):
            load_mirror_filter(alone)
        alone.with_suffix(".json").write_text(json.dumps({**doc, "tau": 3}))
        with pytest.raises(WeightsError, match="tau"):
            load_mirror_filter(alone)
        alone.with_suffix(".json").write_text(json.dumps({**doc, "tua": 0.4}))  # a typo must not pass as the default
        with pytest.raises(WeightsError, match=r"alone.json: unknown key\(s\) tua; allowed: format, format_version, "):
            load_mirror_filter(alone)


    def test_weights_carry_their_config(self, trained, tmp_path):
        """A run killed between writing the weights and their JSON leaves weights that load with their own config."""
        mirror, _, path = trained
        alone = tmp_path / "alone.safetensors"
        alone.write_bytes(path.read_bytes())
        assert load_mirror_filter(alone).config == mirror.config
        doc = json.loads(path.with_suffix(".json").read_text())
        alone.with_suffix(".json").write_text(json.dumps({**doc, "width": 8, "tau": 0.9}))  # an older run's
        assert load_mirror_filter(alone).config == mirror.config
        cut = tmp_path / "cut.safetensors"
        cut.write_bytes(path.read_bytes()[:-40])
        with pytest.raises(WeightsError, match="truncated"):
            load_mirror_filter(cut)


class TestOnnx:
    def test_export_gives_the_probabilities_of_torch(self, trained, hard_dataset, tmp_path):
        from datasets.io import read_png

        mirror, _, path = trained
        onnx_path = export_mirror_onnx(path, tmp_path / "m.onnx")
        assert onnx_path.with_suffix(".json").read_text() == path.with_suffix(".json").read_text()
        again = load_mirror_filter(onnx_path)
        assert isinstance(again, OnnxMirrorFilter) and again.config == mirror.config
        frame = read_png(next((hard_dataset / "images" / "train").glob("*.png")))
        boxes = np.array([[10, 10, 60, 90], [100, 50, 130, 120], [0, 0, 319, 239]], float)
        classes = np.array([ROBOT, LED_TOWER, ROBOT])
        np.testing.assert_allclose(again.probability(frame, boxes, classes),
                                   mirror.probability(frame, boxes, classes), atol=1e-5)
        assert again.probability(frame, np.zeros((0, 4)), np.zeros(0, int)).shape == (0,)
        with pytest.raises(WeightsError, match="saved by export_mirror_onnx"):
            again.save(tmp_path / "x.safetensors")

    def test_an_export_carries_the_config_inside_the_weights_not_the_json_beside_them(self, trained, tmp_path):
        """The JSON beside the weights was copied: missing, a raw FileNotFoundError after the export; edited,
        an ONNX filter with another tau than its weights."""
        import shutil

        mirror, _, path = trained
        alone = shutil.copyfile(path, tmp_path / "alone.safetensors")  # no JSON beside it
        assert load_mirror_filter(export_mirror_onnx(alone, tmp_path / "a.onnx")).config == mirror.config
        edited = shutil.copyfile(path, tmp_path / "edited.safetensors")
        doc = json.loads(path.with_suffix(".json").read_text())
        (tmp_path / "edited.json").write_text(json.dumps({**doc, "tau": 0.95}))
        assert load_mirror_filter(export_mirror_onnx(edited, tmp_path / "e.onnx")).config.tau == mirror.config.tau

    @pytest.mark.parametrize("name", ["w.json", "w.onnx", "w"])
    def test_weights_are_saved_as_safetensors_only(self, trained, tmp_path, name):
        from ledcomm.errors import OutputError

        with pytest.raises(OutputError, match="must end in .safetensors"):
            trained[0].save(tmp_path / name)
        assert not any(tmp_path.iterdir())

    def test_an_export_of_another_crop_size_is_named(self, trained, tmp_path):
        _, _, path = trained
        good = export_mirror_onnx(path, tmp_path / "good.onnx")
        doc = json.loads(good.with_suffix(".json").read_text())
        good.with_suffix(".json").write_text(json.dumps({**doc, "size": 2 * doc["size"]}))
        with pytest.raises(WeightsError, match=r"its input is \(N, 4, 32, 32\), its config asks for \(N, 4, 64, 64\)"):
            load_mirror_filter(good)

    def test_a_truncated_export_is_named(self, trained, tmp_path):
        _, _, path = trained
        good = export_mirror_onnx(path, tmp_path / "good.onnx")
        bad = tmp_path / "bad.onnx"
        bad.write_bytes(good.read_bytes()[:300])
        bad.with_suffix(".json").write_text(good.with_suffix(".json").read_text())
        with pytest.raises(WeightsError, match="ONNX mirror filter"):
            load_mirror_filter(bad)


class _Fixed(MirrorFilter):
    """A filter whose mirror probabilities are given (repeated over the crops of a batch)."""

    def __init__(self, probs, tau=0.5):
        super().__init__(build_net(MirrorFilterConfig(tau=tau)), MirrorFilterConfig(tau=tau))
        self.probs = np.asarray(probs, float)

    def crop_probability(self, crops):
        return np.resize(self.probs, len(crops))


class _Boxes:
    imgsz = 320

    def _detect(self, frames, conf):
        boxes = np.array([[0, 0, 10, 10], [20, 20, 30, 30], [40, 40, 50, 50], [60, 60, 70, 70]], float)
        return [(boxes, np.array([0.9, 0.8, 0.9, 0.02]), np.array([ROBOT, RAT, LED_TOWER, ROBOT]))
                for _ in frames]


def test_a_filtered_detector_drops_what_the_filter_rejects():
    frame = np.zeros((48, 64, 3), np.uint8)
    # judged: the robot (0.9) and the tower (0.9); the rat and the low-scoring robot are not
    # the crops of both frames are judged in one batch: frame 0's robot and tower, then frame 1's
    kept = FilteredDetector(_Boxes(), _Fixed([0.2, 0.7, 0.9, 0.1])).detect_arrays([frame, frame], conf=0.0)
    assert len(kept) == 2
    boxes, scores, classes = kept[0]
    assert classes.tolist() == [ROBOT, RAT, ROBOT] and scores.tolist() == [0.9, 0.8, 0.02]
    assert kept[1][2].tolist() == [RAT, LED_TOWER, ROBOT]
    assert boxes.tolist() == [[0, 0, 10, 10], [20, 20, 30, 30], [60, 60, 70, 70]]
    assert FilteredDetector(_Boxes(), _Fixed([0.2, 0.7], tau=0.8)).detect_arrays(frame)[0][2].tolist() == [
        ROBOT, RAT, LED_TOWER, ROBOT]


def test_evaluate_scores_the_detector_through_the_filter(trained, hard_dataset):
    from detectors.evaluate import evaluate

    _, _, path = trained
    plain = evaluate(hard_dataset, progress=False, mirror_filter=None)
    filtered = evaluate(hard_dataset, progress=False, mirror_filter=path)
    assert plain["detector"]["mirror_filter"] is None and filtered["detector"]["mirror_filter"] == {
        "weights": str(path), "tau": 0.5}
    assert filtered["detector"]["reflection_fp"]["fooled"] <= plain["detector"]["reflection_fp"]["fooled"]
    shipped = evaluate(hard_dataset, progress=False)  # the shipped filter by default
    assert shipped["detector"]["mirror_filter"]["weights"].endswith("mirror.onnx")
    assert shipped["detector"]["reflection_fp"]["fooled"] < plain["detector"]["reflection_fp"]["fooled"]
    assert filtered["row_accuracy"] == plain["row_accuracy"]  # the decoder's crops come from the labels
    with pytest.raises(WeightsError):
        evaluate(hard_dataset, progress=False, mirror_filter=path.with_name("none.safetensors"))


class TestProbabilityInputs:
    """`probability` checks the frame as `prepare_frames` does, and every box."""

    frame = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    boxes = np.array([[100, 50, 140, 120.0]])

    @pytest.fixture(scope="class")
    @classmethod
    def shipped(cls):
        from detectors.shipped import MIRROR_ONNX

        return load_mirror_filter(MIRROR_ONNX)

    def test_good_inputs(self, shipped):
        p = shipped.probability(self.frame, self.boxes, np.array([ROBOT]))
        assert p.shape == (1,) and 0.0 <= p[0] <= 1.0
        assert shipped.probability(self.frame, [(100, 50, 140, 120)], [ROBOT]).tolist() == p.tolist()
        assert shipped.probability(self.frame, np.zeros((0, 4)), np.zeros(0, int)).shape == (0,)

    @pytest.mark.parametrize(("frame", "message"), [
        (frame.astype(np.float32), r"frame 0 must be uint8 RGB \(0..255\), got dtype float32"),
        (frame.astype(np.float32) / 255, "must be uint8 RGB"),
        (frame[..., 0], "grayscale"),
        (frame[None], "one frame .H, W, 3. expected, got a batch"),
    ])
    def test_bad_frames(self, shipped, frame, message):
        from detectors.types import ImageError

        with pytest.raises(ImageError, match=message):
            shipped.probability(frame, self.boxes, np.array([ROBOT]))

    @pytest.mark.parametrize(("boxes", "classes", "message"), [
        ([[np.nan, 50, 140, 120]], [ROBOT], r"box 0 \[nan, 50.0, 140.0, 120.0\]: must be finite, x1 < x2, y1 < y2"),
        ([[100, 50, 140, 120], [140, 120, 100, 50]], [ROBOT, ROBOT], r"box 1 \[140.0, 120.0, 100.0, 50.0\]"),
        ([[1000, 500, 1040, 520]], [ROBOT], "at least partly inside the 320x240 frame"),
        ([[100, 50, 140, np.inf]], [ROBOT], "box 0 .* must be finite"),
        ([[100, 50, 140, 120]] * 2, [ROBOT], r"classes of shape \(1,\) for 2 boxes"),
        ([[100, 50, 140, 120]], ROBOT, r"classes of shape \(\) for 1 boxes"),
        ([100, 50, 140, 120, 1, 2], [ROBOT], r"boxes of shape \(6,\): \(K, 4\)"),
    ])
    def test_bad_boxes(self, shipped, boxes, classes, message):
        with pytest.raises(ConfigError, match=message):
            shipped.probability(self.frame, np.array(boxes, float), np.asarray(classes))


@pytest.mark.parametrize("out", ["mirror.safetensors", "mirror.json", "mirror"])
def test_an_export_never_overwrites_its_source(tmp_path, out):
    import shutil

    from detectors.shipped import MIRROR_WEIGHTS
    from ledcomm.errors import OutputError

    weights = shutil.copyfile(MIRROR_WEIGHTS, tmp_path / "mirror.safetensors")
    shutil.copyfile(MIRROR_WEIGHTS.with_suffix(".json"), tmp_path / "mirror.json")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    with pytest.raises(OutputError, match=f"mirror filter ONNX export .*{out} must end in .onnx"):
        export_mirror_onnx(weights, out=tmp_path / out)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert isinstance(load_mirror_filter(weights), MirrorFilter)
