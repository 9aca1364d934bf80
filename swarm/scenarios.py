"""The seven scripted scenarios of the source model, as named episode configurations.

Each `Scenario` fixes a layout (`Placement`) that makes its story happen and lists the
events that story must produce, in order (`expected`); `check_events` matches them
against an episode's event log (other events may come in between). The tests run every
scenario in `oracle` mode and check its sequence, and run each in `camera` mode too.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from firmware.config import RuntimeConfig
from ledcomm.errors import ConfigError
from swarm.config import Anomaly, BatteryConfig, EpisodeConfig, Placement, RatConfig, WorldConfig


@dataclass(frozen=True)
class Expect:
    """One expected event: its name, the robot that raised it (None: any) and fields it must have.

    `fields` values may be callables taking the event's value and returning a bool.
    """

    event: str
    robot: int | None = None
    fields: tuple[tuple[str, object], ...] = ()

    def matches(self, ev: dict) -> bool:
        if ev.get("event") != self.event or (self.robot is not None and ev.get("robot") != self.robot):
            return False
        for key, want in self.fields:
            have = ev.get(key)
            if callable(want):
                if not want(have):
                    return False
            elif have != want:
                return False
        return True

    def __str__(self) -> str:
        who = "" if self.robot is None else f" by robot {self.robot}"
        extra = "".join(f", {k}={v if not callable(v) else '<test>'}" for k, v in self.fields)
        return f"{self.event}{who}{extra}"


@dataclass(frozen=True)
class Scenario:
    """A named scripted episode.

    Attributes:
        name: the `--scenario` name.
        story: the source model's steps, one line each.
        config: the episode configuration (policy `empathetic`, mode `oracle`).
        expected: the events the story must produce, in order.
    """

    name: str
    story: tuple[str, ...]
    config: EpisodeConfig
    expected: tuple[Expect, ...]


def check_events(events: Sequence[dict], expected: Sequence[Expect]) -> tuple[bool, str]:
    """Match `expected` as an ordered subsequence of `events`.

    Returns:
        (True, "") when every expected event occurs in order; otherwise False and a
        message naming the first expected event not found after the previous match.
    """
    found_at = _match(events, expected)
    if len(found_at) == len(expected):
        return True, ""
    done = ", ".join(f"{e} (t={t})" for e, t in zip(expected, found_at, strict=False))
    return False, f"expected '{expected[len(found_at)]}' after [{done}] but it never came"


def first_missing(events: Sequence[dict], expected: Sequence[Expect]) -> Expect | None:
    """The first of `expected` that does not come in order in `events` (None when all of them do)."""
    found = len(_match(events, expected))
    return None if found == len(expected) else expected[found]


def _match(events: Sequence[dict], expected: Sequence[Expect]) -> list[float]:
    """The times of the expected events matched in order, up to the first one that never comes."""
    i = 0
    found_at: list[float] = []
    for exp in expected:
        while i < len(events) and not exp.matches(events[i]):
            i += 1
        if i == len(events):
            break
        found_at.append(events[i].get("t"))
        i += 1
    return found_at


def _contains(robot: int) -> Callable[[object], bool]:
    return lambda robots: isinstance(robots, list) and robot in robots


def _in(*values) -> Callable[[object], bool]:
    return lambda v: v in values


CHASE = _in("chase", "encircle")


def _episode(placement: Placement, duration: float, **world) -> EpisodeConfig:
    """An oracle, empathetic episode over a fixed layout (one zone per robot)."""
    return EpisodeConfig(
        world=WorldConfig(robots=len(placement.robots), rats=len(placement.rats), placement=placement, **world),
        duration_s=duration,
        name="",
    )


def _solitary() -> Scenario:
    # the rat starts hidden behind a grain stack; the robot patrols until it comes into view
    placement = Placement(
        robots=((0.4, 0.4, 0.0),),
        rats=((2.3, 2.3),),
        grain=((1.5, 1.5, 0.2),),
        battery=(1.0,),
        rat_headings=(math.pi / 2,),
    )
    cfg = _episode(placement, 90.0)
    return Scenario(
        "solitary_pursuit",
        ("robot 1 patrols", "robot 1 notices a rat", "robot 1 chases it", "robot 1 catches it"),
        cfg,
        (
            Expect("rat_spotted", 0, (("t", lambda t: t > 0),)),
            Expect("behaviour", 0, (("to", CHASE),)),
            Expect("rat_neutralised", None, (("robots", _contains(0)),)),
            Expect("goal_reached"),
        ),
    )


def _handover() -> Scenario:
    # robot 0 (left zone) sees a rat in robot 1's zone, 1 m away; a grain stack hides it from robot 1,
    # 1 m from robot 0, so that robot 1 can read robot 0's tower with a camera's reach (a layout found
    # in channel mode: BENCHMARKS.md, "Scenario stories by perception mode")
    placement = Placement(
        robots=((1.31, 0.93, 0.68), (2.23, 0.5, 2.9)),
        rats=((2.01, 1.61),),
        grain=((2.13, 0.99, 0.18),),
        battery=(1.0, 1.0),
        rat_headings=(0.61,),
    )
    cfg = _episode(placement, 90.0, rat=RatConfig(seek_grain=False))
    return Scenario(
        "pursuit_handover",
        (
            "robot 1 patrols",
            "robot 1 notices a rat in the adjacent area",
            "robot 1 shows 'rat in your area' on its tower",
            "robot 2 reads it and starts chasing the rat",
            "robot 2 catches it",
        ),
        cfg,
        (
            Expect("rat_spotted", 0, (("zone", 1), ("mine", False))),
            Expect("handover", 0, (("zone", 1),)),
            Expect("handover_received", 1, (("zone", 1),)),
            Expect("behaviour", 1, (("to", CHASE),)),
            Expect("rat_neutralised", None, (("robots", _contains(1)),)),
        ),
    )


def _collaboration() -> Scenario:
    # robot 0 chases a rat that runs out of its zone into robot 1's, which faces it across the border
    placement = Placement(
        robots=((0.37, 1.92, -0.48), (2.73, 2.18, -3.06)),
        rats=((1.12, 1.64),),
        grain=((1.01, 0.32, 0.15),),
        battery=(1.0, 1.0),
        rat_headings=(0.33,),
    )
    cfg = _episode(placement, 90.0, rat=RatConfig(seek_grain=False, flee_m=0.9))
    return Scenario(
        "collaboration",
        (
            "robot 1 patrols",
            "robot 1 notices a rat",
            "robot 1 chases it",
            "the rat leaves robot 1's area",
            "robot 1 shows 'rat in your area' on its tower",
            "robot 2 reads it and continues the chase",
            "robot 2 catches the rat",
        ),
        cfg,
        (
            Expect("rat_spotted", 0, (("mine", True),)),
            Expect("behaviour", 0, (("to", CHASE),)),
            Expect("handover", 0, (("zone", 1),)),
            Expect("behaviour", 1, (("to", CHASE),)),
            Expect("rat_neutralised", None, (("robots", _contains(1)),)),
        ),
    )


def _grain_change() -> Scenario:
    placement = Placement(robots=((0.4, 0.4, math.pi / 4),), grain=((1.5, 1.5, 0.2),), battery=(1.0,))
    cfg = _episode(placement, 40.0, anomalies=(Anomaly(5.0, 0, "certain"),))
    return Scenario(
        "grain_color_change",
        ("robot 1 patrols", "robot 1 notices the grain colour is off", "robot 1 records a report",
         "robot 1 continues patrolling"),
        cfg,
        (
            Expect("grain_anomaly", None, (("kind", "certain"),)),
            Expect("grain_report", 0, (("how", "certain"),)),
        ),
    )


def _grain_uncertain(kind: str = "subtle") -> Scenario:
    # robot 1's view of the stack and robot 2's of robot 1 are short and open: the towers
    # 1.1 m apart, robot 2 facing robot 1, so cameras read the doubt before the call expires
    placement = Placement(
        robots=((1.25, 1.33, 1.85), (2.14, 1.99, -2.74)),
        grain=((0.69, 2.22, 0.15),),
        battery=(1.0, 1.0),
    )
    cfg = _episode(placement, 90.0, anomalies=(Anomaly(2.0, 0, kind),))
    confirmed = kind == "subtle"
    tail = (
        (Expect("grain_check_result", 0, (("confirmed", True),)), Expect("grain_report", 0, (("how", "confirmed"),)))
        if confirmed
        else (Expect("grain_check_result", 0, (("confirmed", False),)),)
    )
    return Scenario(
        "grain_color_uncertainty",
        (
            "robot 1 patrols",
            "robot 1 notices the grain colour may be off (uncertain)",
            "robot 1 shows its doubt on the tower",
            "robot 2 reads it, is willing to help and approaches",
            "robot 2 checks the grain and confirms or denies",
            "robot 1 records a report only if confirmed",
            "both continue patrolling",
        ),
        cfg,
        (
            Expect("grain_doubt", 0),
            Expect("decision", 1, (("mode", "empathetic"),)),
            Expect("help_start", 1, (("for", "grain_anomaly_uncertain"),)),
            Expect("grain_check", 1, (("confirmed", confirmed),)),
            Expect("behaviour", 1, (("to", "patrol"),)),
            *tail,
        ),
    )


def _weak_battery() -> Scenario:
    placement = Placement(
        robots=((0.6, 2.2, 0.0), (2.2, 2.2, math.pi)),
        grain=((1.5, 0.9, 0.15),),
        battery=(0.2, 1.0),
    )
    cfg = _episode(placement, 90.0, battery=BatteryConfig(charge_s=60.0))
    return Scenario(
        "weak_battery",
        (
            "robot 1 has a weak battery",
            "robot 1 shows that it wants to recharge",
            "robot 2 reads it and agrees",
            "robot 1 goes to recharge",
            "robot 2 takes over robot 1's area",
        ),
        cfg,
        (
            Expect("request", 0, (("signal", "low_battery"),)),
            Expect("decision", 1, (("mode", "empathetic"),)),
            Expect("recharge_grant", 1, (("zone", 0),)),
            Expect("recharge_granted", 0),
            Expect("behaviour", 0, (("to", "recharge"),)),
            Expect("charging", 0),
            Expect("recharge_done", 0),
        ),
    )


def _zone_exchange() -> Scenario:
    placement = Placement(
        robots=((0.3, 0.35, 0.0), (2.6, 2.6, math.pi)),
        grain=((1.5, 1.5, 0.15),),
        battery=(1.0, 1.0),
    )
    cfg = _episode(placement, 120.0)
    cfg = replace(cfg, runtime=RuntimeConfig(exchange_after_passes=1))
    return Scenario(
        "zone_exchange",
        (
            "robot 1 passes through its patrol area without events",
            "robot 1 shows that it wants to exchange areas",
            "robot 2 reads it and agrees",
            "robot 1 and robot 2 exchange patrol areas",
        ),
        cfg,
        (
            Expect("request", 0, (("signal", "zone_exchange_request"),)),
            Expect("decision", 1, (("mode", "empathetic"),)),
            Expect("zone_exchange_accept", 1, (("zone", 1),)),
            Expect("zone_change", 1, (("from", 1), ("to", 0))),
            Expect("zone_change", 0, (("from", 0), ("to", 1))),
        ),
    )


_BUILDERS: dict[str, Callable[[], Scenario]] = {
    "solitary_pursuit": _solitary,
    "pursuit_handover": _handover,
    "collaboration": _collaboration,
    "grain_color_change": _grain_change,
    "grain_color_uncertainty": _grain_uncertain,
    "weak_battery": _weak_battery,
    "zone_exchange": _zone_exchange,
}

SCENARIOS: tuple[str, ...] = tuple(_BUILDERS)


def scenario(name: str) -> Scenario:
    """The named scenario (policy `empathetic`, mode `oracle`; override with `dataclasses.replace`).

    Raises:
        ConfigError: unknown name; the message lists the allowed ones.
    """
    if not isinstance(name, str) or name not in _BUILDERS:
        raise ConfigError(f"unknown scenario {name!r}; allowed: {', '.join(SCENARIOS)}")
    sc = _BUILDERS[name]()
    return replace(sc, config=replace(sc.config, name=name))


def grain_denied() -> Scenario:
    """`grain_color_uncertainty` with a false alarm: the helper denies, nobody reports."""
    sc = _grain_uncertain("false_alarm")
    return replace(sc, config=replace(sc.config, name="grain_color_uncertainty"))
