"""What a robot knows before it starts: the arena map and its runtime settings.

Both are frozen dataclasses validated when built; a bad value raises `ConfigError` naming
the field and its allowed range.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, fields

from ledcomm.errors import ConfigError, reject_unknown
from ledcomm.message import N_ZONES
from ledcomm.values import is_integer, is_number

MAX_ARENA_M = 50.0
"""Largest arena side, metres (zone corners lie in [0, MAX_ARENA_M])."""


def check_range(
    owner: str, name: str, value: float, lo: float, hi: float, *, open_lo: bool = False, open_hi: bool = False
) -> float:
    """Validate one number; returns it as float.

    Raises:
        ConfigError: NaN or outside [lo, hi] (an end excluded with `open_lo` / `open_hi`), naming `owner.name`.
    """
    if not is_number(value):
        raise ConfigError(f"{owner}.{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond any float (10**400)
        raise ConfigError(f"{owner}.{name}={value} out of range [{lo}, {hi}]") from None
    bad = math.isnan(v) or v > hi or v < lo or (open_lo and v == lo) or (open_hi and v == hi)
    if bad:
        left, right = "(" if open_lo else "[", ")" if open_hi else "]"
        raise ConfigError(f"{owner}.{name}={value} out of range {left}{lo}, {hi}{right}")
    return v


def check_count(owner: str, name: str, value: int, lo: int, hi: int) -> int:
    """Validate one integer in [lo, hi]; returns it.

    Raises:
        ConfigError: not an integer (a float such as 1.5 or 2.0, a bool) or outside [lo, hi], naming `owner.name`.
    """
    if not is_integer(value):
        raise ConfigError(f"{owner}.{name} must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise ConfigError(f"{owner}.{name}={value} out of range [{lo}, {hi}]")
    return int(value)


@dataclass(frozen=True)
class Zone:
    """One rectangular patrol zone.

    Attributes:
        id: zone id, 0..63 (what zone signals carry).
        x0, y0, x1, y1: corners in metres, in [0, `MAX_ARENA_M`], x0 < x1, y0 < y1.
    """

    id: int
    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        if not is_integer(self.id) or not 0 <= self.id < N_ZONES:
            raise ConfigError(f"zone.id={self.id!r} must be an int in 0..{N_ZONES - 1}")
        for name in ("x0", "y0", "x1", "y1"):
            check_range(f"zone[{self.id}]", name, getattr(self, name), 0.0, MAX_ARENA_M)
        if not (self.x0 < self.x1 and self.y0 < self.y1):
            raise ConfigError(f"zone {self.id}: corners must satisfy x0 < x1 and y0 < y1")

    def contains(self, x: float, y: float) -> bool:
        """True when (x, y) lies in the zone (the lower edges included)."""
        return self.x0 <= x < self.x1 and self.y0 <= y < self.y1

    @property
    def centre(self) -> tuple[float, float]:
        """Centre point, metres."""
        return (0.5 * (self.x0 + self.x1), 0.5 * (self.y0 + self.y1))


@dataclass(frozen=True)
class ArenaMap:
    """The static map every robot carries: walls, zones, chargers.

    Attributes:
        width_m, height_m: the arena is [0, width] × [0, height], walls on its sides.
        zones: patrol zones (ids unique), together covering the arena.
        chargers: charging station centres, metres.
    """

    width_m: float
    height_m: float
    zones: tuple[Zone, ...]
    chargers: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        check_range("arena", "width_m", self.width_m, 0.5, MAX_ARENA_M)
        check_range("arena", "height_m", self.height_m, 0.5, MAX_ARENA_M)
        if not self.zones:
            raise ConfigError("arena.zones: needs at least one zone")
        ids = [z.id for z in self.zones]
        if len(set(ids)) != len(ids):
            raise ConfigError(f"arena.zones: ids must be unique, got {ids}")
        for c in self.chargers:
            if not isinstance(c, (tuple, list)) or len(c) != 2 or not (is_number(c[0]) and is_number(c[1])):
                raise ConfigError(f"arena.chargers: each charger must be an (x, y) pair in metres, got {c!r}")
            cx, cy = c
            if not (0 < cx < self.width_m and 0 < cy < self.height_m):
                raise ConfigError(f"arena.chargers: ({cx}, {cy}) lies outside the arena")

    def zone_at(self, x: float, y: float) -> Zone:
        """The zone holding (x, y); points outside go to the nearest zone."""
        for z in self.zones:
            if z.contains(x, y):
                return z
        return min(self.zones, key=lambda z: math.dist(z.centre, (x, y)))

    def zone(self, zone_id: int) -> Zone:
        """Zone by id.

        Raises:
            ConfigError: no zone has that id.
        """
        for z in self.zones:
            if z.id == zone_id:
                return z
        raise ConfigError(f"no zone with id {zone_id}; zones: {[z.id for z in self.zones]}")

    def has_zone(self, zone_id) -> bool:
        """True when a zone has that id (a zone id read off a tower may name none)."""
        return any(z.id == zone_id for z in self.zones)

    def adjacent(self, a: int, b: int) -> bool:
        """True when zones `a` and `b` share an edge (or a corner)."""
        za, zb = self.zone(a), self.zone(b)
        eps = 1e-6
        return za.x0 <= zb.x1 + eps and zb.x0 <= za.x1 + eps and za.y0 <= zb.y1 + eps and zb.y0 <= za.y1 + eps


def grid_zones(width_m: float, height_m: float, n: int) -> tuple[Zone, ...]:
    """Split the arena into `n` zones on the most square grid (columns × rows ≥ n, ids row-major).

    With a grid larger than `n` the last zones of the last row are merged, so there are
    exactly `n` zones covering the whole arena.
    """
    if isinstance(n, bool) or not isinstance(n, int):
        raise ConfigError(f"zones: n={n!r} must be an int in 1..{N_ZONES}")
    if n < 1 or n > N_ZONES:
        raise ConfigError(f"zones: n={n} out of range 1..{N_ZONES}")
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    zones: list[Zone] = []
    h = height_m / rows
    for r in range(rows):
        in_row = cols if r < rows - 1 else n - cols * (rows - 1)
        w = width_m / in_row
        for c in range(in_row):
            zones.append(Zone(len(zones), c * w, r * h, (c + 1) * w, (r + 1) * h))
    return tuple(zones)


@dataclass(frozen=True)
class RuntimeConfig:
    """Settings of one robot's runtime (behaviour thresholds and timings).

    Attributes:
        radius_m: body radius, metres.
        wheel_base_m: distance between the wheels, metres.
        max_speed_mps: top wheel speed, metres per second.
        near_m: a robot closer than this counts as "near" (parameter a), metres.
        catch_m: catch distance to a rat (centre to centre), metres.
        clearance_m: distance kept from walls, grain and robots while moving, metres.
        low_battery: below this charge the robot asks to recharge, (0, 1).
        critical_battery: below this it goes to the charger whatever happens, (0, low_battery).
        full_battery: charging stops at this charge, (low_battery, 1].
        call_after_s: chasing this long without a catch → calls for help, seconds.
        handover_timeout_s: a rat outside the own zone, handed over to that zone's robot in
            view, that nobody takes within this time is chased by the robot that saw it, seconds.
        keep_chase: an empathetic robot whose rat runs into a neighbour's zone announces it there
            and chases on beside that zone's robot, instead of leaving the rat to it once that
            robot is seen chasing it (False: the rule of scenario `collaboration`, where the zone's
            robot makes the catch).
        announce_s: argument signals (zone hand-overs, grants, check results) are shown this long, seconds.
        wait_s: a request (recharge, grain check, zone exchange) waits this long for an answer, seconds.
        help_commit_s: a helper keeps helping at least this long unless the job ends, seconds.
        takeover_s: how long a helper patrols the zone of a robot that recharges, seconds.
        exchange_after_passes: uneventful patrol passes before a zone exchange is asked (0 = never).
        inspect_m: grain closer than this (surface distance) is read for certain, metres.
        grain_certain: a grain reading at or above this is a certain anomaly, (0.5, 1].
        lost_target_s: a chased rat out of view this long ends the chase (search), seconds.
        search_s: search this long for a lost rat before patrolling again, seconds.
        memory: the agent's memory capacity (state–reward representatives), an integer >= 6
            (the initial knowledge must fit).
        clock_jump_s: a clock reading this far past the last one (or any step back) is a
            glitch: a sensor fault that counts as no time, seconds (> the control period).
        gauge_lost_s: a battery gauge without a good reading this long counts as lost: the robot
            takes its battery for empty-but-alive (it goes to a charger and waits there for the gauge),
            seconds.
    """

    radius_m: float = 0.0745
    wheel_base_m: float = 0.12
    max_speed_mps: float = 0.25
    near_m: float = 1.0
    catch_m: float = 0.25
    clearance_m: float = 0.08
    low_battery: float = 0.25
    critical_battery: float = 0.08
    full_battery: float = 0.95
    call_after_s: float = 6.0
    handover_timeout_s: float = 5.0
    keep_chase: bool = False
    announce_s: float = 2.0
    wait_s: float = 20.0
    help_commit_s: float = 6.0
    takeover_s: float = 60.0
    exchange_after_passes: int = 0
    inspect_m: float = 0.2
    grain_certain: float = 0.8
    lost_target_s: float = 2.5
    search_s: float = 8.0
    memory: int = 64
    clock_jump_s: float = 10.0
    gauge_lost_s: float = 20.0

    def __post_init__(self) -> None:
        o = "runtime"
        check_range(o, "radius_m", self.radius_m, 0.0, 1.0, open_lo=True)
        check_range(o, "wheel_base_m", self.wheel_base_m, 0.0, 1.0, open_lo=True)
        check_range(o, "max_speed_mps", self.max_speed_mps, 0.0, 5.0, open_lo=True)
        check_range(o, "near_m", self.near_m, 0.0, 20.0, open_lo=True)
        check_range(o, "catch_m", self.catch_m, 0.0, 5.0, open_lo=True)
        check_range(o, "clearance_m", self.clearance_m, 0.0, 1.0)
        check_range(o, "low_battery", self.low_battery, 0.0, 1.0, open_lo=True, open_hi=True)
        check_range(o, "critical_battery", self.critical_battery, 0.0, self.low_battery, open_lo=True, open_hi=True)
        check_range(o, "full_battery", self.full_battery, self.low_battery, 1.0, open_lo=True)
        for name in ("call_after_s", "handover_timeout_s", "wait_s", "help_commit_s", "takeover_s",
                     "lost_target_s", "search_s"):
            check_range(o, name, getattr(self, name), 0.0, 3600.0, open_lo=True)
        check_range(o, "announce_s", self.announce_s, 0.0, 60.0, open_lo=True)
        if not isinstance(self.keep_chase, bool):
            raise ConfigError(f"runtime.keep_chase={self.keep_chase!r} must be true or false")
        check_count(o, "exchange_after_passes", self.exchange_after_passes, 0, 1000)
        check_range(o, "inspect_m", self.inspect_m, 0.0, 2.0, open_lo=True)
        check_range(o, "grain_certain", self.grain_certain, 0.5, 1.0, open_lo=True)
        check_count(o, "memory", self.memory, 6, 100000)
        check_range(o, "clock_jump_s", self.clock_jump_s, 0.0, 3600.0, open_lo=True)
        check_range(o, "gauge_lost_s", self.gauge_lost_s, 0.0, 3600.0, open_lo=True)

    @classmethod
    def from_dict(cls, data: dict) -> RuntimeConfig:
        """Build from a mapping (e.g. YAML); unknown keys raise `ConfigError`."""
        return build(cls, data, "runtime")


def build(cls, data: dict, owner: str):
    """Construct the frozen dataclass `cls` from a mapping, rejecting unknown keys and naming missing required ones."""
    if not isinstance(data, dict):
        raise ConfigError(f"{owner}: expected a mapping, got {type(data).__name__}")
    reject_unknown(data, sorted(f.name for f in fields(cls)), owner)
    required = [f.name for f in fields(cls) if f.init and f.default is MISSING and f.default_factory is MISSING]
    missing = [name for name in required if name not in data]
    if missing:
        raise ConfigError(f"{owner}: missing key(s) {', '.join(missing)}")
    return cls(**data)

