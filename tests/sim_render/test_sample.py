"""Tests for sim_render.sample: determinism, label validity, coverage of distances, JSON."""

import json

import numpy as np
import pytest

from ledcomm.errors import ConfigError, StateError
from ledcomm.frame import LedFrame
from sim_render import sample as sample_module
from sim_render.check import check_sample
from sim_render.config import PRESETS, RenderConfig, load_config
from sim_render.labels import ObjectLabel, TowerLabel
from sim_render.sample import Sample, render_sample


@pytest.fixture(scope="module")
def tiny() -> RenderConfig:
    return RenderConfig.from_dict({"name": "tiny", "camera": {"width": 128, "height": 96}}, base=PRESETS["hard"])


@pytest.fixture(scope="module")
def samples(tiny: RenderConfig) -> list[Sample]:
    return [render_sample(seed, tiny) for seed in range(24)]


class TestDeterminism:
    def test_same_seed_same_bytes(self, tiny: RenderConfig) -> None:
        a = render_sample(7, tiny)
        render_sample(8, tiny)  # the shared world must not carry state from one sample to the next
        b = render_sample(7, tiny)
        assert a.image.tobytes() == b.image.tobytes()
        assert a.to_json() == b.to_json()

    def test_fresh_world_same_bytes(self, tiny: RenderConfig) -> None:
        a = render_sample(3, tiny)
        sample_module._WORLDS.pop((tiny.arena, tiny.scene.geometries)).world.close()  # as in a new process
        b = render_sample(3, tiny)
        assert a.image.tobytes() == b.image.tobytes()

    def test_a_body_shown_after_being_hidden_shades_as_in_a_fresh_world(self) -> None:
        """Seed 7's sample 20 after sample 19: a robot hidden since the world was built is shown; TinyRenderer
        renormalises a body's normals each time it shades it, so its pixels used to depend on how many renders
        it took part in (one pixel one level off here)."""
        from datasets.seeds import sample_seed
        from sim_render.config import load_config

        nominal = load_config("nominal")
        key = (nominal.arena, nominal.scene.geometries)
        if key in sample_module._WORLDS:
            sample_module._WORLDS.pop(key).world.close()
        fresh = render_sample(sample_seed(7, 20), nominal).image
        sample_module._WORLDS.pop(key).world.close()
        render_sample(sample_seed(7, 19), nominal)
        assert render_sample(sample_seed(7, 20), nominal).image.tobytes() == fresh.tobytes()

    def test_other_seed_other_image(self, tiny: RenderConfig) -> None:
        assert render_sample(1, tiny).image.tobytes() != render_sample(2, tiny).image.tobytes()

    @pytest.mark.parametrize("seed", [1.7, True, "1", -1, float("nan"), None])
    def test_a_seed_that_is_no_integer_is_refused(self, tiny: RenderConfig, seed) -> None:
        """1.7 would have rendered seed 1's image, and -1 failed inside numpy."""
        with pytest.raises(ConfigError, match=r"render_sample: seed=.* must be an integer >= 0"):
            render_sample(seed, tiny)

    def test_a_numpy_integer_seed_is_its_value(self, tiny: RenderConfig) -> None:
        assert render_sample(np.int64(3), tiny).image.tobytes() == render_sample(3, tiny).image.tobytes()


class TestLabels:
    def test_shapes(self, samples: list[Sample], tiny: RenderConfig) -> None:
        for s in samples:
            assert s.image.shape == (96, 128, 3) and s.image.dtype == np.uint8
            for o in s.objects:
                x0, y0, x1, y1 = o.box
                assert 0 <= x0 < x1 <= 128 and 0 <= y0 < y1 <= 96

    def test_towers_consistent(self, samples: list[Sample]) -> None:
        towers = [t for s in samples for t in s.towers]
        assert len(towers) > 20
        for t in towers:
            for row, sym, vis in zip(t.rows, t.frame.symbols, t.row_visibility, strict=True):
                assert row == -1 or (row == sym and vis >= 0.5)
            assert t.conditions["occlusion"] == pytest.approx(1.0 - float(np.mean(t.row_visibility)))

    def test_distances_span_near_and_far(self, samples: list[Sample]) -> None:
        dist = [t.conditions["distance_m"] for s in samples for t in s.towers if not t.reflected]
        assert min(dist) < 0.3 and max(dist) > 1.5

    def test_messages_and_raw_frames(self, samples: list[Sample]) -> None:
        towers = [t for s in samples for t in s.towers]
        assert any(t.message is not None for t in towers) and any(t.message is None for t in towers)

    # The "reflection" condition is one way only: it says a mirror pass shows anything at all
    # (floor and walls count, see `Render.conditions`), so every reflected object sets it but
    # it may be set with no reflected object.
    def test_a_reflected_object_sets_the_reflection_flag(self, samples: list[Sample]) -> None:
        with_reflected = [any(o.reflected for o in s.objects) for s in samples]
        assert any(with_reflected), "the hard preset shows reflections in 24 samples"
        for s, reflected in zip(samples, with_reflected, strict=True):
            if reflected:
                assert s.conditions["reflection"] is True and s.conditions["mirror_passes"] > 0

    def test_the_reflection_flag_does_not_need_a_reflected_object(self, tiny: RenderConfig) -> None:
        bare = RenderConfig.from_dict({
            "name": "bare",
            "scene": {"n_robots": [0, 0], "n_in_view": [0, 0], "n_rats": [0, 0], "n_grain": [0, 0]},
            "reflection": {"p_glossy": 1.0},
        }, base=tiny)  # fmt: skip
        # glossy walls always, and only the camera robot and the chargers to mirror in them
        rendered = (render_sample(seed, bare) for seed in range(24))
        plain = (s for s in rendered if s.conditions["mirror_passes"] and not any(o.reflected for o in s.objects))
        s = next(plain, None)
        assert s is not None, "some glossy wall in view mirrors only the floor and walls"
        assert s.conditions["reflection"] is True

    def test_json(self, samples: list[Sample]) -> None:
        text = json.dumps([s.to_json() for s in samples])
        back = json.loads(text)
        assert back[0]["width"] == 128 and "conditions" in back[0]


class TestCheckSample:
    def test_rendered_samples_pass(self, samples: list[Sample]) -> None:
        for s in samples:
            check_sample(s)

    def test_broken_row_label_is_caught(self, samples: list[Sample]) -> None:
        s = next(s for s in samples if s.towers)
        t = s.towers[0]
        frame = LedFrame((6,) + t.frame.symbols[1:])  # row 0 off, yet labelled red below
        bad = TowerLabel(t.box, (0,) + t.rows[1:], t.row_visibility, frame, None, t.height_px, t.reflected,
                         t.robot_index, t.conditions)  # fmt: skip
        broken = Sample(s.image, s.objects, (bad,), s.conditions, s.seed)
        with pytest.raises(StateError, match=r"towers\[0\]\.rows\[0\] = 0, but the row shows 6"):
            check_sample(broken)


class TestValidation:
    def test_object_label_class(self) -> None:
        with pytest.raises(StateError, match=r"ObjectLabel\.cls must be an int in 0\.\.4, got 7"):
            ObjectLabel(7, (0, 0, 1, 1))

    def test_object_label_box(self) -> None:
        with pytest.raises(StateError, match=r"x0 <= x1"):
            ObjectLabel(0, (5, 0, 1, 1))

    def test_tower_label_rows(self) -> None:
        with pytest.raises(StateError, match=r"rows must be 8 labels in -1\.\.5"):
            TowerLabel((0, 0, 1, 1), (6,) * 8, (1.0,) * 8, LedFrame((0,) * 8), None, 10.0, False, 0, {})

    def test_tower_label_conditions(self) -> None:
        with pytest.raises(StateError, match=r"conditions lacks \['distance_m'"):
            TowerLabel((0, 0, 1, 1), (0,) * 8, (1.0,) * 8, LedFrame((0,) * 8), None, 10.0, False, 0, {})

    def test_sample_image(self) -> None:
        with pytest.raises(ConfigError, match=r"Sample\.image must be uint8 \(H, W, 3\)"):
            Sample(np.zeros((4, 4), np.uint8), (), (), {})

    def test_render_sample_needs_config(self) -> None:
        with pytest.raises(ConfigError, match="render_sample takes a RenderConfig, got str"):
            render_sample(0, "nominal")  # type: ignore[arg-type]


def test_a_sample_is_the_same_whatever_the_process_rendered_before():
    from datasets.seeds import sample_seed

    config = load_config("nominal")
    seed = sample_seed(8, 38)  # a scene where pybullet's alternating renders differ (a unit off in two pixels)
    first = render_sample(seed, config).image
    for before in (seed, sample_seed(8, 0), None):  # one render before it, or two
        if before is not None:
            render_sample(before, config)
        assert np.array_equal(render_sample(seed, config).image, first)
