"""Tests for sim_render.effects: draws inside their ranges, the develop pipeline, saturation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ledcomm.errors import ConfigError
from sim_render.config import PRESETS, RenderConfig, load_config
from sim_render.effects import (
    FrameEffects,
    Lighting,
    develop,
    draw_frame_effects,
    draw_lighting,
    gaussian_noise,
    kelvin_rgb,
    log_uniform,
    motion_kernel,
    uniform,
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


def _extreme(side: int) -> RenderConfig:
    """Every range of the lighting, LED, reflection and sensor sections at its lowest (0) or highest (1) allowed
    bound, every probability at 1: the draws' extremes."""
    sections: dict = {}
    for key in ("lighting", "leds", "reflection", "sensor"):
        section = getattr(PRESETS["nominal"], key)
        fields = {}
        for name, (kind, low, high) in type(section)._RULES.items():
            if kind in ("range", "int_range"):
                fields[name] = [low, low] if side == 0 else [high, high]
            elif kind == "prob":
                fields[name] = 1.0
            elif kind == "number":
                fields[name] = low if side == 0 else high
        sections[key] = fields
    return RenderConfig.from_dict({"name": f"extreme{side}", **sections})


class TestValidatedDraws:
    @pytest.mark.parametrize("source", ["nominal", "hard", "configs/render/close_nominal.yaml",
                                        "configs/render/close_hard.yaml"])
    def test_every_preset_draw_passes(self, source: str) -> None:
        config, rng = load_config(source), np.random.default_rng(1)
        for width in (1, 160, 320, 8192):
            for _ in range(100):  # __post_init__ of Lighting and FrameEffects raise on anything out of range
                draw_frame_effects(config, draw_lighting(config, rng), width, rng)

    @pytest.mark.parametrize("side", [0, 1])
    def test_the_extremes_of_every_allowed_range_pass(self, side: int) -> None:
        config, rng = _extreme(side), np.random.default_rng(2)
        for width in (1, 8192):
            draw_frame_effects(config, draw_lighting(config, rng), width, rng)

    def test_log_uniform_draws_at_the_top_of_a_range_pass(self) -> None:
        """exp(log(100)) is an ulp above 100: a draw at the top of the range must not be refused."""
        assert math.exp(math.log(100.0)) > 100.0
        Lighting(ambient=math.exp(math.log(100.0)))
        FrameEffects(led_gain=math.exp(math.log(10000.0)))


class TestEffectValidation:
    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"exposure": math.nan}, r"FrameEffects\.exposure must be a finite number > 0, got nan"),
            ({"exposure": 0.0}, r"FrameEffects\.exposure must be a finite number > 0, got 0\.0"),
            ({"white_balance": (1.0, 1.0)}, r"FrameEffects\.white_balance must be 3 finite numbers"),
            ({"white_balance": (1.0, 1.0, -0.5)}, r"FrameEffects\.white_balance gains must be > 0"),
            ({"led_gain": math.inf}, r"FrameEffects\.led_gain must be a finite number within \[0, 10000\], got inf"),
            ({"bloom": -0.1}, r"FrameEffects\.bloom must be a finite number within \[0, 10\], got -0\.1"),
            ({"bloom_sigma_px": -1}, r"FrameEffects\.bloom_sigma_px must be a finite number in \(0, 1280\], got -1"),
            ({"bloom_sigma_px": 0.0}, r"FrameEffects\.bloom_sigma_px must be a finite number in \(0, 1280\]"),
            ({"blur_px": -2.0}, r"FrameEffects\.blur_px must be a finite number within \[0, 2560\], got -2\.0"),
            ({"blur_angle_rad": math.nan}, r"FrameEffects\.blur_angle_rad must be a finite number, got nan"),
            ({"defocus_px": "1"}, r"FrameEffects\.defocus_px must be a finite number within \[0, 1280\], got '1'"),
            ({"read_noise": 2.0}, r"FrameEffects\.read_noise must be a finite number within \[0, 1\], got 2\.0"),
            ({"shot_noise": -1e-3}, r"FrameEffects\.shot_noise must be a finite number within \[0, 1\]"),
            ({"vignetting": 1.5}, r"FrameEffects\.vignetting must be a finite number within \[0, 1\], got 1\.5"),
            ({"jpeg_quality": 2.5}, r"FrameEffects\.jpeg_quality must be an integer in 1\.\.100, or 0 for no JPEG, "
                                    r"got 2\.5"),
            ({"jpeg_quality": 500}, r"FrameEffects\.jpeg_quality must be an integer in 1\.\.100, or 0 .* got 500"),
            ({"jpeg_quality": -1}, r"FrameEffects\.jpeg_quality must be an integer in 1\.\.100, or 0 .* got -1"),
        ],
    )
    def test_invalid_frame_effects(self, kwargs: dict, message: str) -> None:
        with pytest.raises(ConfigError, match=message):
            FrameEffects(**kwargs)

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"ambient": math.nan}, r"Lighting\.ambient must be a finite number within \[0\.001, 100\], got nan"),
            ({"ambient": 0.0}, r"Lighting\.ambient must be a finite number within \[0\.001, 100\], got 0\.0"),
            ({"colour_temp_k": 0}, r"Lighting\.colour_temp_k must be a finite number within \[1000, 40000\], "
                                   r"got 0"),
            ({"direction": (0.0, 0.0)}, r"Lighting\.direction must be 3 finite numbers, got \(0\.0, 0\.0\)"),
            ({"direction": (0.0, math.nan, 1.0)}, r"Lighting\.direction must be 3 finite numbers"),
            ({"direction": (0.0, 0.0, 0.0)}, r"Lighting\.direction must not be the zero vector"),
            ({"diffuse": 1.5}, r"Lighting\.diffuse must be a finite number within \[0, 1\], got 1\.5"),
            ({"shadow": "no"}, r"Lighting\.shadow must be True or False, got 'no'"),
            ({"reflectance": -0.2}, r"Lighting\.reflectance must be a finite number within \[0, 1\], got -0\.2"),
            ({"reflection_blur_px": 25.0}, r"Lighting\.reflection_blur_px must be a finite number within "
                                           r"\[0, 20\], got 25\.0"),
        ],
    )
    def test_invalid_lighting(self, kwargs: dict, message: str) -> None:
        with pytest.raises(ConfigError, match=message):
            Lighting(**kwargs)

    def test_kelvin_needs_a_positive_temperature(self) -> None:
        with pytest.raises(ConfigError, match=r"colour temperature must be a finite number of kelvin > 0, got 0"):
            kelvin_rgb(0)

    def test_numpy_values_are_accepted_and_made_plain(self) -> None:
        fx = FrameEffects(exposure=np.float64(1.5), white_balance=np.array([1.1, 1.0, 0.9]),
                          jpeg_quality=np.int64(80))
        assert type(fx.jpeg_quality) is int and fx.white_balance == (1.1, 1.0, 0.9)
        assert Lighting(shadow=np.bool_(True)).shadow is True


class TestRng:
    """Every draw comes from a seeded `numpy.random.Generator`: global or legacy random state is refused."""

    MESSAGE = r"rng must be a numpy\.random\.Generator \(np\.random\.default_rng\(seed\)\), got "

    @pytest.mark.parametrize(("rng", "name"), [(np.random, "module"), (np.random.RandomState(0), "RandomState"),
                                               (None, "NoneType"), (7, "int")])
    def test_draws_refuse_other_sources(self, rng, name: str) -> None:
        config = PRESETS["nominal"]
        with pytest.raises(TypeError, match=self.MESSAGE + name):
            draw_lighting(config, rng)
        with pytest.raises(TypeError, match=self.MESSAGE + name):
            draw_frame_effects(config, Lighting(), 320, rng)

    @pytest.mark.parametrize(
        "call",
        [
            lambda rng: uniform(rng, (0.0, 1.0)),
            lambda rng: log_uniform(rng, (0.1, 1.0)),
            lambda rng: gaussian_noise((4, 4, 3), rng),
            lambda rng: develop(np.zeros((4, 4, 3), np.float32), FrameEffects(), rng),
        ],
    )
    def test_helpers_refuse_global_state(self, call) -> None:
        with pytest.raises(TypeError, match=self.MESSAGE + "module"):
            call(np.random)

    def test_draw_frame_effects_checks_the_width(self) -> None:
        with pytest.raises(ConfigError, match=r"draw_frame_effects\.width must be an integer in 1\.\.8192, got 0"):
            draw_frame_effects(PRESETS["nominal"], Lighting(), 0, np.random.default_rng(0))
