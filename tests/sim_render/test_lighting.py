"""Tests of the room light in sim_render.world renders: ambient level and colour temperature reach the pixels."""

import numpy as np
import pytest

from sim_render.effects import FrameEffects, Lighting, kelvin_rgb
from sim_render.world import Render, World

CLEAN = FrameEffects()
"""No auto-exposure, no white balance, no noise: the room light alone sets the surfaces' level and tint."""


def _render(scene: World, **light: float) -> Render:
    scene.set_lighting(Lighting(**light))
    return scene.render(scene.robot_camera(scene.robots[0]), np.random.default_rng(0), CLEAN)


def _surfaces(scene: World, render: Render) -> np.ndarray:
    """(H, W) bool: pixels of the floor and walls (lit by the room light, no LED glow)."""
    return np.isin(render.seg, [scene.floor, *(wall.body for wall in scene.walls)])


def _linear(rgb: np.ndarray) -> np.ndarray:
    return (rgb / 255.0) ** 2.2


class TestAmbient:
    def test_surface_brightness_scales_with_the_ambient_level(self, scene: World) -> None:
        dim, bright = _render(scene, ambient=0.4), _render(scene, ambient=0.8)
        lit = _surfaces(scene, bright) & (bright.rgb.max(-1) < 250) & (dim.rgb.min(-1) > 10)  # not clipped
        assert lit.sum() > 1000, "the scene shows floor and walls"
        ratio = _linear(bright.rgb[lit]).mean() / _linear(dim.rgb[lit]).mean()
        assert ratio == pytest.approx(2.0, rel=0.05)  # radiance is linear in the ambient level

    def test_the_nominal_level_leaves_the_renderer_s_own_brightness(self, scene: World) -> None:
        render = _render(scene, ambient=1.0)
        lit = _surfaces(scene, render) & (render.rgb.max(-1) < 250)
        np.testing.assert_allclose(_linear(render.rgb[lit]).mean(0), _linear(render.raw_rgb[lit]).mean(0), rtol=0.02)


class TestColourTemperature:
    @pytest.mark.parametrize("kelvin", [3000.0, 5500.0, 9000.0])
    def test_light_tints_neutral_surfaces(self, scene: World, kelvin: float) -> None:
        render = _render(scene, ambient=0.5, colour_temp_k=kelvin)
        lit = _surfaces(scene, render)
        out, raw = _linear(render.rgb[lit]).mean(0), _linear(render.raw_rgb[lit]).mean(0)
        # R/B relative to the renderer's own colour of the same pixels: the tint of a surface
        # that the renderer's white light shows grey
        tint = (out[0] / out[2]) / (raw[0] / raw[2])
        light = kelvin_rgb(kelvin)
        assert tint == pytest.approx(light[0] / light[2], rel=0.05)
        if kelvin < 5000.0:
            assert tint > 1.5  # warm light: red over blue
        elif kelvin > 6000.0:
            assert tint < 0.8  # cool light: blue over red
        else:
            assert tint == pytest.approx(1.0, abs=0.03)
