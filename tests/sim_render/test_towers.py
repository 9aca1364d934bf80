"""Tests for sim_render.towers: LED geometry, lit fractions, projected boxes, depth-tested visibility."""

import math

import numpy as np
import pytest

from ledcomm.frame import LedFrame
from sim_render.config import GEOMETRIES
from sim_render.towers import LED_ANGLES, TowerState, row_visibility, tower_view
from sim_render.world import World


def _state(world: World, body: int, frame: str = "rgbycmrg", dead: np.ndarray | None = None) -> TowerState:
    return next(
        TowerState(s.body, s.index, s.geometry, s.x, s.y, s.yaw, LedFrame.from_letters(frame),
                   np.zeros((8, 3), bool) if dead is None else dead)
        for s in world.tower_states()
        if s.body == body
    )  # fmt: skip


class TestLedGeometry:
    def test_leds_120_degrees_apart_on_the_surface(self) -> None:
        g = GEOMETRIES["prototype1"]
        state = TowerState(0, 0, g, 1.0, 2.0, 0.5, LedFrame((0,) * 8), np.zeros((8, 3), bool))
        pos, normal = state.led_geometry()
        assert pos.shape == (8, 3, 3)
        radial = np.linalg.norm(pos[..., :2] - [1.0, 2.0], axis=-1)
        np.testing.assert_allclose(radial, g.tower_radius_m)
        angles = np.arctan2(normal[0, :, 1], normal[0, :, 0])
        np.testing.assert_allclose(np.sort((angles - 0.5) % (2 * math.pi)), LED_ANGLES, atol=1e-9)
        assert pos[0, 0, 2] > pos[7, 0, 2]  # row 0 is the top row

    def test_lit_fraction_with_the_facing_led_dead(self) -> None:
        g = GEOMETRIES["prototype1"]
        dead = np.zeros((8, 3), bool)
        dead[1, 0] = True  # LED 0 of row 1 faces +x (yaw 0)
        state = TowerState(0, 0, g, 0.0, 0.0, 0.0, LedFrame.from_letters("rgbycm-g"), dead)
        lit = state.lit_fraction(np.array([2.0, 0.0, 0.1]))  # viewed from +x: LED 0 faces the viewer
        assert lit[0] == pytest.approx(1.0)
        assert lit[1] == pytest.approx(0.0)  # the only LED facing the viewer is dead
        assert lit[6] == 0.0  # an off row
        side = state.lit_fraction(np.array([-2.0, 0.0, 0.1]))  # from -x LEDs 1 and 2 face the viewer
        assert side[1] == pytest.approx(1.0)


class TestVisibility:
    def test_agrees_with_segmentation_for_a_clear_view(self, scene: World) -> None:
        target = scene.robots[1]
        eye = scene.robot_camera(scene.robots[0]).position
        scene.set_pose(target, eye[0] + 0.5, eye[1], 0.3)
        camera = scene.robot_camera(scene.robots[0])
        _, depth, seg = scene.raw_render(camera)
        state = _state(scene, target)
        np.testing.assert_allclose(row_visibility(state, camera, depth), 1.0)
        view = tower_view(state, camera)
        rows = ((seg & 0xFFFFFF) == target) & ((seg >> 24) >= 1) & ((seg >> 24) <= 8)
        ys, xs = np.nonzero(rows)
        x0, y0, x1, y1 = view.box
        assert abs(xs.min() - x0) <= 1.5 and abs(xs.max() + 1 - x1) <= 1.5
        assert abs(ys.min() - y0) <= 1.5 and abs(ys.max() + 1 - y1) <= 1.5

    def test_hidden_when_depth_is_in_front(self, scene: World) -> None:
        target = scene.robots[1]
        eye = scene.robot_camera(scene.robots[0]).position
        scene.set_pose(target, eye[0] + 0.5, eye[1], 0.3)
        camera = scene.robot_camera(scene.robots[0])
        _, depth, _ = scene.raw_render(camera)
        wall = np.full_like(depth, 0.2)  # something 20 cm in front of the camera everywhere
        np.testing.assert_allclose(row_visibility(_state(scene, target), camera, wall), 0.0)
        half = depth.copy()
        half[:, : depth.shape[1] // 2] = 0.2  # left half of the image blocked
        vis = row_visibility(_state(scene, target), camera, half)
        assert np.all((vis > 0.2) & (vis < 0.8))

    def test_behind_camera_has_no_view(self, scene: World) -> None:
        target = scene.robots[1]
        eye = scene.robot_camera(scene.robots[0]).position
        scene.set_pose(target, eye[0] - 0.6, eye[1], 0.0)
        camera = scene.robot_camera(scene.robots[0])
        _, depth, _ = scene.raw_render(camera)
        assert tower_view(_state(scene, target), camera) is None
        np.testing.assert_allclose(row_visibility(_state(scene, target), camera, depth), 0.0)
