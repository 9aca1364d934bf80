"""Tests for sim_render.world on hand-placed scenes: row masks, visibility, occlusion, reflections."""

import numpy as np
import pytest

from ledcomm.codec import encode
from ledcomm.errors import ConfigError, StateError
from ledcomm.frame import LedFrame
from ledcomm.message import Message, SignalType
from sim_render.classes import LED_TOWER, ROBOT
from sim_render.effects import FrameEffects, Lighting
from sim_render.world import World

FRAME = LedFrame.from_letters("rgbycmrg")
CLEAN = FrameEffects()


def _ahead(world: World, robot: int, distance: float, yaw: float = 0.4) -> None:
    """Put `robot` `distance` metres in front of the camera robot's camera."""
    eye = world.robot_camera(world.robots[0]).position
    world.set_pose(robot, eye[0] + distance, eye[1], yaw)


class TestRowMasks:
    def test_every_row_is_its_own_link(self, scene: World) -> None:
        target = scene.robots[1]
        _ahead(scene, target, 0.5)
        _, _, seg = scene.raw_render(scene.robot_camera(scene.robots[0]))
        mine = (seg >= 0) & ((seg & 0xFFFFFF) == target)
        links = set(np.unique((seg[mine] >> 24) - 1).tolist())
        assert set(range(8)) <= links

    def test_robot_ahead_all_rows_visible(self, scene: World) -> None:
        target = scene.robots[1]
        scene.set_frame(target, FRAME)
        _ahead(scene, target, 0.5)
        render = scene.render(scene.robot_camera(scene.robots[0]), np.random.default_rng(0), CLEAN)
        objects, towers = scene.annotate(render)
        (tower,) = towers
        assert tower.rows == FRAME.symbols
        assert min(tower.row_visibility) > 0.95
        assert tower.robot_index == 1 and not tower.reflected
        assert tower.conditions["distance_m"] == pytest.approx(0.5, abs=0.03)
        assert abs(tower.conditions["bearing_rad"]) < 0.02
        x0, y0, x1, y1 = tower.box
        assert 70 < (x0 + x1) / 2 < 90 and y1 - y0 == pytest.approx(tower.height_px, rel=0.01)
        classes = sorted(o.cls for o in objects if not o.reflected)
        assert ROBOT in classes and LED_TOWER in classes

    def test_valid_message_is_labelled(self, scene: World) -> None:
        target = scene.robots[1]
        message = Message(SignalType.CALL_FOR_HELP, (0.5,) * 9)
        scene.set_frame(target, encode(message))
        _ahead(scene, target, 0.8)
        render = scene.render(scene.robot_camera(scene.robots[0]), np.random.default_rng(0), CLEAN)
        (tower,) = scene.annotate(render)[1]
        assert tower.message == message
        assert tower.rows == encode(message).symbols

    def test_off_rows_and_dead_leds_read_not_visible(self, scene: World) -> None:
        target = scene.robots[1]
        scene.set_frame(target, LedFrame.from_letters("rgbycm-g"))
        dead = np.zeros((8, 3), bool)
        dead[2] = True
        scene.set_dead_leds(target, dead)
        _ahead(scene, target, 0.6)
        render = scene.render(scene.robot_camera(scene.robots[0]), np.random.default_rng(0), CLEAN)
        (tower,) = scene.annotate(render)[1]
        assert tower.rows == (0, 1, -1, 3, 4, 5, -1, 1)
        assert tower.message is None
        assert tower.conditions["dead_leds"] == 3

    def test_led_rows_light_the_image(self, scene: World) -> None:
        target = scene.robots[1]
        _ahead(scene, target, 0.5)
        camera = scene.robot_camera(scene.robots[0])
        scene.set_frame(target, LedFrame.from_letters("rrrrrrrr"))
        red = scene.render(camera, np.random.default_rng(0), CLEAN)
        scene.set_frame(target, LedFrame.from_letters("--------"))
        off = scene.render(camera, np.random.default_rng(0), CLEAN)
        rows = ((red.seg & 0xFFFFFF) == target) & (((red.seg >> 24) - 1) < 8) & ((red.seg >> 24) >= 1)
        gain = red.rgb[rows].astype(float).mean(axis=0) - off.rgb[rows].astype(float).mean(axis=0)
        assert gain[0] > 40 and gain[0] > 2 * max(gain[1], gain[2])


class TestOcclusion:
    def test_robot_behind_another_is_occluded(self, scene: World) -> None:
        front, back = scene.robots[1], scene.robots[3]  # back is the small prototype 2
        scene.set_frame(back, FRAME)
        scene.set_frame(front, LedFrame.from_letters("cccccccc"))
        _ahead(scene, front, 0.4)
        _ahead(scene, back, 0.9)
        render = scene.render(scene.robot_camera(scene.robots[0]), np.random.default_rng(0), CLEAN)
        towers = {t.robot_index: t for t in scene.annotate(render)[1] if not t.reflected}
        assert towers[1].rows == (4,) * 8
        assert 3 not in towers  # wholly hidden: no row pixel, no label
        scene.set_pose(back, scene.robot_camera(scene.robots[0]).position[0] + 0.9, 0.05, 0.0)
        render = scene.render(scene.robot_camera(scene.robots[0]), np.random.default_rng(0), CLEAN)
        towers = {t.robot_index: t for t in scene.annotate(render)[1] if not t.reflected}
        assert 0.0 < towers[3].conditions["occlusion"] < 1.0
        assert 0.2 < min(towers[3].row_visibility) <= max(towers[3].row_visibility) < 0.8  # a vertical edge

    def test_partly_out_of_frame(self, scene: World) -> None:
        target = scene.robots[1]
        scene.set_frame(target, FRAME)
        eye = scene.robot_camera(scene.robots[0]).position
        scene.set_pose(target, eye[0] + 0.12, eye[1], 0.0)  # tower taller than the view at 12 cm
        render = scene.render(scene.robot_camera(scene.robots[0]), np.random.default_rng(0), CLEAN)
        (tower,) = [t for t in scene.annotate(render)[1] if not t.reflected]
        height = render.rgb.shape[0]
        assert tower.box[3] == float(height) and tower.box[1] + tower.height_px > height  # clipped at the bottom
        assert tower.rows[:3] == FRAME.symbols[:3] and tower.rows[-1] == -1


class TestReflections:
    def test_mirror_images_are_flagged_not_labelled(self, scene: World) -> None:
        cam, other = scene.robots[0], scene.robots[1]
        scene.set_pose(cam, 1.0, 0.0, 0.0)  # 0.5 m from the +x wall, facing it
        scene.set_pose(other, 0.7, 0.1, 0.0)  # behind the camera: seen only in the mirror
        scene.set_frame(other, FRAME)
        scene.set_frame(cam, LedFrame.from_letters("bbbbbbbb"))
        camera = scene.robot_camera(cam)
        scene.set_lighting(Lighting(reflectance=0.0))
        matte = scene.render(camera, np.random.default_rng(0), CLEAN)
        assert scene.annotate(matte) == ((), ())
        scene.set_lighting(Lighting(reflectance=0.6))
        glossy = scene.render(camera, np.random.default_rng(0), CLEAN)
        objects, towers = scene.annotate(glossy)
        assert glossy.passes and glossy.conditions["reflection"] is True
        assert objects and all(o.reflected for o in objects)
        assert {t.robot_index for t in towers} == {0, 1} and all(t.reflected for t in towers)
        mirrored_other = next(t for t in towers if t.robot_index == 1)
        assert mirrored_other.rows == FRAME.symbols
        assert not np.array_equal(matte.rgb, glossy.rgb)

    def test_matte_walls_render_no_mirror_pass(self, scene: World) -> None:
        scene.set_pose(scene.robots[0], 1.0, 0.0, 0.0)
        scene.set_pose(scene.robots[1], 0.7, 0.1, 0.0)
        render = scene.render(scene.robot_camera(scene.robots[0]), np.random.default_rng(0), CLEAN)
        assert render.passes == ()


class TestRender:
    def test_shapes_and_types(self, scene: World) -> None:
        render = scene.render(scene.robot_camera(scene.robots[0]), np.random.default_rng(3))
        assert render.rgb.shape == (120, 160, 3) and render.rgb.dtype == np.uint8
        assert render.depth.shape == (120, 160) and render.depth.dtype == np.float32
        assert render.seg.dtype == np.int32
        assert render.intrinsics.shape == (3, 3) and render.pose.shape == (4, 4)
        assert np.isfinite(render.depth).all() and (render.depth > 0).all()

    def test_same_rng_same_bytes(self, scene: World) -> None:
        _ahead(scene, scene.robots[1], 0.7)
        camera = scene.robot_camera(scene.robots[0])
        a = scene.render(camera, np.random.default_rng(11))
        b = scene.render(camera, np.random.default_rng(11))
        c = scene.render(camera, np.random.default_rng(12))
        assert a.rgb.tobytes() == b.rgb.tobytes()
        assert a.rgb.tobytes() != c.rgb.tobytes()

    def test_crop_camera_renders_the_same_pixels(self, scene: World) -> None:
        _ahead(scene, scene.robots[1], 0.5)
        camera = scene.robot_camera(scene.robots[0])
        rgb, _, seg = scene.raw_render(camera)
        crop_rgb, _, crop_seg = scene.raw_render(camera.crop(30, 20, 110, 100))
        np.testing.assert_array_equal(crop_seg, seg[20:100, 30:110])
        np.testing.assert_array_equal(crop_rgb, rgb[20:100, 30:110])

    def test_overhead_sees_every_robot(self, scene: World) -> None:
        for i, body in enumerate(scene.robots[1:4]):
            scene.set_pose(body, -1.0 + i, 1.0 - i, 0.0)
        render = scene.render(scene.overhead_camera(96, 96), np.random.default_rng(0), CLEAN)
        robots = [o for o in scene.annotate(render)[0] if o.cls == ROBOT]
        assert len(robots) == 4


class TestErrors:
    def test_set_pose_unknown_body(self, scene: World) -> None:
        with pytest.raises(StateError, match="set_pose: body 9999 is not a robot or rat"):
            scene.set_pose(9999, 0.0, 0.0, 0.0)

    def test_set_pose_not_finite(self, scene: World) -> None:
        with pytest.raises(StateError, match="pose must be finite"):
            scene.set_pose(scene.robots[1], float("nan"), 0.0, 0.0)

    def test_set_frame_needs_frame(self, scene: World) -> None:
        with pytest.raises(StateError, match="set_frame takes an LedFrame, got tuple"):
            scene.set_frame(scene.robots[1], (0,) * 8)

    def test_static_pose_only_for_static_bodies(self, scene: World) -> None:
        with pytest.raises(StateError, match="set_static_pose: body .* is not a grain stack or charger"):
            scene.set_static_pose(scene.robots[1], 0.0, 0.0, 0.0)

    def test_dead_mask_shape(self, scene: World) -> None:
        with pytest.raises(StateError, match=r"mask must have shape \(8, 3\), got \(8,\)"):
            scene.set_dead_leds(scene.robots[1], np.zeros(8, bool))

    @pytest.mark.parametrize("method", ["set_camera", "set_dead_leds", "set_frame", "robot_camera"])
    def test_unknown_robot_is_named_with_the_robot_count(self, scene: World, method: str) -> None:
        args = {"set_dead_leds": (np.zeros((8, 3), bool),), "set_frame": (LedFrame((0,) * 8),)}.get(method, ())
        ids = ", ".join(str(b) for b in scene.robots)
        with pytest.raises(StateError, match=rf"{method}: body 99999 is not a robot of this world, which has "
                                             rf"4 robot\(s\) \(body ids: {ids}\)"):
            getattr(scene, method)(99999, *args)

    @pytest.mark.parametrize(
        ("args", "message"),
        [
            ((float("nan"), float("nan"), float("nan")), r"yaw_offset and pitch must be finite, got \(nan, nan\)"),
            ((0.0, float("inf")), r"yaw_offset and pitch must be finite, got \(0\.0, inf\)"),
            ((0.0, 0.0, float("nan")), r"hfov_deg must be in \(0, 170\), got nan"),
            ((0.0, 0.0, 180.0), r"hfov_deg must be in \(0, 170\), got 180\.0"),
        ],
    )
    def test_camera_aim_must_be_finite(self, scene: World, args: tuple, message: str) -> None:
        with pytest.raises(StateError, match=message):
            scene.set_camera(scene.robots[0], *args)

    @pytest.mark.parametrize(
        ("body", "colour", "links", "message"),
        [
            (float("nan"), (0.5, 0.5, 0.5), (), r"set_colour: body nan is not a body of this world"),
            (99999, (0.5, 0.5, 0.5), (), r"set_colour: body 99999 is not a body of this world \(ids 0\.\.\d+\)"),
            (None, (0.5, 0.5, 0.5), (1, 99), r"set_colour: link 99 is not a link of body \d+ \(links 0\.\.11\)"),
            (None, (float("nan"), 0.5, 0.5), (), r"colour must be 3 numbers \(R, G, B\) in \[0, 1\], got \(nan"),
            (None, (0.5, 0.5), (), r"colour must be 3 numbers \(R, G, B\) in \[0, 1\], got \(0\.5, 0\.5\)"),
            (None, 0.5, (), r"colour must be 3 numbers \(R, G, B\) in \[0, 1\], got 0\.5"),
            (None, (2.0, 0.5, 0.5), (), r"colour must be 3 numbers \(R, G, B\) in \[0, 1\], got \(2\.0"),
        ],
    )
    def test_set_colour_checks_body_links_and_colour(self, scene: World, body, colour, links, message: str) -> None:
        with pytest.raises(StateError, match=message):
            scene.set_colour(scene.robots[1] if body is None else body, colour, links)

    def test_set_lighting_and_set_config_check_types(self, scene: World) -> None:
        with pytest.raises(ConfigError, match="set_lighting takes a Lighting, got str"):
            scene.set_lighting("bright")  # type: ignore[arg-type]
        with pytest.raises(ConfigError, match="set_config takes a RenderConfig, got str"):
            scene.set_config("nominal")  # type: ignore[arg-type]

    def test_overhead_camera_size(self, scene: World) -> None:
        with pytest.raises(ConfigError, match=r"overhead_camera\.width must be an integer in 1\.\.8192, got 0"):
            scene.overhead_camera(0, 0)
        with pytest.raises(ConfigError, match=r"overhead_camera\.height must be an integer in 1\.\.8192, got 100000"):
            scene.overhead_camera(640, 1e5)

    @pytest.mark.parametrize("rng", [None, np.random, np.random.RandomState(0)])
    def test_render_needs_a_generator(self, scene: World, rng) -> None:
        with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator"):
            scene.render(scene.overhead_camera(16, 16), rng)

    def test_render_checks_camera_and_effects(self, scene: World) -> None:
        rng = np.random.default_rng(0)
        with pytest.raises(ConfigError, match="render takes a Camera, got tuple"):
            scene.render((320, 240), rng)  # type: ignore[arg-type]
        with pytest.raises(ConfigError, match="render: effects must be a FrameEffects or None, got dict"):
            scene.render(scene.overhead_camera(16, 16), rng, {"exposure": 1.0})  # type: ignore[arg-type]

    def test_build_time_draws_need_a_generator(self, scene: World) -> None:
        with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator .* got NoneType"):
            World(scene.arena, scene.config, None)  # type: ignore[arg-type]
        with pytest.raises(TypeError, match=r"rng must be a numpy\.random\.Generator .* got module"):
            scene.place_static(np.random, n_grain=0)  # type: ignore[arg-type]


def test_importing_the_renderer_prints_nothing():
    """pybullet's build-time banner stays off stderr (it would be a second line before every one-line error)."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", "import sim_render.world, sim_render.textures"], capture_output=True,
                          text=True)
    assert (proc.returncode, proc.stdout, proc.stderr) == (0, "", "")
