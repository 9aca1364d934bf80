"""Tests for sim_render.effects: draws inside their ranges, the develop pipeline, saturation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_render.config import PRESETS
from sim_render.effects import (
    FrameEffects,
    Lighting,
    develop,
    draw_frame_effects,
    draw_lighting,
    kelvin_rgb,
    motion_kernel,
)


class TestDraws:
    @pytest.mark.parametrize("name", ["nominal", "hard"])
    def test_draws_inside_ranges(self, name: str) -> None:
        config = PRESETS[name]
        rng = np.random.default_rng(0)
        for _ in range(50):
            light = draw_lighting(config, rng)
            fx = draw_frame_effects(config, light, 320, rng)
            lo, hi = config.lighting.ambient
            assert lo <= light.ambient <= hi
            assert light.reflectance == 0.0 or config.reflection.reflectance[0] <= light.reflectance
            assert fx.jpeg_quality == 0 or config.sensor.jpeg_quality[0] <= fx.jpeg_quality
            assert config.leds.gain[0] <= fx.led_gain <= config.leds.gain[1]
            assert fx.blur_px <= config.sensor.blur_px[1]

    def test_kelvin_reference_is_neutral(self) -> None:
        np.testing.assert_allclose(kelvin_rgb(5500.0), 1.0, atol=1e-6)
        warm, cool = kelvin_rgb(3000.0), kelvin_rgb(9000.0)
        assert warm[0] > warm[2] and cool[2] > cool[0]


class TestDevelop:
    def test_identity_for_clean_effects(self) -> None:
        rgb = np.random.default_rng(0).integers(0, 256, (20, 30, 3), dtype=np.uint8)
        lin = ((rgb / 255.0) ** 2.2).astype(np.float32)
        out = develop(lin, FrameEffects(), np.random.default_rng(0))
        assert out.dtype == np.uint8 and out.shape == (20, 30, 3)
        assert np.abs(out.astype(int) - rgb).max() <= 1

    def test_bright_led_saturates_to_white_core_with_coloured_halo(self) -> None:
        img = np.zeros((41, 41, 3), np.float32)
        img[20, 20] = np.array([0.8, 0.03, 0.02]) * 60.0  # a red LED far over exposure
        out = develop(img, FrameEffects(bloom=0.6, bloom_sigma_px=3.0), np.random.default_rng(0))
        assert (out[20, 20] == 255).all()  # white core
        halo = out[20, 24].astype(int)
        assert halo[0] > 60 and halo[0] > 2 * halo[1]  # red halo

    def test_noise_is_seeded(self) -> None:
        img = np.full((16, 16, 3), 0.3, np.float32)
        fx = FrameEffects(read_noise=0.02, shot_noise=0.01)
        a = develop(img.copy(), fx, np.random.default_rng(5))
        b = develop(img.copy(), fx, np.random.default_rng(5))
        assert a.tobytes() == b.tobytes() and a.std() > 1.0

    def test_jpeg_changes_pixels(self) -> None:
        img = np.random.default_rng(0).random((32, 32, 3)).astype(np.float32)
        plain = develop(img.copy(), FrameEffects(), np.random.default_rng(0))
        jpeg = develop(img.copy(), FrameEffects(jpeg_quality=30), np.random.default_rng(0))
        assert not np.array_equal(plain, jpeg)

    def test_vignetting_darkens_corners(self) -> None:
        img = np.full((40, 40, 3), 0.5, np.float32)
        out = develop(img, FrameEffects(vignetting=0.5), np.random.default_rng(0))
        assert out[0, 0, 0] < out[20, 20, 0]


class TestMotionKernel:
    @settings(max_examples=30, deadline=None)
    @given(st.floats(1.0, 20.0), st.floats(0.0, 3.14))
    def test_normalised(self, length: float, angle: float) -> None:
        k = motion_kernel(length, angle)
        assert k.sum() == pytest.approx(1.0, abs=1e-5) and (k >= 0).all()
        assert k.shape[0] == k.shape[1] and k.shape[0] % 2 == 1


class TestLighting:
    def test_conditions(self) -> None:
        c = Lighting(ambient=0.5, reflectance=0.3).to_conditions()
        assert c["ambient"] == 0.5 and c["reflectance"] == 0.3 and c["shadow"] is False
