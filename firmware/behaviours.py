"""Behaviour controllers: where to go, and the wheel speeds that get there without hitting anything.

Pure functions over the robot's pose and what it knows of its surroundings; the runtime
picks the behaviour, these turn it into wheel speeds. Collision avoidance is a repulsive
field from walls and from every obstacle circle (grain, robots, chargers) added to the
pull towards the goal.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import StrEnum

import numpy as np

from firmware.config import ArenaMap, RuntimeConfig, Zone


class Behaviour(StrEnum):
    """What a robot is doing; also logged in every tick record."""

    PATROL = "patrol"
    SEARCH = "search"
    CHASE = "chase"
    ENCIRCLE = "encircle"
    HELP = "help"
    HANDOVER = "handover"
    RECHARGE = "recharge"
    VERIFY_GRAIN = "verify_grain"
    EXCHANGE_ZONES = "exchange_zones"
    WAIT = "wait"
    DEAD = "dead"


def wrap(angle):
    """Angle in radians (a float or a numpy array of them) wrapped to [-π, π); numpy's float `%` is
    Python's, bit for bit (`swarm.world._wrap` is the compiled twin)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def patrol_waypoints(zone: Zone, arena: ArenaMap, inset_m: float) -> list[tuple[float, float]]:
    """A loop around the inside of `zone`, `inset_m` from its edges (and from the walls).

    Returns:
        4 corner waypoints, counter-clockwise, metres. A zone narrower than twice the inset
        collapses to its centre line.
    """
    def clamp(lo: float, hi: float) -> tuple[float, float]:
        a, b = lo + inset_m, hi - inset_m
        return (a, b) if a < b else ((lo + hi) / 2, (lo + hi) / 2)

    x0, x1 = clamp(max(zone.x0, 0.0), min(zone.x1, arena.width_m))
    y0, y1 = clamp(max(zone.y0, 0.0), min(zone.y1, arena.height_m))
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def encircle_point(
    rat: tuple[float, float], partner: tuple[float, float] | None, me: tuple[float, float], stand_off_m: float
) -> tuple[float, float]:
    """Where to stand to encircle a rat: opposite the partner, or on my own side if alone."""
    if partner is None:
        away = np.subtract(me, rat)
    else:
        away = np.subtract(rat, partner)
    norm = float(np.hypot(*away))
    if norm < 1e-9:
        away, norm = np.array([1.0, 0.0]), 1.0
    return (rat[0] + away[0] / norm * stand_off_m, rat[1] + away[1] / norm * stand_off_m)


def wheel_speeds(
    pose: tuple[float, float, float],
    goal: tuple[float, float] | None,
    obstacles: Sequence[tuple[float, float, float]] | np.ndarray,
    arena: ArenaMap,
    config: RuntimeConfig,
    *,
    speed: float = 1.0,
    arrive_m: float = 0.05,
) -> tuple[float, float]:
    """Wheel speeds that steer towards `goal` while keeping clear of walls and obstacles.

    Args:
        pose: (x, y, yaw) in metres / radians.
        goal: target point, metres; None stops (turning away from anything too close).
        obstacles: K circles (x, y, radius) in metres to keep clear of: (x, y, r) tuples or a (K, 3) array.
        arena: the map (walls are its sides).
        config: runtime settings (radius, clearance, top speed, wheel base).
        speed: fraction of the top speed, in [0, 1].
        arrive_m: within this distance of the goal the robot stops.

    Returns:
        (left, right) wheel speeds, metres per second, each within ± top speed.
    """
    x, y, yaw = pose
    # plain floats: a handful of obstacles per tick, where numpy's per-call cost would dominate
    px = py = 0.0
    dist_goal = 0.0
    if goal is not None:
        gx, gy = goal[0] - x, goal[1] - y
        dist_goal = math.hypot(gx, gy)
        if dist_goal > arrive_m:
            px, py = gx / dist_goal, gy / dist_goal
    r = config.radius_m
    band = config.clearance_m + 0.15  # repulsion starts this far from a surface
    qx = qy = 0.0
    for gap, nx, ny in ((x - r, 1.0, 0.0), (arena.width_m - x - r, -1.0, 0.0), (y - r, 0.0, 1.0),
                        (arena.height_m - y - r, 0.0, -1.0)):
        if gap < band:
            w = (1.0 - max(gap, 0.0) / band) * 1.5
            qx, qy = qx + nx * w, qy + ny * w
    tx, ty = -py, px  # tangent: slide round an obstacle in the way instead of stalling in front of it
    if isinstance(obstacles, np.ndarray):
        obstacles = obstacles.reshape(-1, 3).tolist()
    for ox, oy, orad in obstacles:
        dx, dy = ox - x, oy - y
        centre = math.hypot(dx, dy)
        gap = centre - orad - r
        if gap >= band or centre <= 1e-9:
            continue
        w = 1.0 - max(gap, 0.0) / band
        ax, ay = -dx / centre, -dy / centre
        qx, qy = qx + ax * w * 1.5, qy + ay * w * 1.5
        if goal is not None and dist_goal > arrive_m and -(ax * px + ay * py) > 0.3:
            side = 1.0 if (tx * -ax + ty * -ay) < 0 else -1.0
            qx, qy = qx + tx * side * w, qy + ty * side * w
    hx, hy = px + qx, py + qy
    norm = math.hypot(hx, hy)
    if norm < 1e-6:
        return (0.0, 0.0)
    err = wrap(math.atan2(hy, hx) - yaw)
    v_max = config.max_speed_mps * speed
    slow = min(1.0, dist_goal / 0.3) if goal is not None else 0.5
    v = v_max * max(0.0, math.cos(err)) * max(slow, 0.3) * min(1.0, norm)
    omega = 3.0 * err
    half = 0.5 * config.wheel_base_m
    left, right = v - omega * half, v + omega * half
    top = config.max_speed_mps
    scale = max(1.0, abs(left) / top, abs(right) / top)
    return (left / scale, right / scale)
