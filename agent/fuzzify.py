"""Fuzzification: raw robot readings → Table 1 membership degrees.

Each Table 1 parameter is the degree of one term of a linguistic variable, e.g. `t` is
"search duration is *long*" and `d` is "neighbour distance is *close*". Terms are
trapezoidal membership functions (`Trapezoid`, vectorised); their break points come from
`FuzzifyParams` (change them by config, not in code).

Conventions: durations in seconds, distances in metres, bearings in radians measured
from straight ahead, positive to the left (counter-clockwise, as in ROS / REP 103).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields

import numpy as np

from agent.state import PARAMS, FuzzyState
from ledcomm.errors import ConfigError, StateError, reject_unknown
from ledcomm.values import is_integer, is_number, is_real


@dataclass(frozen=True)
class Trapezoid:
    """Trapezoidal membership function: 0 up to `a`, rises to 1 at `b`, 1 until `c`, 0 from `d`.

    `a == b` (or `c == d`) makes a vertical edge; infinite ends make shoulders, e.g.
    `Trapezoid(0, 5, inf, inf)` is "long" for a duration (0 at 0 s, 1 from 5 s on) and a
    triangle is `b == c`.

    Raises:
        ConfigError: NaN break points, or not a ≤ b ≤ c ≤ d.
    """

    a: float
    b: float
    c: float
    d: float

    def __post_init__(self) -> None:
        points = (self.a, self.b, self.c, self.d)
        if not all(is_number(x) for x in points):
            raise ConfigError(f"trapezoid {points}: break points must be numbers")
        if any(math.isnan(float(x)) for x in points) or not self.a <= self.b <= self.c <= self.d:
            raise ConfigError(f"trapezoid {points}: break points must satisfy a <= b <= c <= d (no NaN)")

    def __call__(self, x) -> np.ndarray:
        """Degrees of `x` (any shape, finite), float64 of the same shape, in [0, 1]."""
        x = np.asarray(x, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            rise = np.where(x >= self.b, 1.0, (x - self.a) / (self.b - self.a))
            fall = np.where(x <= self.c, 1.0, (self.d - x) / (self.d - self.c))
        degree = np.minimum(rise, fall)
        degree = np.where((x <= self.a) & (self.a < self.b), 0.0, degree)
        degree = np.where((x >= self.d) & (self.c < self.d), 0.0, degree)
        degree = np.where((x < self.a) | (x > self.d), 0.0, degree)
        return np.clip(degree, 0.0, 1.0)

    def degree(self, x: float) -> float:
        """Degree of one finite number: the same arithmetic as `__call__`, without arrays (a
        robot fuzzifies a handful of scalars a tick, where numpy's per-call cost dominates)."""
        a, b, c, d = self.a, self.b, self.c, self.d
        if x < a or x > d or (x <= a and a < b) or (x >= d and c < d):
            return 0.0
        rise = 1.0 if x >= b else (x - a) / (b - a)
        fall = 1.0 if x <= c else (d - x) / (d - c)
        return min(max(min(rise, fall), 0.0), 1.0)


def rising(low: float, high: float) -> Trapezoid:
    """Right shoulder: 0 at or below `low`, 1 at or above `high`, linear between."""
    return Trapezoid(low, high, math.inf, math.inf)


def falling(low: float, high: float) -> Trapezoid:
    """Left shoulder: 1 at or below `low`, 0 at or above `high`, linear between."""
    return Trapezoid(-math.inf, -math.inf, low, high)


def triangle(left: float, peak: float, right: float) -> Trapezoid:
    """Triangle: 0 outside (left, right), 1 at `peak`."""
    return Trapezoid(left, peak, peak, right)


@dataclass(frozen=True)
class LinguisticVariable:
    """A measured quantity and its named terms, e.g. neighbour distance: close / far.

    Attributes:
        name: the quantity, e.g. "neighbour_distance".
        unit: its unit, e.g. "m".
        terms: term name → membership function.
    """

    name: str
    unit: str
    terms: Mapping[str, Trapezoid]

    def __call__(self, x) -> dict[str, np.ndarray]:
        """Degree of every term for `x` (any shape): {term: float64 array like x}."""
        return {term: fn(x) for term, fn in self.terms.items()}


@dataclass(frozen=True)
class FuzzifyParams:
    """Break points of the linguistic terms (defaults fit prototype 1 in a 3 m arena).

    Attributes:
        many_neighbours: neighbours near at which `a` ("others close") reaches 1 (0 at none).
        long_contact_s: contact time at which `n` ("in touch") reaches 1, seconds.
        long_search_s: search duration at which `t` ("long search") reaches 1, seconds.
        long_calling_s: calling time at which `c` ("calling for help") reaches 1, seconds.
        far_neighbour_m: distance at which `d` ("close to neighbour") falls to 0 (1 at 0 m).
        side_peak_rad: bearing to one side at which `p` / `l` ("target at right / left")
            peak at 1; they are 0 straight ahead and at twice this bearing; radians in
            (0, π/2].
        empty_battery: battery fraction at or below which `f` ("fully charged") is 0.
        full_battery: battery fraction at or above which `f` is 1; above `empty_battery`.
        long_helping_s: helping time at which `h` ("helping") reaches 1, seconds.

    Raises:
        ConfigError: a value out of its range (the message names it).
    """

    many_neighbours: float = 3.0
    long_contact_s: float = 5.0
    long_search_s: float = 30.0
    long_calling_s: float = 10.0
    far_neighbour_m: float = 1.5
    side_peak_rad: float = math.pi / 2
    empty_battery: float = 0.2
    full_battery: float = 0.95
    long_helping_s: float = 20.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.startswith(("many_", "long_", "far_")) and not (is_real(value) and value > 0):
                raise ConfigError(f"fuzzify {f.name}={value!r}: must be a finite number > 0")
        if not (is_real(self.side_peak_rad) and 0.0 < self.side_peak_rad <= math.pi / 2):
            raise ConfigError(f"fuzzify side_peak_rad={self.side_peak_rad!r}: must be in (0, pi/2]")
        empty, full = self.empty_battery, self.full_battery
        if not (is_real(empty) and is_real(full) and 0.0 <= empty < full <= 1.0):
            raise ConfigError(
                f"fuzzify empty_battery={empty!r}, full_battery={full!r}: need 0 <= empty_battery < full_battery <= 1"
            )

    @classmethod
    def from_dict(cls, mapping: Mapping[str, float]) -> FuzzifyParams:
        """Build from a (YAML) mapping; unknown keys are an error.

        Raises:
            ConfigError: unknown key or bad value.
        """
        reject_unknown(mapping, [f.name for f in fields(cls)], "fuzzify")
        return cls(**dict(mapping))

    def variables(self) -> dict[str, LinguisticVariable]:
        """The linguistic variables by name; `fuzzify` reads one term of each."""
        peak, many, far = self.side_peak_rad, self.many_neighbours, self.far_neighbour_m
        empty, full = self.empty_battery, self.full_battery
        variables = [
            LinguisticVariable("neighbours_near", "count", {"many": rising(0, many), "none": falling(0, many)}),
            LinguisticVariable("contact_time", "s", {"long": rising(0, self.long_contact_s)}),
            LinguisticVariable("search_time", "s", {"long": rising(0, self.long_search_s)}),
            LinguisticVariable("calling_time", "s", {"long": rising(0, self.long_calling_s)}),
            LinguisticVariable("neighbour_distance", "m", {"close": falling(0, far), "far": rising(0, far)}),
            # bearings are positive to the left, so "right" lives on negative angles
            LinguisticVariable(
                "target_bearing", "rad", {"left": triangle(0, peak, 2 * peak), "right": triangle(-2 * peak, -peak, 0)}
            ),
            LinguisticVariable("battery", "fraction", {"full": rising(empty, full), "empty": falling(empty, full)}),
            LinguisticVariable("helping_time", "s", {"long": rising(0, self.long_helping_s)}),
        ]
        return {v.name: v for v in variables}


MAX_NEIGHBOURS = 1_000_000
"""Most robots a count of neighbours can hold (far more than a swarm has; an int beyond floats is refused)."""


@dataclass(frozen=True)
class Readings:
    """What a robot measures in one tick, before fuzzification.

    Attributes:
        neighbours_near: robots seen within the neighbourhood, count >= 0.
        contact_time_s: how long it has been in touch with a neighbour, s >= 0.
        search_time_s: duration of the current search, s >= 0 (0: not searching).
        calling_time_s: how long it has been calling for help, s >= 0.
        neutralised_signal: an "I am inactive" signal arrived from a newly inactive robot.
        neighbour_distance_m: distance to the nearest neighbour, m >= 0; None if none seen.
        target_bearing_rad: bearing of the target, rad, 0 ahead, positive to the left
            (any finite value, wrapped to (−π, π]); None if no target in sight.
        battery_frac: battery charge fraction in [0, 1].
        helping_time_s: how long it has been helping, s >= 0.

    Raises:
        StateError: a field out of its range (the message names it).
    """

    neighbours_near: int = 0
    contact_time_s: float = 0.0
    search_time_s: float = 0.0
    calling_time_s: float = 0.0
    neutralised_signal: bool = False
    neighbour_distance_m: float | None = None
    target_bearing_rad: float | None = None
    battery_frac: float = 1.0
    helping_time_s: float = 0.0

    def __post_init__(self) -> None:
        count = self.neighbours_near
        if not is_integer(count) or not 0 <= count <= MAX_NEIGHBOURS:
            raise StateError(f"readings neighbours_near={count!r}: must be an integer in 0..{MAX_NEIGHBOURS}")
        for name in ("contact_time_s", "search_time_s", "calling_time_s", "helping_time_s"):
            value = getattr(self, name)
            if not (is_real(value) and value >= 0):
                raise StateError(f"readings {name}={value!r}: must be a finite number of seconds >= 0")
        if not isinstance(self.neutralised_signal, (bool, np.bool_)):
            raise StateError(f"readings neutralised_signal={self.neutralised_signal!r}: must be True or False")
        dist = self.neighbour_distance_m
        if dist is not None and not (is_real(dist) and dist >= 0):
            raise StateError(f"readings neighbour_distance_m={dist!r}: must be None or a finite distance >= 0 m")
        bearing = self.target_bearing_rad
        if bearing is not None and not is_real(bearing):
            raise StateError(f"readings target_bearing_rad={bearing!r}: must be None or a finite angle in radians")
        battery = self.battery_frac
        if not (is_real(battery) and 0.0 <= battery <= 1.0):
            raise StateError(f"readings battery_frac={battery!r}: must be in [0, 1]")


def wrap_angle(angle) -> np.ndarray:
    """Angles (any shape, radians) wrapped to (−π, π]."""
    angle = np.asarray(angle, dtype=np.float64)
    wrapped = np.mod(angle + np.pi, 2 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def _wrap(angle: float) -> float:
    """`wrap_angle` of one float (Python's float `%` is numpy's `mod`, bit for bit)."""
    wrapped = (angle + math.pi) % (2 * math.pi) - math.pi
    return math.pi if wrapped == -math.pi else wrapped


@functools.lru_cache(maxsize=64)
def _terms(params: FuzzifyParams) -> tuple[Trapezoid, ...]:
    """The term of each Table 1 parameter that `fuzzify_many` reads, in `PARAMS` order (`e`: None)."""
    var = params.variables()
    by_param = {
        "a": var["neighbours_near"].terms["many"],
        "n": var["contact_time"].terms["long"],
        "t": var["search_time"].terms["long"],
        "c": var["calling_time"].terms["long"],
        "e": None,
        "d": var["neighbour_distance"].terms["close"],
        "p": var["target_bearing"].terms["right"],
        "l": var["target_bearing"].terms["left"],
        "f": var["battery"].terms["full"],
        "h": var["helping_time"].terms["long"],
    }
    return tuple(by_param[name] for name in PARAMS)


def _fuzzify_row(r: Readings, terms: tuple[Trapezoid, ...]) -> list[float]:
    """One robot's ten degrees (`PARAMS` order) from its readings."""
    a, n, t, c, _e, d, p, l, f, h = terms  # noqa: E741 -- Table 1's own symbol
    dist, bearing = r.neighbour_distance_m, r.target_bearing_rad
    bearing = None if bearing is None else _wrap(float(bearing))
    return [
        a.degree(float(r.neighbours_near)),
        n.degree(float(r.contact_time_s)),
        t.degree(float(r.search_time_s)),
        c.degree(float(r.calling_time_s)),
        float(r.neutralised_signal),
        0.0 if dist is None else d.degree(float(dist)),
        0.0 if bearing is None else p.degree(bearing),
        0.0 if bearing is None else l.degree(bearing),
        f.degree(float(r.battery_frac)),
        h.degree(float(r.helping_time_s)),
    ]


def fuzzify_many(readings: Sequence[Readings], params: FuzzifyParams = FuzzifyParams()) -> np.ndarray:
    """Fuzzify many robots' readings at once.

    Absent quantities read as 0: no neighbour seen → `d` = 0 ("neighbour is far"), no
    target in sight → `p` = `l` = 0 ("not in sight").

    Args:
        readings: N validated `Readings`.
        params: term break points.

    Returns:
        float64 (N, 10), columns in `PARAMS` order, degrees in [0, 1].

    Raises:
        ConfigError: `params` is not a `FuzzifyParams`.
        StateError: a reading is not a `Readings`.
    """
    if not isinstance(params, FuzzifyParams):
        raise ConfigError(f"fuzzify params must be a FuzzifyParams, got {type(params).__name__}")
    if isinstance(readings, Readings) or not isinstance(readings, Sequence):
        raise StateError(f"fuzzify_many takes a sequence of Readings, got {type(readings).__name__}")
    for r in readings:
        if not isinstance(r, Readings):
            raise StateError(f"fuzzify takes Readings (agent.fuzzify.Readings), got {type(r).__name__}")
    terms = _terms(params)
    return np.array([_fuzzify_row(r, terms) for r in readings], dtype=np.float64).reshape(-1, len(PARAMS))


def fuzzify(readings: Readings, params: FuzzifyParams = FuzzifyParams()) -> FuzzyState:
    """Fuzzify one robot's readings into its Table 1 state (see `fuzzify_many`).

    Args:
        readings: what the robot measured.
        params: term break points.

    Returns:
        The robot's `FuzzyState`.
    """
    return FuzzyState(fuzzify_many([readings], params)[0])
