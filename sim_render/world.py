"""The pybullet warehouse world: arena, robots with LED towers, rats, cameras, rendering.

One `World` owns one pybullet DIRECT client and the CPU tiny renderer (EGL is never
needed). Poses come from outside (`set_pose`); nothing is simulated. Every robot's 8 LED
rows are links 0..7 of its body, so the segmentation buffer gives exact row masks.
`render` returns the camera image with every effect applied and keeps what `annotate`
needs to produce ground truth for exactly that image.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from ledcomm.errors import ConfigError, StateError
from ledcomm.frame import N_ROWS, LedFrame
from ledcomm.palette import Symbol
from ledcomm.values import check_rng, is_integer, is_real
from sim_render.annotate import annotate
from sim_render.bullet import pb
from sim_render.camera import MAX_HFOV_DEG, Camera, check_image_size, depth_from_buffer, look_pose
from sim_render.classes import CHARGER, GRAIN, RAT, ROBOT
from sim_render.config import ArenaConfig, RenderConfig, RobotGeometry
from sim_render.effects import (
    REFERENCE_WIDTH,
    FrameEffects,
    Lighting,
    develop,
    draw_frame_effects,
    draw_lighting,
    kelvin_rgb,
    linearise,
)
from sim_render.labels import ObjectLabel, TowerLabel
from sim_render.meshes import Face, Mesh, ellipsoid, quads, tapered_tube
from sim_render.segmentation import MAX_BODIES, Boxes, label_boxes
from sim_render.textures import ceiling, concrete_floor, hall_wall, load_texture, painted_wall
from sim_render.towers import TowerState, add_led_spots, add_row_glow

PARKED_Z = -50.0
"""Height at which hidden bodies wait (under the floor, out of every view)."""

ROW_COLOUR = (0.16, 0.16, 0.17)
"""The tower's dark plastic, as seen where no LED glows."""

SHELL_COLOURS = ((0.86, 0.86, 0.84), (0.62, 0.63, 0.65), (0.28, 0.29, 0.31), (0.35, 0.45, 0.62), (0.8, 0.55, 0.25))
GRAIN_COLOURS = ((0.86, 0.72, 0.45), (0.9, 0.76, 0.25), (0.88, 0.86, 0.8), (0.56, 0.41, 0.26), (0.5, 0.56, 0.32))
CAMERA_MOUNT_M = 0.006
"""A robot camera's optical centre sits this far outside the tower: ahead of its surface and above its cap."""
RAT_HEIGHT_M = 0.054
"""Floor to the top of a rat's back, metres (its torso is an ellipsoid of half this height, resting on the floor)."""
RAT_COLOURS = ((0.42, 0.37, 0.33), (0.55, 0.52, 0.5), (0.3, 0.26, 0.24))
BACKGROUND = np.array([0.05, 0.05, 0.055], np.float32)
"""Linear radiance where the renderer hit nothing (beyond the walls when `arena.hall` is off)."""
_Q_IDENTITY = (0.0, 0.0, 0.0, 1.0)


HALL_MARGIN_M = 2.5
"""Distance from the arena walls to the hall's walls."""

HALL_HEIGHT_M = 3.0
"""Height of the hall's ceiling."""


def _sides(hw: float, hd: float) -> tuple[tuple[float, float, float, float], ...]:
    """(normal x, normal y, distance from centre, half length) of the four sides, normals pointing inwards."""
    return ((-1.0, 0.0, hw, hd), (1.0, 0.0, hw, hd), (0.0, -1.0, hd, hw), (0.0, 1.0, hd, hw))


def _inner_face(n: np.ndarray, dist: float, half: float, z0: float, z1: float, uv: list) -> Face:
    """The inward-facing quad of a side whose inward normal is `n`, `dist` from the centre."""
    along = np.array([-n[1], n[0]])
    a0, a1 = -dist * n - half * along, -dist * n + half * along
    return ([(*a0, z0), (*a1, z0), (*a1, z1), (*a0, z1)], uv)


@dataclass(frozen=True)
class Wall:
    """One arena wall: its body and its mirror plane `normal · x = offset` (normal into the room)."""

    body: int
    normal: np.ndarray
    offset: float


@dataclass
class _Robot:
    body: int
    index: int
    geometry: RobotGeometry
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    hidden: bool = True
    frame: LedFrame = field(default_factory=lambda: LedFrame((int(Symbol.OFF),) * N_ROWS))
    dead: np.ndarray = field(default_factory=lambda: np.zeros((N_ROWS, 3), bool))
    camera_yaw: float = 0.0
    camera_pitch: float = 0.0
    camera_hfov: float = 60.0


@dataclass(frozen=True)
class Pass:
    """One extra render composited into the image (a wall's mirror view).

    Attributes:
        wall: the wall body whose pixels show it.
        camera: the mirrored camera (its image is flipped left-right before compositing).
        seg: (H, W) int32 segmentation of the flipped mirror view, -1 outside the wall's pixels.
        depth: (H, W) float32 depth of the flipped mirror view (path length along the mirrored
            optical axis), -inf outside the wall's pixels.
        box: (x0, y0, x1, y1) the wall's pixel box, outside which `seg` is all -1.
    """

    wall: int
    camera: Camera
    seg: np.ndarray = field(repr=False)
    depth: np.ndarray = field(repr=False)
    box: tuple[int, int, int, int] = (0, 0, 0, 0)


@dataclass(frozen=True)
class Render:
    """One rendered camera frame and what produced it.

    Attributes:
        rgb: uint8 (H, W, 3) RGB with every effect applied.
        depth: float32 (H, W) depth along the optical axis, metres.
        seg: int32 (H, W) pybullet segmentation: body | (link + 1) << 24, -1 for none.
        intrinsics: (3, 3) camera matrix.
        pose: (4, 4) camera-to-world transform (OpenCV axes).
        camera: the camera.
        effects: the frame's effect draws.
        lighting: the scene's light.
        towers: snapshot of every shown tower at render time.
        passes: mirror views composited into the walls.
        raw_rgb: uint8 (H, W, 3) the renderer's own output before any effect.
        labels: (boxes, pixel counts) per (body, link) of the main view, see
            `segmentation.label_boxes`.
    """

    rgb: np.ndarray = field(repr=False)
    depth: np.ndarray = field(repr=False)
    seg: np.ndarray = field(repr=False)
    intrinsics: np.ndarray
    pose: np.ndarray
    camera: Camera
    effects: FrameEffects
    lighting: Lighting
    towers: tuple[TowerState, ...] = field(repr=False)
    passes: tuple[Pass, ...] = field(repr=False)
    raw_rgb: np.ndarray = field(repr=False)
    labels: tuple[Boxes, dict[tuple[int, int], int]] = field(repr=False, default_factory=lambda: ({}, {}))

    @property
    def conditions(self) -> dict[str, float | bool | int]:
        """Frame-level draws (lighting and effects) plus whether a reflection is in view."""
        out: dict[str, float | bool | int] = {**self.lighting.to_conditions(), **self.effects.to_conditions()}
        out["reflection"] = any(bool((p.seg >= 0).any()) for p in self.passes)
        out["mirror_passes"] = len(self.passes)
        return out


@dataclass
class RenderTimings:
    """CPU seconds a world spent, cumulated over its renders (for benchmarks).

    Process CPU time rather than wall-clock time, so that ratios between the parts hold on
    a machine shared with other work.

    Attributes:
        frames: calls of `render`.
        total_s: time inside `render`, everything included.
        raw_s: pybullet `getCameraImage` time of the main views (the call alone).
        mirror_renders: mirror views rendered; mirror_s: their `getCameraImage` time.
        mirror_post_s: time spent compositing them (their LEDs, blur, blend).
    """

    frames: int = 0
    total_s: float = 0.0
    raw_s: float = 0.0
    mirror_renders: int = 0
    mirror_s: float = 0.0
    mirror_post_s: float = 0.0


class World:
    """A warehouse arena in its own pybullet DIRECT client.

    Args:
        arena: arena geometry (walls, grain stacks, chargers, how many robots/rats may be added).
        config: render configuration (cameras, effects).
        rng: generator for the build-time draws (grain stack sizes, initial placement, light).

    Raises:
        TypeError: `rng` is not a `numpy.random.Generator`.
    """

    def __init__(self, arena: ArenaConfig, config: RenderConfig, rng: np.random.Generator) -> None:
        check_rng(rng)
        self.arena = arena
        self.config = config
        self.client = pb.connect(pb.DIRECT)
        self._robots: dict[int, _Robot] = {}
        self._rats: list[int] = []
        self._hidden: set[int] = set()
        self._base_z: dict[int, float] = {}
        self._colours: dict[int, dict[int, list[float]]] = {}
        self._rat_poses: dict[int, tuple[float, float, float]] = {}
        self._static_discs: list[tuple[float, float, float]] = []
        self.classes: dict[int, int] = {}
        self.walls: list[Wall] = []
        self.grain: list[int] = []
        self.chargers: list[int] = []
        self.timings = RenderTimings()
        self._build_arena(rng)
        self.lighting = draw_lighting(config, rng)

    # ---- building -------------------------------------------------------------------

    def _shape(self, kind: int, colour: tuple[float, ...], **kwargs: object) -> int:
        rgba = [*colour[:3], 1.0]
        return pb.createVisualShape(
            kind, rgbaColor=rgba, specularColor=[0.1, 0.1, 0.1], physicsClientId=self.client, **kwargs
        )

    def _body(self, base: int, links: list[tuple[int, tuple[float, float, float], tuple[float, ...]]]) -> int:
        """A rigid body: `base` shape at the body origin plus links [(shape, position, orientation)]."""
        n = len(links)
        body = pb.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=base,
            basePosition=[0, 0, PARKED_Z],
            baseOrientation=list(_Q_IDENTITY),
            linkMasses=[0] * n,
            linkCollisionShapeIndices=[-1] * n,
            linkVisualShapeIndices=[s for s, _, _ in links],
            linkPositions=[list(p) for _, p, _ in links],
            linkOrientations=[list(o) for _, _, o in links],
            linkInertialFramePositions=[[0, 0, 0]] * n,
            linkInertialFrameOrientations=[list(_Q_IDENTITY)] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[pb.JOINT_FIXED] * n,
            linkJointAxis=[[0, 0, 1]] * n,
            physicsClientId=self.client,
        )
        self._checked(body, n)
        self._colours[body] = {int(d[1]): list(d[7]) for d in pb.getVisualShapeData(body, physicsClientId=self.client)}
        self._conceal(body)
        return body

    def _conceal(self, body: int) -> None:
        """Mark a parked body hidden and make it transparent: the renderer then skips it cheaply."""
        for link, rgba in self._colours[body].items():
            pb.changeVisualShape(body, link, rgbaColor=[*rgba[:3], 0.0], physicsClientId=self.client)
        self._hidden.add(body)

    def _reveal(self, body: int) -> None:
        """Give a body that is being shown its colours back."""
        if body not in self._hidden:
            return
        for link, rgba in self._colours[body].items():
            pb.changeVisualShape(body, link, rgbaColor=rgba, physicsClientId=self.client)
        self._hidden.discard(body)

    def _checked(self, body: int, links: int = 0) -> int:
        if body >= MAX_BODIES or links >= MAX_BODIES:
            raise ConfigError(f"a world holds at most {MAX_BODIES} bodies of at most {MAX_BODIES} links each")
        return body

    def _textured(self, faces: list, texture: int) -> int:
        """A static body of textured quads (see `meshes.quads`) at the world origin."""
        (vertices, indices, normals), uvs = quads(faces)
        shape = self._shape(pb.GEOM_MESH, (1.0, 1.0, 1.0), vertices=vertices, indices=indices, normals=normals, uvs=uvs)
        body = self._static(shape, (0.0, 0.0, 0.0))
        pb.changeVisualShape(body, -1, textureUniqueId=texture, physicsClientId=self.client)
        return body

    def _static(self, shape: int, position: tuple[float, float, float], cls: int | None = None) -> int:
        body = self._checked(pb.createMultiBody(0, -1, shape, list(position), physicsClientId=self.client))
        if cls is not None:
            self.classes[body] = cls
        return body

    def _build_arena(self, rng: np.random.Generator) -> None:
        a = self.arena
        hw, hd, t, wh = a.width_m / 2.0, a.depth_m / 2.0, a.wall_thickness_m, a.wall_height_m
        full_uv = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
        fx, fy = hw + t, hd + t
        floor_faces = [([(-fx, -fy, 0.0), (fx, -fy, 0.0), (fx, fy, 0.0), (-fx, fy, 0.0)], full_uv)]
        tiles = max(2, round(max(a.width_m, a.depth_m) / 0.5))
        self.floor = self._textured(floor_faces, load_texture(self.client, concrete_floor(rng, tiles=tiles)))
        wall_tex = load_texture(self.client, painted_wall(rng, panels=max(1, round(max(a.width_m, a.depth_m)))))
        band = [(0.0, 0.01), (1.0, 0.01), (1.0, 0.02), (0.0, 0.02)]  # the skirting's colour, for the top edge
        for nx, ny, dist, half in _sides(hw, hd):
            n, along = np.array([nx, ny]), np.array([-ny, nx])
            centre = -dist * n
            b0, b1 = centre - (half + t) * along - t * n, centre + (half + t) * along - t * n
            c0, c1 = centre - (half + t) * along, centre + (half + t) * along
            faces = [_inner_face(n, dist, half, 0.0, wh, full_uv), ([(*c0, wh), (*c1, wh), (*b1, wh), (*b0, wh)], band)]
            body = self._textured(faces, wall_tex)
            self.walls.append(Wall(body, np.array([nx, ny, 0.0]), -dist))
        if a.hall:
            self._build_hall(rng, max(hw, hd) + HALL_MARGIN_M)
        for _ in range(a.max_grain):
            self.grain.append(self._grain_stack(rng))
        for _ in range(a.n_chargers):
            self.chargers.append(self._charger())
        self.place_static(rng, n_grain=a.max_grain)

    def _build_hall(self, rng: np.random.Generator, half: float) -> None:
        """The hall the arena stands in (scenery, no class): floor around the arena, walls, a lit ceiling.

        Nothing of it lies behind the arena's floor or walls from inside the arena, so the
        renderer does not rasterise it twice: the hall floor is a ring around the arena and
        the hall walls start at the arena walls' height (their lower part is never in view).
        """
        a = self.arena
        full_uv = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
        ax, ay = a.width_m / 2.0 + a.wall_thickness_m, a.depth_m / 2.0 + a.wall_thickness_m
        z = -0.002
        ring = [
            ([(-half, -half, z), (half, -half, z), (half, -ay, z), (-half, -ay, z)], full_uv),
            ([(-half, ay, z), (half, ay, z), (half, half, z), (-half, half, z)], full_uv),
            ([(-half, -ay, z), (-ax, -ay, z), (-ax, ay, z), (-half, ay, z)], full_uv),
            ([(ax, -ay, z), (half, -ay, z), (half, ay, z), (ax, ay, z)], full_uv),
        ]
        self._textured(ring, load_texture(self.client, concrete_floor(rng, size=512, tiles=8)))
        walls = [_inner_face(np.array([nx, ny]), half, half, a.wall_height_m, HALL_HEIGHT_M, full_uv)
                 for nx, ny, _, _ in _sides(half, half)]  # fmt: skip
        self._textured(walls, load_texture(self.client, hall_wall(rng)))
        top = HALL_HEIGHT_M
        roof = [([(-half, -half, top), (-half, half, top), (half, half, top), (half, -half, top)], full_uv)]
        self._textured(roof, load_texture(self.client, ceiling(rng)))

    def _grain_stack(self, rng: np.random.Generator) -> int:
        """A pallet (link 0) stacked with sacks in layers (the base: one shape array, one colour)."""
        size = float(rng.uniform(*self.arena.grain_size_m))
        height = float(rng.uniform(*self.arena.grain_height_m))
        layers = min(max(1, round(height / 0.07)), 6)
        sack_h = height / layers
        halves, positions, orientations = [], [], []
        for layer in range(layers):
            shrink = 1.0 - 0.12 * layer
            for dx, dy in ((-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)):
                halves.append([size * 0.26 * shrink, size * 0.26 * shrink, sack_h * 0.48])
                jitter = rng.uniform(-0.02, 0.02, size=2) * size
                positions.append(
                    [dx * size * shrink + jitter[0], dy * size * shrink + jitter[1], sack_h * (layer + 0.5)]
                )
                orientations.append(list(pb.getQuaternionFromEuler([0, 0, float(rng.uniform(-0.15, 0.15))])))
        sacks = pb.createVisualShapeArray(
            shapeTypes=[pb.GEOM_BOX] * len(halves),
            halfExtents=halves,
            visualFramePositions=positions,
            visualFrameOrientations=orientations,
            physicsClientId=self.client,
        )
        pallet = self._shape(pb.GEOM_BOX, (0.45, 0.33, 0.2), halfExtents=[size * 0.55, size * 0.55, 0.006])
        body = self._body(sacks, [(pallet, (0.0, 0.0, 0.0), _Q_IDENTITY)])
        self.classes[body] = GRAIN
        return body

    def _charger(self) -> int:
        plate = self._shape(pb.GEOM_BOX, (0.2, 0.2, 0.22), halfExtents=[0.16, 0.12, 0.008])
        back = self._shape(pb.GEOM_BOX, (0.25, 0.25, 0.28), halfExtents=[0.02, 0.12, 0.09])
        sign = self._shape(pb.GEOM_BOX, (0.1, 0.75, 0.25), halfExtents=[0.004, 0.07, 0.035])
        stripe = self._shape(pb.GEOM_BOX, (0.95, 0.78, 0.1), halfExtents=[0.1, 0.1, 0.002])
        body = self._body(
            plate,
            [
                (back, (-0.14, 0.0, 0.09), _Q_IDENTITY),
                (sign, (-0.118, 0.0, 0.12), _Q_IDENTITY),
                (stripe, (0.02, 0.0, 0.009), _Q_IDENTITY),
            ],
        )
        self.classes[body] = CHARGER
        return body

    def place_static(self, rng: np.random.Generator, n_grain: int, grain_colours: bool = True) -> None:
        """Re-draw where the grain stacks and chargers stand (and the grain colours).

        Args:
            rng: generator for positions and colours.
            n_grain: how many of the built grain stacks to show (the rest are hidden).
            grain_colours: also re-draw each stack's colour.
        """
        check_rng(rng)
        a = self.arena
        if not 0 <= n_grain <= len(self.grain):
            raise ConfigError(f"n_grain: {n_grain} must lie within [0, {len(self.grain)}] (arena.max_grain)")
        hw, hd = a.width_m / 2.0, a.depth_m / 2.0
        self._static_discs = []
        for i, body in enumerate(self.chargers):
            side = int(rng.integers(4))
            along = float(rng.uniform(-0.7, 0.7))
            wall_pos = {
                0: (hw - 0.16, along * hd, math.pi),
                1: (-hw + 0.16, along * hd, 0.0),
                2: (along * hw, hd - 0.16, -math.pi / 2),
                3: (along * hw, -hd + 0.16, math.pi / 2),
            }
            x, y, yaw = wall_pos[(side + i) % 4]
            self.set_static_pose(body, x, y, yaw)
            self._static_discs.append((x, y, 0.2))
        for i, body in enumerate(self.grain):
            if i >= n_grain:
                self.hide(body)
                continue
            for _ in range(50):
                x = float(rng.uniform(-hw + 0.3, hw - 0.3))
                y = float(rng.uniform(-hd + 0.3, hd - 0.3))
                if all(math.hypot(x - ox, y - oy) > 0.45 + r for ox, oy, r in self._static_discs):
                    break
            self.set_static_pose(body, x, y, float(rng.uniform(0, 2 * math.pi)))
            self._static_discs.append((x, y, 0.3))
            if grain_colours:
                colour = GRAIN_COLOURS[int(rng.integers(len(GRAIN_COLOURS)))]
                self.set_colour(body, colour)

    def set_static_pose(self, body: int, x: float, y: float, yaw: float) -> None:
        """Move a grain stack or charging station to (x, y) metres, heading `yaw` radians."""
        if body not in self.grain and body not in self.chargers:
            raise StateError(f"set_static_pose: body {body} is not a grain stack or charger of this world")
        self._place(body, x, y, yaw, 0.006 if body in self.grain else 0.008)
        self._reveal(body)

    @property
    def obstacles(self) -> tuple[tuple[float, float, float], ...]:
        """(x, y, radius) discs occupied by the shown grain stacks and chargers, metres."""
        return tuple(self._static_discs)

    def add_robot(self, geometry: RobotGeometry) -> int:
        """Build a robot (hidden until `set_pose`); returns its body id.

        Links 0..7 are the LED rows (top row first), link 8 the wheels, link 9 the cap.
        """
        if not isinstance(geometry, RobotGeometry):
            raise ConfigError(f"add_robot takes a RobotGeometry, got {type(geometry).__name__}")
        g = geometry
        shell = self._shape(pb.GEOM_CYLINDER, SHELL_COLOURS[0], radius=g.body_radius_m, length=g.body_height_m - 0.008)
        rows = [
            self._shape(pb.GEOM_CYLINDER, ROW_COLOUR, radius=g.tower_radius_m, length=g.row_pitch_m)
            for _ in range(N_ROWS)
        ]
        wheel_r = min(0.02, g.body_height_m * 0.35)
        wheels = self._shape(pb.GEOM_CYLINDER, (0.06, 0.06, 0.06), radius=wheel_r, length=0.012)
        cap = self._shape(
            pb.GEOM_CYLINDER, (0.1, 0.1, 0.11), radius=g.tower_radius_m * 1.02, length=max(g.cap_height_m, 0.001)
        )
        lens = self._shape(pb.GEOM_BOX, (0.03, 0.03, 0.04), halfExtents=[0.004, 0.006, 0.005])
        base_z = (g.body_height_m + 0.008) / 2.0
        roll = tuple(pb.getQuaternionFromEuler([math.pi / 2, 0, 0]))
        parts = [(rows[r], (0.0, 0.0, sum(g.row_z(r)) / 2.0 - base_z), _Q_IDENTITY) for r in range(N_ROWS)]
        parts.append((wheels, (0.0, g.body_radius_m - 0.004, wheel_r - base_z), roll))
        top = g.body_height_m + g.tower_height_m
        parts.append((cap, (0.0, 0.0, top + max(g.cap_height_m, 0.001) / 2.0 - base_z), _Q_IDENTITY))
        parts.append((lens, (g.tower_radius_m, 0.0, top + 0.005 - base_z), _Q_IDENTITY))
        parts.append((wheels, (0.0, -g.body_radius_m + 0.004, wheel_r - base_z), roll))
        body = self._body(shell, parts)
        self._robots[body] = _Robot(body, len(self._robots), g)
        self._base_z[body] = base_z
        self.classes[body] = ROBOT
        return body

    def _mesh(self, mesh: Mesh, colour: tuple[float, ...]) -> int:
        vertices, indices, normals = mesh
        return self._shape(pb.GEOM_MESH, colour, vertices=vertices, indices=indices, normals=normals)

    def add_rat(self) -> int:
        """Build a rat (hidden until `set_pose`); returns its body id.

        About 20 cm nose to tail tip: an elongated body, a pointed head, pink ears and a
        long bare tail, in low-polygon meshes.
        """
        fur = RAT_COLOURS[len(self._rats) % len(RAT_COLOURS)]
        skin = (0.78, 0.58, 0.56)
        torso = self._mesh(ellipsoid(0.06, 0.032, RAT_HEIGHT_M / 2), fur)
        head = self._mesh(ellipsoid(0.034, 0.019, 0.017, 5, 8), fur)
        ear = self._mesh(ellipsoid(0.004, 0.009, 0.01, 3, 6), skin)
        eye = self._mesh(ellipsoid(0.004, 0.004, 0.004, 3, 5), (0.02, 0.02, 0.02))
        tail = self._mesh(tapered_tube(0.14, 0.006, 0.0015), skin)
        tail_orn = tuple(pb.getQuaternionFromEuler([0.0, -0.25, 0.0]))
        body = self._body(
            torso,
            [
                (head, (0.075, 0.0, 0.004), tuple(pb.getQuaternionFromEuler([0.0, 0.2, 0.0]))),
                (ear, (0.058, 0.015, 0.026), _Q_IDENTITY),
                (ear, (0.058, -0.015, 0.026), _Q_IDENTITY),
                (eye, (0.085, 0.011, 0.012), _Q_IDENTITY),
                (eye, (0.085, -0.011, 0.012), _Q_IDENTITY),
                (tail, (-0.055, 0.0, -0.005), tail_orn),
            ],
        )
        self._base_z[body] = RAT_HEIGHT_M / 2
        self._rats.append(body)
        self.classes[body] = RAT
        return body

    # ---- state ----------------------------------------------------------------------

    @property
    def robots(self) -> tuple[int, ...]:
        """Robot body ids in the order they were added (their robot index)."""
        return tuple(self._robots)

    @property
    def rats(self) -> tuple[int, ...]:
        """Rat body ids in the order they were added."""
        return tuple(self._rats)

    def _place(self, body: int, x: float, y: float, yaw: float, z: float) -> None:
        orn = pb.getQuaternionFromEuler([0.0, 0.0, yaw])
        pb.resetBasePositionAndOrientation(body, [x, y, z], orn, physicsClientId=self.client)

    def set_pose(self, body: int, x: float, y: float, yaw: float) -> None:
        """Put a robot or rat at (x, y) metres with heading `yaw` radians (and show it)."""
        if body not in self._robots and body not in self._rats:
            raise StateError(f"set_pose: body {body} is not a robot or rat of this world")
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            raise StateError(f"set_pose: pose must be finite, got ({x}, {y}, {yaw})")
        self._place(body, x, y, yaw, self._base_z[body])
        self._reveal(body)
        if body in self._rat_poses or body in self._rats:
            self._rat_poses[body] = (float(x), float(y), self._base_z[body])
        if body in self._robots:
            r = self._robots[body]
            r.x, r.y, r.yaw, r.hidden = float(x), float(y), float(yaw), False

    def hide(self, body: int) -> None:
        """Take a body out of the scene (parked under the floor, transparent) until its next pose."""
        if body in self._hidden:
            return
        self._place(body, 0.0, 0.0, 0.0, PARKED_Z)
        self._conceal(body)
        if body in self._robots:
            self._robots[body].hidden = True

    def _robot(self, robot: int, what: str) -> _Robot:
        """The robot whose body id is `robot`, else a `StateError` naming it and this world's robots."""
        try:
            return self._robots[robot]
        except (KeyError, TypeError):  # TypeError: an unhashable id
            ids = ", ".join(str(b) for b in self._robots) or "none"
            raise StateError(f"{what}: body {robot!r} is not a robot of this world, which has "
                             f"{len(self._robots)} robot(s) (body ids: {ids})") from None

    def set_frame(self, robot: int, frame: LedFrame) -> None:
        """Light a robot's tower with `frame` (rows top first)."""
        r = self._robot(robot, "set_frame")
        if not isinstance(frame, LedFrame):
            raise StateError(f"set_frame takes an LedFrame, got {type(frame).__name__}")
        r.frame = frame

    def set_dead_leds(self, robot: int, dead: np.ndarray) -> None:
        """Mark dead LEDs of a robot: (8, 3) bool, True = the LED stays dark."""
        r = self._robot(robot, "set_dead_leds")
        dead = np.asarray(dead, dtype=bool)
        if dead.shape != (N_ROWS, 3):
            raise StateError(f"set_dead_leds: mask must have shape (8, 3), got {dead.shape}")
        r.dead = dead.copy()

    def set_colour(self, body: int, colour: tuple[float, float, float], links: range | list[int] = range(0)) -> None:
        """Recolour a body's base (and the given links), RGB in [0, 1].

        Raises:
            StateError: `body` is not a body of this world, a link is not one of its links, or
                `colour` is not 3 numbers in [0, 1].
        """
        n_bodies = pb.getNumBodies(physicsClientId=self.client)
        if not is_integer(body) or not 0 <= body < n_bodies:
            raise StateError(f"set_colour: body {body!r} is not a body of this world (ids 0..{n_bodies - 1})")
        n_links = pb.getNumJoints(body, physicsClientId=self.client)
        links = tuple(links)
        for link in links:
            if not is_integer(link) or not 0 <= link < n_links:
                raise StateError(f"set_colour: link {link!r} is not a link of body {body} (links 0..{n_links - 1})")
        try:
            valid = len(colour) == 3 and all(is_real(v) and 0.0 <= v <= 1.0 for v in colour)
        except TypeError:  # no length: a number, None
            valid = False
        if not valid:
            raise StateError(f"set_colour: colour must be 3 numbers (R, G, B) in [0, 1], got {colour!r}")
        rgba = [*colour, 1.0]
        for link in (-1, *links):
            if body in self._colours:
                self._colours[body][link] = rgba
            if body not in self._hidden:
                pb.changeVisualShape(body, link, rgbaColor=rgba, physicsClientId=self.client)

    def set_config(self, config: RenderConfig) -> None:
        """Use another render configuration (cameras, effects); the arena stays as built."""
        if not isinstance(config, RenderConfig):
            raise ConfigError(f"set_config takes a RenderConfig, got {type(config).__name__}")
        self.config = config

    def set_lighting(self, lighting: Lighting) -> None:
        """Replace the scene's room light and wall gloss."""
        if not isinstance(lighting, Lighting):
            raise ConfigError(f"set_lighting takes a Lighting, got {type(lighting).__name__}")
        self.lighting = lighting

    def set_camera(self, robot: int, yaw_offset: float = 0.0, pitch: float = 0.0, hfov_deg: float = 60.0) -> None:
        """Aim a robot's camera: turret angle and tilt in radians (finite), horizontal field of view in degrees,
        in (0, 170)."""
        r = self._robot(robot, "set_camera")
        if not (is_real(yaw_offset) and is_real(pitch)):
            raise StateError(f"set_camera: yaw_offset and pitch must be finite, got ({yaw_offset!r}, {pitch!r})")
        if not is_real(hfov_deg) or not 0.0 < hfov_deg < MAX_HFOV_DEG:
            raise StateError(f"set_camera: hfov_deg must be in (0, {MAX_HFOV_DEG:g}), got {hfov_deg!r}")
        r.camera_yaw, r.camera_pitch, r.camera_hfov = float(yaw_offset), float(pitch), float(hfov_deg)

    def robot_camera(self, robot: int, lift: float = 0.0) -> Camera:
        """The camera on a robot's tower cap at the robot's current pose.

        Args:
            robot: robot body id.
            lift: extra height above the cap, metres (0 for the real mount).
        """
        r = self._robot(robot, "robot_camera")
        g = r.geometry
        yaw = r.yaw + r.camera_yaw
        reach = g.tower_radius_m + CAMERA_MOUNT_M
        eye = np.array([r.x + reach * math.cos(yaw), r.y + reach * math.sin(yaw), g.height_m + CAMERA_MOUNT_M + lift])
        c = self.config.camera
        return Camera(c.width, c.height, r.camera_hfov, look_pose(eye, yaw, r.camera_pitch), c.near_m, c.far_m)

    def overhead_camera(self, width: int = 640, height: int = 640) -> Camera:
        """A camera straight above the arena centre that sees the whole floor.

        Raises:
            ConfigError: `width` or `height` is not an integer in 1..8192.
        """
        check_image_size(width, height, "overhead_camera")
        a = self.arena
        hfov = 70.0
        half = max(a.width_m * width / height, a.depth_m) / 2.0 + a.wall_thickness_m
        fy_half = math.tan(math.radians(hfov) / 2.0) * height / width
        h = half / fy_half + a.wall_height_m
        pose = np.eye(4)
        pose[:3, 0] = [1.0, 0.0, 0.0]
        pose[:3, 1] = [0.0, -1.0, 0.0]
        pose[:3, 2] = [0.0, 0.0, -1.0]
        pose[:3, 3] = [0.0, 0.0, h]
        return Camera(width, height, hfov, pose, 0.05, h + 1.0)

    def tower_states(self) -> list[TowerState]:
        """Snapshots of the shown robots' towers."""
        return [
            TowerState(r.body, r.index, r.geometry, r.x, r.y, r.yaw, r.frame, r.dead.copy())
            for r in self._robots.values()
            if not r.hidden
        ]

    # ---- rendering ------------------------------------------------------------------

    def raw_render(self, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """pybullet's own image of `camera`: RGB uint8 (H, W, 3), depth metres, segmentation int32."""
        return self._raw_render(camera)[:3]

    def _raw_render(self, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """`raw_render` plus the CPU seconds `getCameraImage` itself took.

        pybullet's TinyRenderer renormalises a body's vertex normals in place each time it
        shades it (`Model::normal` calls `normalize()` on the stored normal), and some float
        normals flip between two values under that: a body's shading depends on how many
        renders it took part in. Bodies hidden with alpha 0 are skipped, so that count differs
        between bodies and with the process's history. Each image is therefore followed by a
        1×1 render of the same scene (same shadow flag: the shadow pass shades every body,
        hidden ones included): every body is shaded an even number of times per image, so its
        normals are back to their build-time values before the next one (~2 ms), and an image
        is the same whatever this process rendered before it.
        """
        light = self.lighting
        start = time.process_time()
        amb = 1.0 - light.diffuse
        _, _, rgba, depth, seg = pb.getCameraImage(
            camera.width,
            camera.height,
            camera.view_matrix(),
            camera.projection_matrix(),
            renderer=pb.ER_TINY_RENDERER,
            flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            lightDirection=list(light.direction),
            lightColor=[1.0, 1.0, 1.0],
            lightDistance=10.0,
            lightAmbientCoeff=amb,
            lightDiffuseCoeff=light.diffuse,
            lightSpecularCoeff=0.08,
            shadow=int(light.shadow),
            physicsClientId=self.client,
        )
        seconds = time.process_time() - start
        pb.getCameraImage(1, 1, renderer=pb.ER_TINY_RENDERER, shadow=int(light.shadow), physicsClientId=self.client)
        rgb = cv2.cvtColor(np.asarray(rgba, np.uint8).reshape(camera.height, camera.width, 4), cv2.COLOR_RGBA2RGB)
        depth = depth_from_buffer(np.asarray(depth).reshape(camera.height, camera.width), camera.near, camera.far)
        return rgb, depth, np.asarray(seg, np.int32).reshape(camera.height, camera.width), seconds

    def _radiance(
        self,
        camera: Camera,
        rgb: np.ndarray,
        depth: np.ndarray,
        seg: np.ndarray,
        states: list[TowerState],
        gain: float,
        boxes: Boxes | None = None,
    ) -> np.ndarray:
        light = kelvin_rgb(self.lighting.colour_temp_k) * np.float32(self.lighting.ambient)
        radiance = linearise(rgb, light)
        np.copyto(radiance, BACKGROUND * light, where=(seg < 0)[:, :, None])
        add_row_glow(radiance, camera, depth, seg, states, gain, boxes)
        add_led_spots(radiance, camera, depth, states, gain)
        return radiance

    def _mirror_walls(self, camera: Camera, boxes: Boxes, sizes: dict[tuple[int, int], int]) -> list[Wall]:
        """Walls worth a mirror render: glossy and big enough in view (and, if so configured,
        with some robot or rat mirrored onto them)."""
        if self.lighting.reflectance <= 0.0:
            return []
        min_px = max(self.config.reflection.min_wall_fraction * camera.width * camera.height, 1.0)
        in_view = [wall for wall in self.walls if sizes.get((wall.body, -1), 0) >= min_px]
        if not self.config.reflection.only_with_movers:
            return in_view
        centres = [(r.x, r.y, 0.1) for r in self._robots.values() if not r.hidden]
        centres += [pose for body, pose in self._rat_poses.items() if body not in self._hidden]
        if not centres:
            return []
        points = np.array(centres)
        chosen = []
        for wall in in_view:
            x0, y0, x1, y1 = boxes[(wall.body, -1)]
            dist = points @ wall.normal - wall.offset
            uv, z = camera.project(points - 2.0 * dist[:, None] * wall.normal)
            margin = 0.2 * camera.fx / np.maximum(z, 1e-3)
            hit = (
                (z > camera.near)
                & (uv[:, 0] + margin >= x0)
                & (uv[:, 0] - margin <= x1)
                & (uv[:, 1] + margin >= y0)
                & (uv[:, 1] - margin <= y1)
            )
            if hit.any():
                chosen.append(wall)
        return chosen

    def _mirror_pass(
        self, camera: Camera, radiance: np.ndarray, seg: np.ndarray, box: tuple[int, int, int, int],
        wall: Wall, states: list[TowerState], gain: float,
    ) -> Pass:  # fmt: skip
        """Render a wall's mirror view over the wall's pixels only and blend it in, in place.

        The mirrored camera renders just the columns and rows that flip onto the wall's box
        (padded for the blur of a rough finish), with the wall itself moved out of the way.
        """
        begin = time.process_time()
        h, w = seg.shape
        x0, y0, x1, y1 = box
        sigma = self.lighting.reflection_blur_px * w / REFERENCE_WIDTH
        pad = int(3 * sigma) + 1 if sigma >= 0.3 else 0
        px0, py0, px1, py1 = max(x0 - pad, 0), max(y0 - pad, 0), min(x1 + pad, w), min(y1 + pad, h)
        mirror = camera.mirrored(wall.normal, wall.offset)
        view = mirror.crop(w - px1, py0, w - px0, py1)
        pos, orn = pb.getBasePositionAndOrientation(wall.body, physicsClientId=self.client)
        pb.resetBasePositionAndOrientation(wall.body, [0, 0, PARKED_Z], orn, physicsClientId=self.client)
        m_rgb, m_depth, m_seg, seconds = self._raw_render(view)
        self.timings.mirror_s += seconds
        self.timings.mirror_renders += 1
        pb.resetBasePositionAndOrientation(wall.body, pos, orn, physicsClientId=self.client)
        m_rad = self._radiance(view, m_rgb, m_depth, m_seg, states, gain)[:, ::-1]
        if pad:
            m_rad = cv2.GaussianBlur(m_rad, (0, 0), sigma)
        inner = (slice(y0 - py0, y1 - py0), slice(x0 - px0, x1 - px0))
        m_seg, m_depth = m_seg[:, ::-1][inner], m_depth[:, ::-1][inner]
        on = (seg[y0:y1, x0:x1] == wall.body) & (m_seg >= 0)
        roi = radiance[y0:y1, x0:x1]
        roi[on] += np.float32(self.lighting.reflectance) * (m_rad[inner][on] - roi[on])
        pass_seg = np.full((h, w), -1, np.int32)
        pass_depth = np.full((h, w), -np.inf, np.float32)
        pass_seg[y0:y1, x0:x1] = np.where(on, m_seg, -1)
        pass_depth[y0:y1, x0:x1] = np.where(on, m_depth, -np.inf)
        self.timings.mirror_post_s += time.process_time() - begin - seconds
        return Pass(wall.body, mirror, pass_seg, pass_depth, box)

    def render(self, camera: Camera, rng: np.random.Generator, effects: FrameEffects | None = None) -> Render:
        """Render `camera` with LEDs, reflections and sensor effects.

        Args:
            camera: the camera to render.
            rng: generator for the frame's effect draws and sensor noise.
            effects: use these frame effects instead of drawing them.

        Returns:
            The `Render`; pass it to `annotate` for its ground truth.

        Raises:
            ConfigError: `camera` is not a `Camera` or `effects` not a `FrameEffects`.
            TypeError: `rng` is not a `numpy.random.Generator`.
        """
        if not isinstance(camera, Camera):
            raise ConfigError(f"render takes a Camera, got {type(camera).__name__}")
        if effects is not None and not isinstance(effects, FrameEffects):
            raise ConfigError(f"render: effects must be a FrameEffects or None, got {type(effects).__name__}")
        check_rng(rng)
        fx = effects if effects is not None else draw_frame_effects(self.config, self.lighting, camera.width, rng)
        states = self.tower_states()
        start = time.process_time()
        rgb, depth, seg, seconds = self._raw_render(camera)
        self.timings.raw_s += seconds
        boxes, sizes = label_boxes(seg)
        radiance = self._radiance(camera, rgb, depth, seg, states, fx.led_gain, boxes)
        passes = []
        for wall in self._mirror_walls(camera, boxes, sizes):
            passes.append(self._mirror_pass(camera, radiance, seg, boxes[(wall.body, -1)], wall, states, fx.led_gain))
        out = develop(radiance, fx, rng)
        self.timings.frames += 1
        self.timings.total_s += time.process_time() - start
        return Render(
            out,
            depth,
            seg,
            camera.intrinsics,
            camera.pose,
            camera,
            fx,
            self.lighting,
            tuple(states),
            tuple(passes),
            raw_rgb=rgb,
            labels=(boxes, sizes),
        )

    def annotate(self, render: Render) -> tuple[tuple[ObjectLabel, ...], tuple[TowerLabel, ...]]:
        """Ground truth of a render: (objects, towers) as `ObjectLabel`s and `TowerLabel`s."""
        return annotate(self, render)

    def close(self) -> None:
        """Disconnect the pybullet client (the world is unusable afterwards)."""
        if self.client >= 0:
            pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
