"""Perception stand-ins of the `oracle` and `channel` modes, and the grain colour reader.

Both modes share one geometric visibility test: a thing is in view when it lies within
the camera's range and field of view and the ray from the camera to its centre passes no
other body (robots, rats, grain stacks). In an episode, `channel` mode applies it to the
views camera mode renders (one 60° turret direction a frame, `swarm.views`); `oracle` to
the whole `fov_deg` every frame. `oracle` then reports ground truth: exact
bearings and distances, every rat within `rat_range_m`, every tower read right. `channel`
adds range and bearing noise, spots each rat in view with the probability a
`swarm.sightings.RatSightings` table gives at its distance and bearing (measured in camera
mode: the detector's misses, its reach and the camera's blind zone below its picture), and reads each
tower through a `ChannelModel` (detection, correct / detected-wrong / undetected-wrong,
corrupted frames), then decodes what it read with `ledcomm.decode`.

Grain colour is read geometrically in every mode (the detectors find grain stacks but do
not grade their colour): within `COLOUR_RANGE_M` a plain anomaly reads 1; a subtle one or
a false alarm reads 0.5 ("cannot tell") unless the camera is within `inspect_m` of the
stack's surface, where it reads the truth (1 or 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np

from detectors.types import Observation
from firmware.behaviours import wrap
from firmware.percept import GrainReading, Percept
from ledcomm.channel import ChannelModel, Outcome
from ledcomm.codec import decode, encode
from ledcomm.errors import ConfigError, DecodeError
from ledcomm.frame import LedFrame
from ledcomm.message import Message
from swarm.config import ANOMALY_KINDS
from swarm.scene import HFOV_DEG
from swarm.sightings import RatSightings
from swarm.views import ViewSchedule
from swarm.world import NO_ANOMALY, World2D

COLOUR_RANGE_M = 1.2
"""Farthest a camera can judge a grain stack's colour, metres (surface distance)."""

KINDS = ("robot", "rat", "grain", "charger")
ROBOT, RAT, GRAIN, CHARGER = range(len(KINDS))

MISSED = "tower not detected"
"""The read error of a lit tower in view that perception did not find (counted as `towers_missed`)."""


@dataclass
class ReadStats:
    """What one perception call saw, for the episode's metrics.

    Attributes:
        reads: (observer, shown, read, error) for every robot in view with a lit tower; `read`
            is None when the tower failed to decode (`error` says why) or was not found (`error` is `MISSED`).
        rats: (observer, rat, distance_m, bearing_rad from the camera's axis, estimated distance_m or None
            when not spotted) for every rat in view (`swarm.sightings`).
        rats_unmatched: rat detections that matched no rat in view.
    """

    reads: list[tuple[int, Message, Message | None, str | None]]
    rats: list[tuple[int, int, float, float, float | None]] = field(default_factory=list)
    rats_unmatched: int = 0


class Visible(NamedTuple):
    """Every (robot, thing) pair in view, as arrays in (robot, thing) order (`visible_pairs`).

    Attributes:
        eye: int (P,), the robot that sees it.
        kind: int (P,), the thing's kind, an index into `KINDS`.
        index: int (P,), the thing's index among its kind.
        bearing: float (P,), rad from the camera's axis.
        distance: float (P,), metres, at least 1e-3 (to the surface for grain stacks).
        occlusion: float (P,), the share of it hidden, below 0.5.
    """

    eye: np.ndarray
    kind: np.ndarray
    index: np.ndarray
    bearing: np.ndarray
    distance: np.ndarray
    occlusion: np.ndarray


def visible_pairs(world: World2D, fov_deg: float, range_m: float, rat_range_m: float | None = None,
                  heading: np.ndarray | None = None, kinds: Sequence[str] = KINDS) -> Visible:
    """What each robot's camera can see (all observers at once, in a compiled loop), as arrays.

    Rats are seen up to `rat_range_m` (default: `range_m`), everything else up to `range_m`.
    `heading` (N,) is where each camera looks, rad in the world frame (default: the robots'
    yaw); bearings are relative to it. Only things of `kinds` are listed (all of them hide
    what is behind them all the same). Dead robots see nothing.

    Raises:
        ConfigError: `heading` is not (N,).
    """
    c = world.config
    n = len(world.robot_pos)
    yaw = world.robot_yaw if heading is None else np.asarray(heading, dtype=float)
    if yaw.shape != (n,):  # the compiled table does not check its indices
        raise ConfigError(f"heading: shape {yaw.shape}, expected ({n},)")
    eye, kind, index, bearing, surface, cover = _in_view(
        world.robot_pos, yaw, world.alive, world.rat_pos, world.rat_active, world.grain, world.chargers,
        np.array([c.robot_radius_m, c.rat.radius_m, c.charger_radius_m]),
        np.array([range_m, range_m if rat_range_m is None else rat_range_m]),
        np.array([k in kinds for k in KINDS]), math.radians(fov_deg) / 2)
    return Visible(eye, kind, index, bearing, np.maximum(surface, 1e-3), cover)


def visible_table(world: World2D, fov_deg: float, range_m: float, rat_range_m: float | None = None,
                  heading: np.ndarray | None = None,
                  kinds: Sequence[str] = KINDS) -> list[list[tuple[str, int, float, float, float]]]:
    """`visible_pairs` as one list a robot.

    Returns:
        per robot, a list of (kind, index, bearing_rad, distance_m, occlusion) for the
        things in view (distance to the surface for grain stacks); dead robots see nothing.

    Raises:
        ConfigError: `heading` is not (N,).
    """
    seen = visible_pairs(world, fov_deg, range_m, rat_range_m, heading, kinds)
    out: list[list[tuple[str, int, float, float, float]]] = [[] for _ in range(len(world.robot_pos))]
    for i, k, j, b, d, o in zip(*(col.tolist() for col in seen), strict=True):
        out[i].append((KINDS[k], j, b, d, o))
    return out


_I1, _F1, _F2, _B1 = numba.int64[:], numba.float64[:], numba.float64[:, :], numba.boolean[:]  # any layout


@numba.njit(numba.types.Tuple((_I1, _I1, _I1, _F1, _F1, _F1))(
    _F2, _F1, _B1, _F2, _B1, _F2, _F2, _F1, _F1, _B1, numba.float64), cache=True)  # compiled (or loaded) on import
def _in_view(robot_pos, yaw, alive, rat_pos, rat_active, grain, chargers, radius, reach_m, wanted_kind, half_fov):
    """Every (eye, wanted target) pair in view, compiled: in range and field of view, less than half covered.

    The targets are the robots (the eyes, looking along `yaw`), the active rats, the grain stacks
    (x, y, radius) and the chargers, in that order; `radius` holds the robots', rats' and chargers'
    radii, `reach_m` the range of everything but rats and that of rats, `wanted_kind` which of
    `KINDS` to list. Robots, rats and stacks cover the part of a target they overlap seen along
    the ray from the eye, when they stand between the two (chargers are floor pads). Returns
    (eye, kind in `KINDS`, index among its kind, bearing, surface distance, cover) arrays, in
    (eye, target) order.
    """
    n, g_n, c_n = len(robot_pos), len(grain), len(chargers)
    rats = np.flatnonzero(rat_active)
    n_block = n + len(rats) + g_n
    t_n = n_block + c_n
    tpos, trad, reach = np.empty((t_n, 2)), np.empty(t_n), np.full(t_n, reach_m[0])
    kinds, index = np.empty(t_n, np.int64), np.empty(t_n, np.int64)
    for j in range(t_n):
        if j < n:
            tpos[j], trad[j], kinds[j], index[j] = robot_pos[j], radius[0], ROBOT, j
        elif j < n + len(rats):
            r = rats[j - n]
            tpos[j], trad[j], reach[j], kinds[j], index[j] = rat_pos[r], radius[1], reach_m[1], RAT, r
        elif j < n_block:
            q = j - n - len(rats)
            tpos[j], trad[j], kinds[j], index[j] = grain[q, :2], grain[q, 2], GRAIN, q
        else:
            q = j - n_block
            tpos[j], trad[j], kinds[j], index[j] = chargers[q], radius[2], CHARGER, q
    eye, target = np.empty(n * t_n, np.int64), np.empty(n * t_n, np.int64)
    bearing, surface, cover = np.empty(n * t_n), np.empty(n * t_n), np.empty(n * t_n)
    k = 0
    for i in range(n):
        if not alive[i]:
            continue
        ex, ey = tpos[i, 0], tpos[i, 1]
        for j in range(t_n):
            if j == i or not wanted_kind[kinds[j]]:
                continue
            rx, ry = tpos[j, 0] - ex, tpos[j, 1] - ey
            dist = np.hypot(rx, ry)
            b = (np.arctan2(ry, rx) - yaw[i] + np.pi) % (2 * np.pi) - np.pi
            if dist > reach[j] or abs(b) > half_fov:
                continue
            safe = dist if dist > 1e-9 else 1.0
            ux, uy = rx / safe, ry / safe
            cov = 0.0
            for q in range(n_block):
                if q == j or q == i:
                    continue
                bx, by = tpos[q, 0] - ex, tpos[q, 1] - ey
                along = ux * bx + uy * by
                if along > 0 and along < dist - trad[j]:
                    perp = abs(ux * by - uy * bx)
                    cov = max(cov, min(max((trad[q] - perp + trad[j]) / (2 * trad[j]), 0.0), 1.0))
            if cov < 0.5:
                eye[k], target[k], bearing[k], cover[k] = i, j, b, cov
                surface[k] = dist - trad[j] if kinds[j] == GRAIN else dist
                k += 1
    return eye[:k], kinds[target[:k]], index[target[:k]], bearing[:k], surface[:k], cover[:k]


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


def sweep_grain_readings(world: World2D, inspect_m: float) -> list[tuple[GrainReading, ...]]:
    """Every robot's colour readings of the grain stacks within its whole turret sweep (`fov_deg`), exact.

    What a camera robot grades while its turret steps through the sweep (`camera` mode, and
    `channel` mode on the turret schedule).
    """
    c = world.config
    seen = visible_pairs(world, c.fov_deg, c.range_m, kinds=("grain",))
    out: list[list[GrainReading]] = [[] for _ in range(len(world.robot_pos))]
    for i, j, b, d in zip(seen.eye.tolist(), seen.index.tolist(), seen.bearing.tolist(), seen.distance.tolist(),
                          strict=True):
        out[i].append(grain_reading(world, j, b, d, inspect_m))
    return [tuple(readings) for readings in out]


class GeometricPerception:
    """`oracle` and `channel` perception for every robot at once.

    Args:
        world: the world it looks at.
        mode: "oracle" or "channel".
        inspect_m: surface distance within which grain colour is read for certain.
        channel: the channel model (`channel` mode only).
        sightings: `channel` mode's rat sightings table (default: `RatSightings.geometric` of the
            world's `rat_near_m` and `rat_range_m`).
        behaviours: a callable giving every robot's current behaviour name; with it each robot
            sees one camera view a frame on camera mode's turret schedule and remembers the
            other directions (`swarm.views`), as the cameras of `camera` mode do; without it,
            everything within `fov_deg` every frame (the oracle, the PettingZoo env).
    """

    def __init__(self, world: World2D, mode: str, inspect_m: float, channel: ChannelModel | None = None,
                 behaviours: Callable[[], Sequence[str]] | None = None, sightings: RatSightings | None = None) -> None:
        c = world.config
        self.world = world
        self.mode = mode
        self.inspect_m = inspect_m
        self.channel = channel
        self.sightings = sightings or RatSightings.geometric(c.rat_near_m, c.rat_range_m)
        self._spots: dict[tuple[int, int], tuple[int, bool]] = {}  # (observer, rat) -> (frame, spotted)
        self._frame = 0
        self.behaviours = behaviours
        self.schedule = ViewSchedule(world.config.robots) if behaviours is not None else None
        self._decoded: dict[tuple[int, ...], Message | str] = {}
        self._last_shown: list[Message | None] = []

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
        self._last_shown = shown
        noisy = self.mode == "channel"
        rat_reach = min(self.sightings.reach_m, c.range_m) if noisy else c.rat_range_m
        if self.schedule is None:
            turrets = [0.0] * c.robots
            seen = visible_pairs(w, c.fov_deg, c.range_m, rat_reach)
        else:  # one camera view a robot, on camera mode's schedule; grain colour read over the whole turret sweep
            turrets = self.schedule.turrets(self.behaviours())
            seen = visible_pairs(w, HFOV_DEG, c.range_m, rat_reach, heading=w.robot_yaw + np.array(turrets))
            sweep = sweep_grain_readings(w, self.inspect_m)
        stats = ReadStats([])
        if noisy:
            seen = self._sight_rats(seen, rng, stats)
        bearing, dist = seen.bearing, seen.distance
        if noisy:
            z = rng.standard_normal(len(dist))
            # rats: as far as the camera would judge them (swarm.sightings); the rest 5 % off
            noisy_m = np.where(seen.kind == RAT, self.sightings.estimate_distance(dist, z), dist * (1.0 + 0.05 * z))
            dist = np.maximum(noisy_m, 1e-3)
            bearing = wrap(bearing + math.radians(1.0) * rng.standard_normal(len(dist)))
        turned = wrap(bearing + np.array(turrets)[seen.eye])  # the camera's bearing in the robot's frame
        # robot observations: tower reads, drawn through the channel in one batch
        reads = []  # (observer, position in obs list, target, bearing, dist, occlusion, turned bearing)
        lists: list[list] = [[] for _ in range(c.robots)]
        grains: list[list] = [[] for _ in range(c.robots)]
        for i, kind, j, true_b, true_d, occ, b, d, turn in zip(
                *(col.tolist() for col in seen), bearing.tolist(), dist.tolist(), turned.tolist(), strict=True):
            obs = lists[i]
            if kind == RAT:
                stats.rats.append((i, j, true_d, true_b, d))  # a rat spotted, with the distance it is taken for
                obs.append(Observation("rat", turn, d))
            elif kind == GRAIN:
                if self.schedule is None:
                    grains[i].append(grain_reading(w, j, turn, d, self.inspect_m))
                obs.append(Observation("grain", turn, d))
            elif kind == ROBOT:
                reads.append((i, len(obs), j, b, d, occ, turn))
                obs.append(None)
            else:
                obs.append(Observation(KINDS[kind], turn, d))
        lit = [r for r in reads if shown[r[2]] is not None]
        samples = self._channel(lit, rng) if noisy else [None] * len(lit)
        for (i, pos, j, _bearing, dist, _occ, turned), sample in zip(lit, samples, strict=True):
            lists[i][pos] = self._robot_obs(i, j, turned, dist, shown[j], sample, stats)
        for i, pos, j, _bearing, dist, _occ, turned in reads:
            if shown[j] is None:
                lists[i][pos] = Observation("robot", turned, dist, track_id=j, decode_error="tower dark")
        percepts = []
        alive = w.alive.tolist()
        for i, (obs, g) in enumerate(zip(lists, grains if self.schedule is None else sweep, strict=True)):
            if self.schedule is not None and alive[i]:
                obs = self.schedule.remember(i, turrets[i], w.time_s, obs)
            percepts.append(Percept(tuple(obs), tuple(g), i in neutralised))
        return percepts, stats

    def _sight_rats(self, seen: Visible, rng: np.random.Generator, stats: ReadStats) -> Visible:
        """The pairs in view less the rats `sightings` misses (recorded in `stats`).

        A robot that had the rat in view the frame before keeps that outcome with probability
        `sightings.persistence`, else draws afresh (`swarm.sightings`).
        """
        self._frame += 1
        rats = np.flatnonzero(seen.kind == RAT)
        if not len(rats):
            return seen
        fresh = rng.random(len(rats)) < self.sightings.probability(seen.distance[rats], seen.bearing[rats])
        keep = rng.random(len(rats)) < self.sightings.persistence
        missed = []
        for e, hit, stay in zip(rats.tolist(), fresh.tolist(), keep.tolist(), strict=True):
            key = (int(seen.eye[e]), int(seen.index[e]))
            before = self._spots.get(key)
            if stay and before is not None and before[0] == self._frame - 1:
                hit = before[1]
            self._spots[key] = (self._frame, hit)
            if not hit:
                stats.rats.append((*key, float(seen.distance[e]), float(seen.bearing[e]), None))
                missed.append(e)
        return Visible(*(np.delete(col, missed) for col in seen)) if missed else seen

    def _channel(self, reads, rng: np.random.Generator):
        """Draw every tower read of this frame through the channel model in one call."""
        w, c = self.world, self.world.config
        if not reads:
            return []
        j = [r[2] for r in reads]
        bearing, dist, occ = np.array([r[3:6] for r in reads], dtype=np.float64).T
        x, y = w.robot_pos[j].T
        cond = np.empty((len(reads), 6))  # columns in CONDITION_AXES order
        cond[:, 0] = dist
        cond[:, 1] = np.degrees(bearing)
        cond[:, 2] = np.degrees(np.arctan2(c.tower_height_m - c.camera_height_m, dist))
        cond[:, 3] = c.ambient
        cond[:, 4] = np.minimum(occ, 1.0)
        cond[:, 5] = np.minimum(np.minimum(x, y), np.minimum(c.width_m - x, c.height_m - y)) < 0.4  # near a wall
        return self.channel.sample_many(cond, [encode(self._last_shown[k]) for k in j], rng)

    def _decode(self, frame: LedFrame) -> Message | str:
        hit = self._decoded.get(frame.symbols)
        if hit is None:
            if len(self._decoded) > 100_000:
                self._decoded.clear()
            try:
                hit = decode(frame)
            except DecodeError as err:
                hit = str(err)
            self._decoded[frame.symbols] = hit
        return hit

    def _robot_obs(self, i, j, bearing, dist, message, sample, stats: ReadStats) -> Observation:
        if sample is None:
            frame = encode(message)  # cached by the codec
        elif sample.outcome == Outcome.MISSED:
            stats.reads.append((i, message, None, MISSED))
            return Observation("robot", bearing, dist, track_id=j, decode_error=MISSED)
        else:
            frame = sample.frame
        read = self._decode(frame)
        if isinstance(read, str):
            stats.reads.append((i, message, None, read))
            return Observation("robot", bearing, dist, frame=frame, decode_error=read, track_id=j)
        stats.reads.append((i, message, read, None))
        return Observation("robot", bearing, dist, message=read, frame=frame, track_id=j)
