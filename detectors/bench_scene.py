"""Controlled bench scenes on top of `sim_render.world.World`: one camera, one target robot, effects held fixed.

Unlike dataset scenes (everything drawn at random), a bench scene sets every factor of a
`ScenePoint` exactly: the camera is placed by hand (at a prototype-1 cap height, aimed so
the target sits at the asked bearing and elevation), the room light is a fixed
`Lighting`, and the frame effects are a fixed `FrameEffects` (`World.render(effects=...)`).
Per sample only the nuisances vary, drawn from the sample's generator: the message shown,
the target's heading (which LEDs of a row face the camera), which LEDs are dead, the
motion-blur direction (horizontal ± 15°: robots move on the floor) and the sensor noise.

Layouts (see `detectors.bench_sweeps`): `open` — target at (1, 0) on a 16 m × 16 m floor,
matte walls 7 m away; `wall` — the target 5 cm from a glossy wall, the camera 25 cm
further out, so the target's mirror image shows on the wall beside it; `occluder` — a
second prototype-1 robot, LEDs off, 85 % of the way to the target, moved sideways so its
tower hides the asked share of the target tower's width (the annotation measures what
it really hides).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detectors.bench_sweeps import NOMINAL_HFOV_DEG, SHOT_PER_READ, ScenePoint
from ledcomm.codec import encode, random_message
from ledcomm.frame import N_ROWS, LedFrame
from ledcomm.palette import NOT_VISIBLE, Symbol

ARENA_M = 16.0
"""Side of the bench arena, metres (large: the distance sweep reaches 6 m)."""

TARGET_XY = (1.0, 0.0)
"""Where the target stands in the `open` and `occluder` layouts."""

WALL_GAP_M = 0.05
"""`wall` layout: gap between the target's body and the mirror wall."""

WALL_CAMERA_OFFSET_M = 0.25
"""`wall` layout: how much further from the wall the camera stands than the target."""

OCCLUDER_GAP_M = 0.2
"""`occluder` layout: the occluder stands this far in front of the target, along the line of sight. From a
prototype-1 camera (16 cm up) its tower, not its body, is then what crosses the lines of sight to all 8 rows
for any distance >= 0.5 m."""

AUTO_EXPOSURE = 0.7
"""Share of the room-light change the camera's auto-exposure compensates (as the nominal preset)."""

BLOOM, BLOOM_SIGMA_PX, VIGNETTING = 0.25, 2.0, 0.15
"""Fixed LED halo and lens effects of every bench frame (at 320 px)."""

LIGHT_ELEVATION_DEG, LIGHT_AZIMUTH_DEG, DIFFUSE, COLOUR_TEMP_K = 60.0, 225.0, 0.45, 5000.0
"""Fixed room light: direction, diffuse share and colour."""

BLUR_JITTER_DEG = 15.0


@dataclass(frozen=True)
class SceneSample:
    """One rendered bench sample.

    Attributes:
        rgb: uint8 (H, W, 3) the camera frame.
        frame: the frame the target showed (a valid message).
        box: the target tower's true box (x1, y1, x2, y2) px, or None when not in view.
        truth: (8,) int row classes (0..5, 6 not visible).
        height_px: the tower's height in the frame, pixels (0 when not in view).
        occlusion: measured share of the tower hidden, [0, 1].
        reflection: True when the target's mirror image is in view.
        reflected_box: box of the target's largest mirror image, or None.
    """

    rgb: np.ndarray
    frame: LedFrame
    box: tuple[float, float, float, float] | None
    truth: np.ndarray
    height_px: float
    occlusion: float
    reflection: bool
    reflected_box: tuple[float, float, float, float] | None


class BenchScene:
    """One pybullet world that renders any `ScenePoint` (reused across points and samples).

    The world is built once (it owns a pybullet client); `render` re-poses it per sample.
    Call `close` (or use it as a context manager) when done.
    """

    def __init__(self) -> None:
        from sim_render.config import GEOMETRIES, ArenaConfig, CameraConfig, RenderConfig
        from sim_render.world import World

        arena = ArenaConfig(width_m=ARENA_M, depth_m=ARENA_M, wall_height_m=0.4, max_grain=0, n_chargers=0,
                            max_robots=2, max_rats=0)
        config = RenderConfig(name="bench", arena=arena, camera=CameraConfig(near_m=0.02, far_m=30.0))
        self.geometry = GEOMETRIES["prototype1"]
        self.world = World(arena, config, np.random.default_rng(0))
        self.target = self.world.add_robot(self.geometry)
        self.occluder = self.world.add_robot(self.geometry)
        self.world.set_frame(self.occluder, LedFrame((int(Symbol.OFF),) * N_ROWS))
        self.target_index = self.world.robots.index(self.target)

    def close(self) -> None:
        """Release the pybullet client."""
        self.world.close()

    def __enter__(self) -> BenchScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def camera_height_m(self) -> float:
        """Optical centre above the floor: a prototype-1 camera on its cap (as `World.robot_camera`)."""
        return self.geometry.height_m + 0.006

    @property
    def tower_centre_z(self) -> float:
        """Height of the target tower's centre above the floor."""
        return self.geometry.body_height_m + self.geometry.tower_height_m / 2.0

    def _layout(self, point: ScenePoint) -> tuple[np.ndarray, float]:
        """Target position and the direction (radians) from the camera to it."""
        if point.layout == "wall":
            half = ARENA_M / 2.0
            ty = half - self.geometry.body_radius_m - WALL_GAP_M
            target = np.array([TARGET_XY[0], ty])
            return target, math.atan2(WALL_CAMERA_OFFSET_M, point.distance_m)
        return np.array(TARGET_XY, dtype=np.float64), 0.0

    def camera(self, point: ScenePoint):
        """The bench camera of `point` (a `sim_render.camera.Camera`) and the target position."""
        from sim_render.camera import Camera, look_pose

        target, direction = self._layout(point)
        eye_xy = target - point.distance_m * np.array([math.cos(direction), math.sin(direction)])
        eye = np.array([eye_xy[0], eye_xy[1], self.camera_height_m])
        yaw = direction - math.radians(point.bearing_deg)
        rise = math.atan2(self.tower_centre_z - self.camera_height_m, point.distance_m)
        pitch = rise - math.radians(point.elevation_deg)
        pose = look_pose(eye, yaw, pitch)
        return Camera(point.width, point.height, NOMINAL_HFOV_DEG, pose, 0.02, 30.0), target, direction

    def _occluder_xy(self, point: ScenePoint, eye: np.ndarray, target: np.ndarray, direction: float) -> np.ndarray:
        """Occluder centre: along the line of sight, shifted right so its tower hides `point.occlusion` of the width."""
        g = self.geometry
        f = 1.0 - OCCLUDER_GAP_M / point.distance_m
        offset = g.tower_radius_m + f * g.tower_radius_m * (1.0 - 2.0 * point.occlusion)
        right = np.array([math.sin(direction), -math.cos(direction)])
        return eye[:2] + f * (target - eye[:2]) + offset * right

    def render(self, point: ScenePoint, rng: np.random.Generator, frame: LedFrame | None = None,
               heading: float | None = None, lateral_m: float = 0.0) -> SceneSample:
        """Render one sample of `point`; every nuisance is drawn from `rng`.

        Args:
            point: the viewing condition.
            rng: generator for the nuisances and the sensor noise.
            frame: show this frame instead of a random message (a sequence of frames of one trial).
            heading: target heading in radians instead of a random one.
            lateral_m: move the target this far to the camera's left, across the line of
                sight (metres; the camera stays), for targets passing by.
        """
        from sim_render.effects import FrameEffects, Lighting

        world = self.world
        frame = encode(random_message(rng)) if frame is None else frame
        heading = float(rng.uniform(0.0, 2.0 * math.pi)) if heading is None else float(heading)
        dead = rng.random((N_ROWS, 3)) < point.dead_led
        blur_angle = math.radians(float(rng.uniform(-BLUR_JITTER_DEG, BLUR_JITTER_DEG))) % math.pi
        camera, target, direction = self.camera(point)
        target = target + lateral_m * np.array([-math.sin(direction), math.cos(direction)])
        world.set_pose(self.target, float(target[0]), float(target[1]), heading)
        world.set_frame(self.target, frame)
        world.set_dead_leds(self.target, dead)
        if point.layout == "occluder":
            ox, oy = self._occluder_xy(point, camera.position, target, direction)
            world.set_pose(self.occluder, float(ox), float(oy), 0.0)
        else:
            world.hide(self.occluder)
        el, az = math.radians(LIGHT_ELEVATION_DEG), math.radians(LIGHT_AZIMUTH_DEG)
        world.set_lighting(Lighting(
            ambient=point.ambient, colour_temp_k=COLOUR_TEMP_K,
            direction=(math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)),
            diffuse=DIFFUSE, shadow=False, reflectance=point.reflectance,
        ))  # fmt: skip
        scale = point.width / 320.0
        effects = FrameEffects(
            exposure=point.exposure * point.ambient ** (-AUTO_EXPOSURE),
            white_balance=(1.0, 1.0, 1.0),
            led_gain=point.led_gain,
            bloom=BLOOM,
            bloom_sigma_px=BLOOM_SIGMA_PX * scale,
            blur_px=point.blur_px * scale,
            blur_angle_rad=blur_angle,
            defocus_px=point.defocus_px * scale,
            read_noise=point.read_noise,
            shot_noise=SHOT_PER_READ * point.read_noise,
            vignetting=VIGNETTING,
            jpeg_quality=point.jpeg_quality,
        )
        render = world.render(camera, rng, effects=effects)
        _, towers = world.annotate(render)
        direct = next((t for t in towers if t.robot_index == self.target_index and not t.reflected), None)
        mirrors = [t for t in towers if t.robot_index == self.target_index and t.reflected]
        mirror = max(mirrors, key=lambda t: t.height_px) if mirrors else None  # the near wall's, not a far one's
        if direct is None:
            truth = np.full(N_ROWS, NOT_VISIBLE, np.int64)
            return SceneSample(render.rgb, frame, None, truth, 0.0, 1.0, mirror is not None,
                               None if mirror is None else mirror.box)
        truth = np.array([NOT_VISIBLE if r < 0 else r for r in direct.rows], np.int64)
        return SceneSample(render.rgb, frame, direct.box, truth, float(direct.height_px),
                           float(direct.conditions["occlusion"]), mirror is not None,
                           None if mirror is None else mirror.box)
