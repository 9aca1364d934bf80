"""Perception stand-ins of the `oracle` and `channel` modes, and the grain colour reader.

Both modes share one geometric visibility test: a thing is in view when it lies within
the camera's range and field of view and the ray from the camera to its centre passes no
other body (robots, rats, grain stacks). `oracle` then reports ground truth: exact
bearings and distances, every tower read right. `channel` adds range and bearing noise
and reads each tower through a `ChannelModel` (detection, correct / detected-wrong /
undetected-wrong, corrupted frames), then decodes what it read with `ledcomm.decode`.

Grain colour is read geometrically in every mode (the detectors find grain stacks but do
not grade their colour): within `COLOUR_RANGE_M` a plain anomaly reads 1; a subtle one or
a false alarm reads 0.5 ("cannot tell") unless the camera is within `inspect_m` of the
stack's surface, where it reads the truth (1 or 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from detectors.types import Observation
from firmware.percept import GrainReading, Percept
from ledcomm.channel import ChannelModel, Conditions, Outcome
from ledcomm.codec import decode, encode
from ledcomm.errors import DecodeError
from ledcomm.frame import LedFrame
from ledcomm.message import Message
from swarm.config import ANOMALY_KINDS
from swarm.world import NO_ANOMALY, World2D

COLOUR_RANGE_M = 1.2
"""Farthest a camera can judge a grain stack's colour, metres (surface distance)."""

KINDS = ("robot", "rat", "grain", "charger")


@dataclass
class ReadStats:
    """Tower reads of one perception call: (observer, shown, read) for every robot in view with a lit tower."""

    reads: list[tuple[int, Message, Message | None, str | None]]


def visible_table(world: World2D, fov_deg: float, range_m: float) -> list[list[tuple[str, int, float, float, float]]]:
    """What each robot's camera can see.

    Returns:
        per robot, a list of (kind, index, bearing_rad, distance_m, occlusion) for the
        things in view; dead robots see nothing.
    """
    c = world.config
    n = len(world.robot_pos)
    act = np.flatnonzero(world.rat_active)
    targets = [("robot", i, world.robot_pos[i], c.robot_radius_m) for i in range(n)]
    targets += [("rat", int(i), world.rat_pos[i], c.rat.radius_m) for i in act]
    targets += [("grain", i, world.grain[i, :2], world.grain[i, 2]) for i in range(len(world.grain))]
    targets += [("charger", i, world.chargers[i], c.charger_radius_m) for i in range(len(world.chargers))]
    if not targets:
        return [[] for _ in range(n)]
    tpos = np.array([t[2] for t in targets], dtype=float)
    trad = np.array([t[3] for t in targets], dtype=float)
    blocks = np.array([t[0] != "charger" for t in targets])  # chargers are floor pads
    half_fov = math.radians(fov_deg) / 2
    out: list[list[tuple[str, int, float, float, float]]] = []
    for i in range(n):
        if not world.alive[i]:
            out.append([])
            continue
        eye = world.robot_pos[i]
        rel = tpos - eye
        dist = np.hypot(rel[:, 0], rel[:, 1])
        bearing = (np.arctan2(rel[:, 1], rel[:, 0]) - world.robot_yaw[i] + np.pi) % (2 * np.pi) - np.pi
        cand = (dist <= range_m) & (np.abs(bearing) <= half_fov) & (dist > 1e-6)
        cand[i] = False  # itself
        idx = np.flatnonzero(cand)
        if len(idx) == 0:
            out.append([])
            continue
        # occlusion: distance from every blocker's centre to each ray, blockers in front only
        occ_idx = np.flatnonzero(blocks & (np.arange(len(targets)) != i))
        u = rel[idx] / dist[idx, None]  # (K, 2) ray directions
        b = rel[occ_idx]  # (L, 2) blockers relative to the eye
        along = u @ b.T  # (K, L)
        perp = np.abs(u[:, 0:1] * b[None, :, 1] - u[:, 1:2] * b[None, :, 0])
        in_front = (along > 0) & (along < dist[idx, None] - trad[idx, None])
        not_self = occ_idx[None, :] != idx[:, None]
        cover = np.clip((trad[occ_idx][None, :] - perp + trad[idx, None]) / (2 * trad[idx, None]), 0, 1)
        cover = np.where(in_front & not_self, cover, 0.0).max(axis=1) if len(occ_idx) else np.zeros(len(idx))
        seen = []
        for k, j in enumerate(idx):
            if cover[k] >= 0.5:
                continue  # more than half hidden: not seen
            kind, index = targets[j][0], targets[j][1]
            surface = dist[j] - (trad[j] if kind == "grain" else 0.0)
            seen.append((kind, int(index), float(bearing[j]), float(max(surface, 1e-3)), float(cover[k])))
        out.append(seen)
    return out


def grain_reading(world: World2D, stack: int, bearing: float, surface_m: float, inspect_m: float) -> GrainReading:
    """The colour reading of one grain stack in view (see the module docstring)."""
    kind = int(world.anomaly[stack])
    if kind == NO_ANOMALY or surface_m > COLOUR_RANGE_M:
        value = 0.0
    elif ANOMALY_KINDS[kind] == "certain":
        value = 1.0
    elif surface_m <= inspect_m:
        value = 1.0 if ANOMALY_KINDS[kind] == "subtle" else 0.0
    else:
        value = 0.5
    return GrainReading(bearing, surface_m, value)


class GeometricPerception:
    """`oracle` and `channel` perception for every robot at once.

    Args:
        world: the world it looks at.
        mode: "oracle" or "channel".
        inspect_m: surface distance within which grain colour is read for certain.
        channel: the channel model (`channel` mode only).
    """

    def __init__(self, world: World2D, mode: str, inspect_m: float, channel: ChannelModel | None = None) -> None:
        self.world = world
        self.mode = mode
        self.inspect_m = inspect_m
        self.channel = channel

    def perceive(
        self, shown: list[Message | None], neutralised: set[int], rng: np.random.Generator
    ) -> tuple[list[Percept], ReadStats]:
        """Percepts of all robots.

        Args:
            shown: each robot's tower message (None when dark).
            neutralised: robots that caught a rat since the last frame.
            rng: range / bearing noise and channel draws (`channel` mode).
        """
        w, c = self.world, self.world.config
        table = visible_table(w, c.fov_deg, c.range_m)
        stats = ReadStats([])
        percepts = []
        noisy = self.mode == "channel"
        for i, seen in enumerate(table):
            obs, grain = [], []
            for kind, j, bearing, dist, occ in seen:
                if noisy:
                    dist = max(1e-3, dist * (1.0 + 0.05 * rng.standard_normal()))
                    bearing = float((bearing + math.radians(1.0) * rng.standard_normal() + math.pi) % (2 * math.pi)
                                    - math.pi)
                if kind == "grain":
                    grain.append(grain_reading(w, j, bearing, dist, self.inspect_m))
                    obs.append(Observation("grain", bearing, max(dist, 1e-3)))
                elif kind == "robot":
                    obs.append(self._robot(i, j, bearing, dist, occ, shown[j], stats, rng))
                else:
                    obs.append(Observation(kind, bearing, dist))
            percepts.append(Percept(tuple(obs), tuple(grain), i in neutralised))
        return percepts, stats

    def _robot(self, i, j, bearing, dist, occ, message, stats: ReadStats, rng) -> Observation:
        if message is None:  # dark tower
            return Observation("robot", bearing, dist, track_id=j, decode_error="tower dark")
        frame: LedFrame | None = encode(message)
        if self.mode == "channel":
            w = self.world
            elevation = math.degrees(math.atan2(w.config.tower_height_m - w.config.camera_height_m, dist))
            x, y = w.robot_pos[j]
            near_wall = min(x, y, w.config.width_m - x, w.config.height_m - y) < 0.4
            cond = Conditions(
                distance_m=dist,
                bearing_deg=math.degrees(bearing),
                elevation_deg=max(-90.0, min(90.0, elevation)),
                ambient=w.config.ambient,
                occlusion=min(1.0, occ),
                reflection=1.0 if near_wall else 0.0,
            )
            sample = self.channel.sample(cond, frame, rng)
            if sample.outcome == Outcome.MISSED:
                stats.reads.append((i, message, None, "tower not detected"))
                return Observation("robot", bearing, dist, track_id=j, decode_error="tower not detected")
            frame = sample.frame
        try:
            read = decode(frame)
        except DecodeError as err:
            stats.reads.append((i, message, None, str(err)))
            return Observation("robot", bearing, dist, frame=frame, decode_error=str(err), track_id=j)
        stats.reads.append((i, message, read, None))
        return Observation("robot", bearing, dist, message=read, frame=frame, track_id=j)
