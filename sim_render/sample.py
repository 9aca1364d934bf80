"""One labelled random scene per seed: `render_sample(seed, config) -> Sample`.

Each process keeps one `World` per arena and reuses it: a sample repositions, recolours
and re-lights the bodies it needs and parks the rest, so nothing is rebuilt per image.
The result depends only on (seed, config): every draw comes from `default_rng(seed)`,
every body a sample shows is posed, coloured and lit by it, and every other one is hidden.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ledcomm.codec import encode, random_frame, random_message
from ledcomm.errors import ConfigError
from ledcomm.frame import N_ROWS
from ledcomm.values import is_integer
from sim_render.config import GEOMETRIES, RenderConfig, RobotGeometry
from sim_render.effects import draw_lighting, uniform
from sim_render.labels import NOT_VISIBLE_LABEL, ObjectLabel, TowerLabel
from sim_render.world import SHELL_COLOURS, World

__all__ = ["NOT_VISIBLE_LABEL", "ObjectLabel", "Sample", "TowerLabel", "render_sample", "shared_world"]

_BUILD_SEED = 20240611
"""Seed of the build-time draws (grain stack shapes): fixed, so worlds match across processes."""

_MAX_WORLDS = 2
_WORLDS: dict[tuple, _Pool] = {}


@dataclass(frozen=True)
class Sample:
    """One rendered, labelled image.

    Attributes:
        image: uint8 (H, W, 3) RGB.
        objects: every visible object, direct and reflected (reflected ones are for metrics only).
        towers: every tower with a visible row, direct and reflected.
        conditions: the frame-level draws (ambient, exposure, blur_px, noise, jpeg_quality,
            reflectance, reflection, ...).
        seed: the seed that made it.
    """

    image: np.ndarray = field(repr=False)
    objects: tuple[ObjectLabel, ...]
    towers: tuple[TowerLabel, ...]
    conditions: dict[str, Any]
    seed: int = 0

    def __post_init__(self) -> None:
        img = self.image
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise ConfigError(f"Sample.image must be uint8 (H, W, 3), got {getattr(img, 'shape', img)!r}")
        if not all(isinstance(o, ObjectLabel) for o in self.objects):
            raise ConfigError("Sample.objects must hold ObjectLabel items")
        if not all(isinstance(t, TowerLabel) for t in self.towers):
            raise ConfigError("Sample.towers must hold TowerLabel items")
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "towers", tuple(self.towers))

    def to_json(self) -> dict[str, Any]:
        """Labels and conditions as plain JSON (the image is not included)."""
        h, w = self.image.shape[:2]
        return {
            "seed": self.seed,
            "width": w,
            "height": h,
            "objects": [o.to_json() for o in self.objects],
            "towers": [t.to_json() for t in self.towers],
            "conditions": dict(self.conditions),
        }


@dataclass
class _Pool:
    world: World
    robots: dict[str, list[int]]
    rats: list[int]


def shared_world(config: RenderConfig) -> World:
    """This process's reusable world for `config`'s arena and robot presets (built on first use)."""
    return _pool(config).world


def _pool(config: RenderConfig) -> _Pool:
    key = (config.arena, config.scene.geometries)
    pool = _WORLDS.get(key)
    if pool is None:
        while len(_WORLDS) >= _MAX_WORLDS:
            _WORLDS.pop(next(iter(_WORLDS))).world.close()
        world = World(config.arena, config, np.random.default_rng(_BUILD_SEED))
        robots = {
            name: [world.add_robot(GEOMETRIES[name]) for _ in range(config.arena.max_robots + 1)]
            for name in config.scene.geometries
        }
        rats = [world.add_rat() for _ in range(config.arena.max_rats)]
        pool = _Pool(world, robots, rats)
        _WORLDS[key] = pool
    pool.world.set_config(config)
    return pool


def _draw_count(rng: np.random.Generator, span: tuple[int, int], cap: int) -> int:
    return min(int(rng.integers(span[0], span[1] + 1)), cap)


class _Placer:
    """Rejection sampling of non-overlapping discs inside the arena."""

    def __init__(self, world: World) -> None:
        a = world.arena
        self.hw, self.hd = a.width_m / 2.0, a.depth_m / 2.0
        self.discs: list[tuple[float, float, float]] = list(world.obstacles)

    def free(self, x: float, y: float, r: float) -> bool:
        if abs(x) > self.hw - r - 0.01 or abs(y) > self.hd - r - 0.01:
            return False
        return all(math.hypot(x - ox, y - oy) >= r + orad + 0.005 for ox, oy, orad in self.discs)

    def random(self, rng: np.random.Generator, r: float, tries: int = 40) -> tuple[float, float] | None:
        for _ in range(tries):
            x = float(rng.uniform(-self.hw + r, self.hw - r))
            y = float(rng.uniform(-self.hd + r, self.hd - r))
            if self.free(x, y, r):
                return x, y
        return None

    def add(self, x: float, y: float, r: float) -> None:
        self.discs.append((x, y, r))


def _show_robot(world: World, body: int, x: float, y: float, config: RenderConfig, rng: np.random.Generator) -> None:
    world.set_pose(body, x, y, float(rng.uniform(-math.pi, math.pi)))
    scene = config.scene
    if rng.random() < scene.p_message:
        frame = encode(random_message(rng))
    else:
        frame = random_frame(rng, p_off=scene.p_off_row)
    world.set_frame(body, frame)
    world.set_dead_leds(body, rng.random((N_ROWS, 3)) < scene.p_dead_led)
    world.set_colour(body, SHELL_COLOURS[int(rng.integers(len(SHELL_COLOURS)))])


def render_sample(seed: int, config: RenderConfig) -> Sample:
    """Render one random labelled scene.

    The scene: room light and wall gloss, grain stacks and chargers placed, a camera robot
    (or the overhead camera), robots placed in its view at log-uniform distances over
    `scene.target_distance_m` and bearings across (and just past) its field of view, some
    right behind others (occlusion), more robots and rats around, towers showing valid
    messages or raw frames with off rows, some dead LEDs, and per-frame sensor effects.

    Args:
        seed: an integer >= 0 (numpy's too); the sample is a pure function of (seed, config),
            whatever this process rendered before (see `World._raw_render`).
        config: the render configuration.

    Returns:
        The `Sample`.

    Raises:
        ConfigError: `seed` is not an integer >= 0 (a float such as 1.7 would be read as another
            seed), or `config` is not a `RenderConfig`.
    """
    if not isinstance(config, RenderConfig):
        raise ConfigError(f"render_sample takes a RenderConfig, got {type(config).__name__}")
    if not is_integer(seed) or seed < 0:
        raise ConfigError(f"render_sample: seed={seed!r} must be an integer >= 0")
    rng = np.random.default_rng(int(seed))
    pool = _pool(config)
    world = pool.world
    scene, cam_cfg = config.scene, config.camera
    world.set_lighting(draw_lighting(config, rng))
    world.place_static(rng, _draw_count(rng, scene.n_grain, config.arena.max_grain))
    # Bodies of the previous sample stay where they are until the end, when whatever this
    # sample did not show is hidden: a body shown twice in a row is not hidden and re-shown.
    shown: set[int] = set()
    free = {name: list(bodies) for name, bodies in pool.robots.items()}
    names = scene.geometries

    def take(name: str) -> tuple[int, RobotGeometry]:
        body = free[name].pop()
        shown.add(body)
        return body, GEOMETRIES[name]

    placer = _Placer(world)
    overhead = bool(rng.random() < scene.p_overhead)
    cam_body, cam_geo = take(names[int(rng.integers(len(names)))])
    spot = placer.random(rng, cam_geo.body_radius_m) or (0.0, 0.0)
    placer.add(*spot, cam_geo.body_radius_m)
    _show_robot(world, cam_body, *spot, config, rng)
    to_centre = math.atan2(-spot[1], -spot[0])
    cam_yaw = to_centre + float(rng.uniform(-0.65, 0.65)) * math.pi
    world.set_pose(cam_body, spot[0], spot[1], cam_yaw)
    hfov = uniform(rng, cam_cfg.hfov_deg)
    world.set_camera(
        cam_body,
        yaw_offset=math.radians(uniform(rng, cam_cfg.yaw_offset_deg)),
        pitch=math.radians(uniform(rng, cam_cfg.pitch_deg)),
        hfov_deg=hfov,
    )
    lift = uniform(rng, scene.camera_height_m)
    camera = world.robot_camera(cam_body, lift=lift)
    if overhead:
        camera = world.overhead_camera(cam_cfg.width, cam_cfg.height)
    eye, heading = camera.position, math.atan2(camera.pose[1, 2], camera.pose[0, 2])

    n_robots = _draw_count(rng, scene.n_robots, config.arena.max_robots)
    n_in_view = min(_draw_count(rng, scene.n_in_view, n_robots), n_robots)
    log_lo, log_hi = (math.log(v) for v in scene.target_distance_m)
    half_fov = math.radians(hfov) / 2.0
    bearings: list[float] = []
    shown_in_view = 0
    for i in range(n_robots):
        body, geo = take(names[int(rng.integers(len(names)))])
        r = geo.body_radius_m
        place = None
        if i < n_in_view and not overhead:
            dist = math.exp(rng.uniform(log_lo, log_hi))
            if bearings and rng.random() < 0.25:
                bearing = bearings[int(rng.integers(len(bearings)))] + float(rng.normal(0.0, 0.04))
            else:
                bearing = float(rng.uniform(-1.1, 1.1)) * half_fov
            dz = geo.body_height_m + geo.tower_height_m / 2.0 - eye[2]
            horiz = math.sqrt(max(dist * dist - dz * dz, 1e-4))
            angle = heading - bearing
            while horiz < 12.0 and place is None:
                x, y = eye[0] + horiz * math.cos(angle), eye[1] + horiz * math.sin(angle)
                if placer.free(x, y, r):
                    place = (x, y)
                elif abs(x) > placer.hw or abs(y) > placer.hd:
                    break
                horiz += 0.01 + 0.05 * horiz
            if place is not None:
                bearings.append(bearing)
                shown_in_view += 1
        if place is None:
            place = placer.random(rng, r)
        if place is None:
            shown.discard(body)
            continue
        placer.add(*place, r)
        _show_robot(world, body, *place, config, rng)

    for rat in pool.rats[: _draw_count(rng, scene.n_rats, len(pool.rats))]:
        place = None
        if not overhead and rng.random() < 0.5:
            d = float(rng.uniform(0.3, 2.5))
            a = heading + float(rng.uniform(-1.0, 1.0)) * half_fov
            x, y = eye[0] + d * math.cos(a), eye[1] + d * math.sin(a)
            place = (x, y) if placer.free(x, y, 0.09) else None
        place = place or placer.random(rng, 0.09)
        if place is not None:
            placer.add(*place, 0.09)
            world.set_pose(rat, *place, float(rng.uniform(-math.pi, math.pi)))
            shown.add(rat)
    for body in (*(b for bodies in pool.robots.values() for b in bodies), *pool.rats):
        if body not in shown:
            world.hide(body)

    render = world.render(camera, rng)
    objects, towers = world.annotate(render)
    conditions = {
        **render.conditions,
        "overhead": overhead,
        "n_robots": n_robots,
        "n_in_view": shown_in_view,
        "hfov_deg": camera.hfov_deg,
        "camera_height_m": float(eye[2]),
    }
    return Sample(render.rgb, objects, towers, conditions, int(seed))
