"""The pybullet scene kept in step with the 2-D world: robot cameras, the overhead view, the video.

`RenderScene` builds a `sim_render.World` with the 2-D world's arena, grain stacks,
chargers, robots and rats, and copies poses and tower frames into it before each render.
pybullet integrates nothing; it only draws.

Robot cameras: the prototype's camera sits on a turret and covers ~240°. A render covers
`hfov_deg` (60°, what the detectors were trained on), so the turret steps through
`turret_deg` offsets, one per frame, while a robot patrols, and looks straight ahead while it
chases, encircles, helps or verifies (see `swarm.camera`).

sim_render's coordinates are centred on the arena; the 2-D world's start at a corner.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ledcomm.atomic import atomic_path
from ledcomm.frame import N_ROWS, LedFrame
from ledcomm.palette import Symbol
from swarm.world import World2D

OFF = LedFrame((int(Symbol.OFF),) * N_ROWS)
PANEL_W = 230
"""Width of the video's side panel (behaviour, tower and decoded signals per robot), pixels."""
_TAB10 = ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16), (0.58, 0.4, 0.74),
          (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.5, 0.5, 0.5), (0.74, 0.74, 0.13), (0.09, 0.75, 0.81))
"""matplotlib's tab10 colours, so a robot has the same colour in the video and the trajectory plot."""
HFOV_DEG = 60.0
"""Robot camera field of view, degrees (what the detectors were trained on)."""
ROBOT_GEOMETRY = "prototype1"
"""The robots' body and tower geometry (`sim_render.config.GEOMETRIES`)."""
CAMERA_MOUNT_M = 0.006
"""The camera's mount offset, metres: its optical centre sits this far above the robot's top (the tower cap) and
this far ahead of the tower's side. `sim_render.world.CAMERA_MOUNT_M`, not imported here (that would load
pybullet for every user of the camera constants; a test keeps them equal)."""


def robot_geometry():
    """The robots' `sim_render` geometry (tower height, body height, ...)."""
    from sim_render.config import GEOMETRIES

    return GEOMETRIES[ROBOT_GEOMETRY]


def camera_model(resolution: tuple[int, int], hfov_deg: float = HFOV_DEG):
    """What the detectors know of a robot camera at `resolution` (`detectors.perception.CameraModel`)."""
    from detectors.perception import CameraModel

    g = robot_geometry()
    return CameraModel(width=resolution[0], height=resolution[1], hfov_deg=hfov_deg,
                       mount_height_m=g.height_m + CAMERA_MOUNT_M, pitch_deg=0.0,
                       forward_m=g.tower_radius_m + CAMERA_MOUNT_M)


def rat_blind_m(resolution: tuple[int, int] = (320, 240)) -> float:
    """How close to a robot's centre a rat straight ahead drops out of its camera's picture, metres.

    The back of a rat (`sim_render.world.RAT_HEIGHT_M` up) leaves the bottom of the picture when
    it is nearer than the camera's height above it over the tangent of the bottom edge's angle
    below the horizon (half the vertical view, plus any downward tilt); the eye sits
    `CameraModel.forward_m` (`tower_radius_m` + `CAMERA_MOUNT_M`) ahead of the centre. This is the blind
    zone `channel` mode gives its cameras without a measured rat sightings table (`WorldConfig.rat_near_m`).
    """
    from sim_render.world import RAT_HEIGHT_M

    cam = camera_model(resolution)
    half_v = math.atan(math.tan(math.radians(cam.hfov_deg) / 2) * resolution[1] / resolution[0])
    below = half_v - math.radians(cam.pitch_deg)  # the bottom edge's angle below the horizon (pitch > 0: up)
    return (cam.mount_height_m - RAT_HEIGHT_M) / math.tan(below) + cam.forward_m


class RenderScene:
    """A sim_render world mirroring a `World2D`.

    Args:
        world: the 2-D world.
        resolution: (width, height) of robot cameras, pixels.
        rng: build-time draws (stack shapes, lighting) and nothing else.
        preset: sim_render preset or YAML path for lighting and sensor effects.
        hfov_deg: robot camera field of view, degrees.
    """

    def __init__(
        self,
        world: World2D,
        resolution: tuple[int, int],
        rng: np.random.Generator,
        preset: str = "nominal",
        hfov_deg: float = HFOV_DEG,
    ) -> None:
        from sim_render.config import ArenaConfig, RenderConfig, load_config
        from sim_render.world import World

        base = load_config(preset)
        c = world.config
        arena = ArenaConfig(
            width_m=c.width_m,
            depth_m=c.height_m,
            max_grain=len(world.grain),
            n_chargers=len(world.chargers),
            max_robots=c.robots,
            max_rats=c.rats,
        )
        camera = base.camera.__class__(**{**base.camera.__dict__, "width": resolution[0], "height": resolution[1]})
        render = RenderConfig(name=f"{base.name}+swarm", arena=arena, camera=camera, scene=base.scene,
                              lighting=base.lighting, leds=base.leds, reflection=base.reflection, sensor=base.sensor)
        self.world = world
        self.hfov_deg = hfov_deg
        self.geometry = robot_geometry()
        self.sr = World(arena, render, rng)
        self.ox, self.oy = c.width_m / 2, c.height_m / 2
        # grain and chargers stand where the 2-D world put them
        for body, (x, y, _r) in zip(self.sr.grain, world.grain, strict=True):
            self.sr.set_static_pose(body, x - self.ox, y - self.oy, 0.0)
        for body, (x, y) in zip(self.sr.chargers, world.chargers, strict=True):
            yaw = math.atan2(self.oy - y, self.ox - x) + math.pi  # back plate against the wall
            self.sr.set_static_pose(body, x - self.ox, y - self.oy, yaw)
        self.robots = [self.sr.add_robot(self.geometry) for _ in range(c.robots)]
        self.rats = [self.sr.add_rat() for _ in range(c.rats)]
        self.frames: list[LedFrame] = [OFF] * c.robots

    def set_tower(self, index: int, frame: LedFrame | None) -> None:
        """What robot `index`'s tower shows (None: dark)."""
        self.frames[index] = OFF if frame is None else frame

    def sync(self) -> None:
        """Copy every pose and tower frame from the 2-D world into pybullet."""
        w = self.world
        for i, body in enumerate(self.robots):
            x, y = w.robot_pos[i]
            self.sr.set_pose(body, float(x - self.ox), float(y - self.oy), float(w.robot_yaw[i]))
            self.sr.set_frame(body, self.frames[i] if w.alive[i] else OFF)
        for j, body in enumerate(self.rats):
            if w.rat_active[j]:
                x, y = w.rat_pos[j]
                self.sr.set_pose(body, float(x - self.ox), float(y - self.oy), float(w.rat_yaw[j]))
            else:
                self.sr.hide(body)

    def robot_view(self, index: int, turret_rad: float, rng: np.random.Generator) -> np.ndarray:
        """Render robot `index`'s camera turned `turret_rad` from its heading: uint8 (H, W, 3)."""
        body = self.robots[index]
        self.sr.set_camera(body, yaw_offset=turret_rad, pitch=0.0, hfov_deg=self.hfov_deg)
        return self.sr.render(self.sr.robot_camera(body), rng).rgb

    def overhead(self, width: int, height: int, rng: np.random.Generator):
        """The overhead camera's render (`sim_render.world.Render`)."""
        return self.sr.render(self.sr.overhead_camera(width, height), rng)

    def to_pixels(self, camera, points_xy: np.ndarray, z: float = 0.0) -> np.ndarray:
        """2-D world points (K, 2) → pixel coordinates (K, 2) in `camera`'s image."""
        pts = np.concatenate([points_xy - (self.ox, self.oy), np.full((len(points_xy), 1), z)], axis=1)
        uv, _ = camera.project(pts)
        return uv

    def close(self) -> None:
        """Release the pybullet client."""
        self.sr.close()


def panel_rows(robots: int, height: int) -> tuple[int, bool]:
    """The video side panel's row height for `robots` rows in `height` pixels, and whether rows are compact
    (one line each instead of three: more than ~10 robots in a 360 px video)."""
    fits = (height - 30) // max(1, robots)
    return (min(60, fits), False) if fits >= 34 else (fits, True)


class VideoRecorder:
    """Overhead video of an episode with each robot's tower, behaviour and decoded signals overlaid.

    Call it once per camera frame (`Episode(recorder=...)`); `save(path)` writes MP4 (OpenCV)
    or, for a `.gif` path, a GIF (imageio).

    Args:
        size: (width, height) of the video, pixels.
        every: record every n-th frame.
        scene: a `RenderScene` to reuse, or None: the episode's camera scene, else a new one.
        seed: seeds the overhead renders' sensor noise.
    """

    def __init__(self, size: tuple[int, int] = (480, 480), every: int = 1, scene: RenderScene | None = None,
                 seed: int = 0) -> None:
        self.size = size
        self.every = max(1, int(every))
        self.scene = scene
        self.own_scene = scene is None
        self.rng = np.random.default_rng(seed)
        self.count = 0
        self.images: list[np.ndarray] = []

    def __call__(self, episode) -> np.ndarray | None:
        import cv2

        from ledcomm.codec import encode
        from ledcomm.palette import PALETTE

        self.count += 1
        if (self.count - 1) % self.every:
            return None
        if self.scene is None:  # camera mode already keeps a scene in step with the world: share it
            shared = getattr(episode.perception, "scene", None)
            self.own_scene = shared is None
            build_rng = np.random.default_rng(episode.config.seed)
            self.scene = shared or RenderScene(episode.world, episode.config.resolution, build_rng)
        scene = self.scene
        for i, msg in enumerate(episode.shown):
            scene.set_tower(i, None if msg is None else encode(msg))
        scene.sync()
        render = scene.overhead(*self.size, self.rng)
        view = np.ascontiguousarray(render.rgb)
        w = episode.world
        uv = scene.to_pixels(render.camera, w.robot_pos, z=0.16)
        panel = np.full((view.shape[0], PANEL_W, 3), 24, np.uint8)
        font = cv2.FONT_HERSHEY_SIMPLEX
        stamp = f"t={w.time_s:5.1f}s {episode.config.policy} {episode.config.mode} rats left {int(w.rat_active.sum())}"
        cv2.putText(panel, stamp, (6, 16), font, 0.4, (255, 255, 0), 1, cv2.LINE_AA)
        row_h, compact = panel_rows(len(episode.runtimes), view.shape[0])
        for i, rt in enumerate(episode.runtimes):
            colour = tuple(int(255 * c) for c in _TAB10[i % len(_TAB10)])
            u, v = int(uv[i, 0]), int(uv[i, 1])
            cv2.circle(view, (u, v), 13, colour, 2, cv2.LINE_AA)
            cv2.putText(view, str(i), (u + 12, v - 10), font, 0.45, colour, 2, cv2.LINE_AA)
            shown = episode.shown[i]
            decoded = sorted({o.message.signal.cli_name for o in rt.last_percept.observations if o.message})
            y0 = 34 + i * row_h
            if compact:
                line = f"{i} {rt.task.behaviour.value}: {shown.signal.cli_name if shown else 'dark'}"
                cv2.putText(panel, line[:40], (6, y0), font, 0.32, colour, 1, cv2.LINE_AA)
                continue
            cv2.putText(panel, f"{i} {rt.task.behaviour.value}", (6, y0), font, 0.42, colour, 1, cv2.LINE_AA)
            if shown is not None:  # the tower's 8 rows as colour swatches
                for r, sym in enumerate(encode(shown).symbols):
                    rgb = PALETTE[sym].camera_rgb
                    cv2.rectangle(panel, (PANEL_W - 12, y0 - 12 + r * 3), (PANEL_W - 4, y0 - 10 + r * 3), rgb, -1)
            text = "tower " + (shown.signal.cli_name if shown else "dark")
            cv2.putText(panel, text[:34], (14, y0 + 12), font, 0.34, (220, 220, 220), 1, cv2.LINE_AA)
            if decoded:
                cv2.putText(panel, ("read " + ",".join(decoded))[:38], (14, y0 + 24), font, 0.32, (160, 200, 255), 1,
                            cv2.LINE_AA)
        img = np.concatenate([view, panel], axis=1)
        self.images.append(img)
        return None

    def save(self, path: str | Path, fps: float = 8.0) -> Path:
        """Write the recorded frames; MP4 through OpenCV, GIF through imageio (by suffix).

        Raises:
            OutputError: no frames were recorded, or the video could not be written whole (the
                MP4 is read back: OpenCV only warns when a frame fails to write).
        """
        from ledcomm.errors import OutputError

        path = Path(path)
        if not self.images:
            raise OutputError(f"{path}: no frames recorded, no video to write")
        with atomic_path(path, suffix=f".tmp{path.suffix}") as tmp:
            if path.suffix.lower() == ".gif":
                import imageio.v3 as iio

                iio.imwrite(tmp, np.stack(self.images), duration=1000.0 / fps, loop=0)
            else:
                import cv2

                h, w = self.images[0].shape[:2]
                writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
                if not writer.isOpened():
                    raise OutputError(f"{path}: OpenCV cannot open an MP4 writer here")
                for img in self.images:
                    writer.write(img[:, :, ::-1])
                writer.release()
                check = cv2.VideoCapture(str(tmp))
                written = int(check.get(cv2.CAP_PROP_FRAME_COUNT)) if check.isOpened() else 0
                check.release()
                if written != len(self.images):
                    raise OutputError(f"{path}: the video holds {written} of {len(self.images)} frames "
                                      "(a full disk or a file size limit?)")
        return path

    def close(self) -> None:
        """Release the scene if this recorder built it."""
        if self.own_scene and self.scene is not None:
            self.scene.close()
            self.scene = None
