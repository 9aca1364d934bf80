"""Behaviour controllers: where to go, and the wheel speeds that get there without hitting anything.

Pure functions over the robot's pose and what it knows of its surroundings; the runtime
picks the behaviour, these turn it into wheel speeds. Collision avoidance is a repulsive
field from walls and from every obstacle circle (grain, robots, chargers) added to the
pull towards the goal.
"""

from __future__ import annotations

import math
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


def wrap(angle: float) -> float:
    """Angle wrapped to [-π, π)."""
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
    obstacles: np.ndarray,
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
        obstacles: (K, 3) circles (x, y, radius) in metres to keep clear of.
        arena: the map (walls are its sides).
        config: runtime settings (radius, clearance, top speed, wheel base).
        speed: fraction of the top speed, in [0, 1].
        arrive_m: within this distance of the goal the robot stops.

    Returns:
        (left, right) wheel speeds, metres per second, each within ± top speed.
    """
    x, y, yaw = pose
    pull = np.zeros(2)
    dist_goal = 0.0
    if goal is not None:
        delta = np.array([goal[0] - x, goal[1] - y])
        dist_goal = float(np.hypot(*delta))
        if dist_goal > arrive_m:
            pull = delta / dist_goal
    push = np.zeros(2)
    reach = config.radius_m + config.clearance_m + 0.15  # repulsion starts this far from a surface
    # walls: distance from the body surface to each side
    for gap, normal in (
        (x - config.radius_m, (1.0, 0.0)),
        (arena.width_m - x - config.radius_m, (-1.0, 0.0)),
        (y - config.radius_m, (0.0, 1.0)),
        (arena.height_m - y - config.radius_m, (0.0, -1.0)),
    ):
        if gap < reach - config.radius_m:
            push += np.asarray(normal) * (1.0 - max(gap, 0.0) / (reach - config.radius_m)) * 1.5
    if len(obstacles):
        d = obstacles[:, :2] - (x, y)
        centre = np.hypot(d[:, 0], d[:, 1])
        gap = centre - obstacles[:, 2] - config.radius_m
        close = (gap < reach - config.radius_m) & (centre > 1e-9)
        if close.any():
            w = 1.0 - np.maximum(gap[close], 0.0) / (reach - config.radius_m)
            away = -d[close] / centre[close, None]
            push += (away * (w * 1.5)[:, None]).sum(axis=0)
            # slide round an obstacle in the way instead of stalling in front of it
            if goal is not None and dist_goal > arrive_m:
                tangent = np.array([-pull[1], pull[0]])
                for a, ww in zip(away, w, strict=True):
                    if float(np.dot(-a, pull)) > 0.3:
                        side = 1.0 if float(np.dot(tangent, -a)) < 0 else -1.0
                        push += tangent * side * ww
    heading = pull + push
    norm = float(np.hypot(*heading))
    if norm < 1e-6:
        return (0.0, 0.0)
    want = math.atan2(heading[1], heading[0])
    err = wrap(want - yaw)
    v_max = config.max_speed_mps * speed
    slow = min(1.0, dist_goal / 0.3) if goal is not None else 0.5
    v = v_max * max(0.0, math.cos(err)) * max(slow, 0.3 if norm > 0 else 0.0) * min(1.0, norm)
    omega = 3.0 * err
    half = 0.5 * config.wheel_base_m
    left, right = v - omega * half, v + omega * half
    top = config.max_speed_mps
    scale = max(1.0, abs(left) / top, abs(right) / top)
    return (left / scale, right / scale)
