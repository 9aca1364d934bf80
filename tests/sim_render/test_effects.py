"""Tests for sim_render.effects: draws inside their ranges, the develop pipeline, saturation."""

import math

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


def _linear(out: np.ndarray) -> np.ndarray:
    """uint8 display RGB → float64 linear (the inverse of develop's gamma)."""
    return (out / 255.0) ** 2.2


def _spread(fx: FrameEffects, size: int = 41) -> tuple[float, float, float, float]:
    """Develop a one-pixel impulse (linear 1.0, the image centre) with `fx`; its blur's second moments.

    The black frame is subtracted first: develop maps 0 to display level 1, and that floor
    over the whole image would swamp the variances.

    Returns:
        (mass, major-axis sigma px, minor-axis sigma px, major-axis angle in [0, pi)) of the
        linear output, in image axes: x to the right, y down.
    """
    impulse = np.zeros((size, size, 3), np.float32)
    impulse[size // 2, size // 2] = 1.0
    dark = develop(np.zeros_like(impulse), fx, np.random.default_rng(0))
    lin = (_linear(develop(impulse, fx, np.random.default_rng(0))) - _linear(dark))[:, :, 1]
    y, x = np.mgrid[:size, :size]
    mass = lin.sum()
    mx, my = (lin * x).sum() / mass, (lin * y).sum() / mass
    cov = np.array([
        [(lin * (x - mx) ** 2).sum(), (lin * (x - mx) * (y - my)).sum()],
        [(lin * (x - mx) * (y - my)).sum(), (lin * (y - my) ** 2).sum()],
    ]) / mass  # fmt: skip
    variances, axes = np.linalg.eigh(cov)  # ascending: the major axis last
    minor, major = np.sqrt(np.maximum(variances, 0.0))
    return float(mass), float(major), float(minor), math.atan2(axes[1, 1], axes[0, 1]) % math.pi


def _angle_gap(a: float, b: float) -> float:
    """Distance of two axis directions (angles mod pi), radians."""
    d = (a - b) % math.pi
    return min(d, math.pi - d)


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

    def test_exposure_scales_the_linear_signal(self) -> None:
        img = np.full((8, 8, 3), 0.1, np.float32)
        for exposure in (0.4, 2.0, 3.5):
            out = develop(img.copy(), FrameEffects(exposure=exposure), np.random.default_rng(0))
            expected = round(255 * (0.1 * exposure) ** (1 / 2.2))  # linear times the exposure, then gamma
            assert np.abs(out.astype(int) - expected).max() <= 1, exposure
        same = develop(img * np.float32(2.0), FrameEffects(), np.random.default_rng(0))
        np.testing.assert_array_equal(develop(img.copy(), FrameEffects(exposure=2.0), np.random.default_rng(0)), same)

    def test_white_balance_scales_red_and_blue(self) -> None:
        img = np.full((8, 8, 3), 0.2, np.float32)
        out = develop(img, FrameEffects(white_balance=(1.6, 1.0, 0.45)), np.random.default_rng(0))
        expected = np.round(255 * (0.2 * np.array([1.6, 1.0, 0.45])) ** (1 / 2.2)).astype(int)  # (R, G, B) gains
        assert np.abs(out.reshape(-1, 3).astype(int) - expected).max() <= 1

    def test_white_balance_and_exposure_multiply(self) -> None:
        img = np.full((8, 8, 3), 0.1, np.float32)
        out = develop(img, FrameEffects(exposure=2.0, white_balance=(1.5, 1.0, 0.5)), np.random.default_rng(0))
        expected = np.round(255 * (0.1 * 2.0 * np.array([1.5, 1.0, 0.5])) ** (1 / 2.2)).astype(int)
        assert np.abs(out.reshape(-1, 3).astype(int) - expected).max() <= 1

    @pytest.mark.parametrize("length", [9.0, 15.0])
    @pytest.mark.parametrize("angle", [0.0, 0.3, math.pi / 4, math.pi / 2, 3 * math.pi / 4])
    def test_motion_blur_is_a_line_along_its_angle(self, angle: float, length: float) -> None:
        mass, major, minor, direction = _spread(FrameEffects(blur_px=length, blur_angle_rad=angle))
        assert mass == pytest.approx(1.0, abs=0.03)  # the kernel keeps the light
        assert _angle_gap(direction, angle) < math.radians(3.0)  # image axes: x right, y down
        assert major == pytest.approx(length / math.sqrt(12.0), rel=0.1)  # a uniform line `length` px long
        assert minor < 0.5

    @pytest.mark.parametrize("sigma", [1.0, 2.0, 3.0])
    def test_defocus_is_an_isotropic_gaussian_of_its_sigma(self, sigma: float) -> None:
        mass, major, minor, _ = _spread(FrameEffects(defocus_px=sigma))
        assert mass == pytest.approx(1.0, abs=0.03)
        assert major == pytest.approx(sigma, rel=0.05) and minor == pytest.approx(sigma, rel=0.05)

    def test_no_blur_leaves_an_impulse_one_pixel(self) -> None:
        mass, major, minor, _ = _spread(FrameEffects())
        assert mass == pytest.approx(1.0, abs=0.01) and major == minor == 0.0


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
