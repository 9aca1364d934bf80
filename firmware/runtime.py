"""The robot runtime: one tick is sense → perceive → fuzzify → decide → behave → drive → signal.

`Runtime.tick(percept)` runs one tick on whatever `Hardware` it was given (simulated or
real). Perception is done outside the tick so that a lab can batch camera frames of many
robots; `Runtime.step(perceive)` is the single-robot form that captures, perceives and
ticks.

Policies: `empathetic` runs the agent's decision module on the state signals it reads
(r(A) vs r(B)) and answers requests; `egoistic` is the source model's control group: no
empathy module, so it reads no signals and chases whatever rat it sees, but its tower
still shows its state.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from agent.fuzzify import Readings
from agent.state import FuzzyState
from detectors.types import Observation
from firmware.behaviours import Behaviour, encircle_point, patrol_waypoints, wheel_speeds, wrap
from firmware.config import ArenaMap, RuntimeConfig
from firmware.hardware import Hardware
from firmware.percept import Percept
from ledcomm.codec import encode
from ledcomm.errors import ConfigError
from ledcomm.frame import N_ROWS, LedFrame
from ledcomm.message import Message, SignalType
from ledcomm.palette import Symbol
from ledcomm.values import is_integer, is_real

POLICIES: tuple[str, ...] = ("egoistic", "empathetic")

REQUESTS: frozenset[SignalType] = frozenset(
    {
        SignalType.CALL_FOR_HELP,
        SignalType.LOW_BATTERY,
        SignalType.ZONE_EXCHANGE_REQUEST,
        SignalType.GRAIN_ANOMALY_UNCERTAIN,
    }
)
"""State signals a neighbour weighs with r(B): each asks for a hand. The others (patrolling,
chasing, encircling, helping, ...) only inform: a robot that chases without calling is
left to it, so its neighbours keep patrolling their own zones."""

ZONE_ARGUMENTS: frozenset[SignalType] = frozenset(
    {
        SignalType.RAT_SPOTTED_YOUR_AREA,
        SignalType.RECHARGE_GRANTED,
        SignalType.ZONE_EXCHANGE_ACCEPT,
        SignalType.GRAIN_CHECK_CONFIRM,
        SignalType.GRAIN_CHECK_DENY,
    }
)
"""Argument signals this runtime acts on whose argument is a zone id (checked against the map first)."""

ACTIVITY_SIGNALS: dict[Behaviour, SignalType] = {
    Behaviour.CHASE: SignalType.CHASING,
    Behaviour.ENCIRCLE: SignalType.ENCIRCLING,
    Behaviour.HELP: SignalType.HELPING,
    Behaviour.VERIFY_GRAIN: SignalType.HELPING,
    Behaviour.SEARCH: SignalType.SEARCHING,
    Behaviour.RECHARGE: SignalType.LOW_BATTERY,
}
"""The state signal a tower shows for the current behaviour (`PATROLLING` for the others), when no
announcement, request or call for help goes first."""

STALL_S = 3.0
"""Seconds without 5 cm of progress after which a moving robot backs off sideways."""
BUMP_S = 1.0
"""The same while its contact sensor reports a touch."""

EMPTY_READS = 2
"""Zero battery readings in a row after which the battery counts as empty (the robot dies):
one alone may be a voltage sag under load."""

BACK_EVENTS = {"drive": ("drive_back", "failed_calls"), "tower": ("tower_back", "failed_calls"),
               "perception": ("perception_back", "failed_frames"), "wheels": ("wheels_back", "bad_ticks")}
"""The event that ends a device's run of faults and the field that counts them; a sensor's is `sensor_back`."""

FAULT_EVENTS = frozenset({"sensor_fault", "perception_error", "drive_fault", "tower_fault"})
"""Events of a tick that report a fault the robot rode out (see `TickRecord.events`)."""

OFF_FRAME = LedFrame((int(Symbol.OFF),) * N_ROWS)
CHARGER_BUSY_M = 0.15
"""A robot seen this close to a charger stands on it (the charger is taken), metres: the world charges within
0.1 m, and a seen robot's place is off by a few centimetres."""
CHARGER_QUEUE_M = 0.45
"""How far from a taken charger a robot waits for it, metres."""
SEARCH_REACH_M = 0.3
"""A searching robot this close to where it looks for the rat stops and turns on the spot, metres: the camera
sweeps the place instead of staring one way (and robots searching the same place do not crowd onto it)."""
SEARCH_TURN = 0.5
"""Wheel speed of that turn, as a share of the top speed (3 s a turn with the default wheels)."""
EXCHANGE_MEET_M = 0.6
"""A robot that took a zone swap moves to where it saw the asker and shows its accept again this close to that
place, metres (well inside the cameras' reading range: the asker may have missed the first showing)."""
GRAIN_RADIUS_GUESS_M = 0.15
"""Obstacle radius a robot assumes for a grain stack it sees (stacks vary, this is typical)."""
GRAIN_DOUBT = 0.35
"""A grain reading at or above this (and below `RuntimeConfig.grain_certain`) is an uncertain anomaly that an
empathetic robot asks a neighbour to check; below it the stack looks normal."""


class _Raised:
    """What a device call that raised reads as: a reading no check accepts, whose repr names the error."""

    def __init__(self, err: Exception) -> None:
        self.err = err

    def __repr__(self) -> str:
        return f"<raised {type(self.err).__name__}: {self.err}>"


def _read(device_call):
    """`device_call()`, or `_Raised` when the device raises (a serial timeout, an I2C error): the reading's
    check then takes it for a bad one (a `sensor_fault`) and the last good reading stands in."""
    try:
        return device_call()
    except Exception as err:  # noqa: BLE001 - a device failure is a fault of this tick, not the robot's end
        return _Raised(err)


class Seen(NamedTuple):
    """One observation placed in the arena frame (a tuple: a tick makes dozens)."""

    obs: Observation
    x: float
    y: float


@dataclass
class TickRecord:
    """What one tick did (the lab logs it; the robot may drop it).

    Attributes:
        t: clock time, seconds.
        behaviour: the behaviour that drove the wheels.
        shown: the message on the tower, None when dark (dead).
        state: the fuzzified own state.
        decision: the agent's decision when state signals were weighed, else None.
        signals: the messages weighed (same order as `decision.r_signals`).
        wheels: (left, right) commanded speeds, m/s.
        events: event dicts raised this tick (`{"event": name, ...}`); faults are events too:
            `sensor_fault` (a bad device reading, the last good one used; the first of a run,
            `sensor_back` ends it), `perception_error` (`step` only; the first of a run,
            `perception_back` ends it), `drive_fault` / `tower_fault` (an actuator that raised,
            the first of a run; `drive_back` / `tower_back` end it; a dead robot retries its stop
            until one goes through) and `drive_fault` with `wheels` (a non-finite wheel speed, the
            wheels stopped; the first of a run, `wheels_back` ends it).
    """

    t: float
    behaviour: Behaviour
    shown: Message | None
    state: FuzzyState | None
    decision: object | None = None
    signals: tuple[Message, ...] = ()
    wheels: tuple[float, float] = (0.0, 0.0)
    events: list[dict] = field(default_factory=list)


@dataclass
class _Task:
    """The robot's current job and its memory."""

    behaviour: Behaviour = Behaviour.PATROL
    since: float = 0.0
    target: tuple[float, float] | None = None  # rat / caller / grain, arena frame
    target_seen: float = 0.0
    partner: tuple[float, float] | None = None
    signal: SignalType | None = None  # the request being answered


class Runtime:
    """One robot's controller.

    Args:
        robot_id: the robot's number (for logs only; robots do not see ids).
        hardware: its devices.
        arena: the map it carries.
        zone_id: its initial patrol zone.
        config: runtime settings.
        policy: "egoistic" or "empathetic".
        agent: the empathy agent (`decide(own, signals) -> Decision`, `evaluate(outcome)`).

    Raises:
        ConfigError: unknown policy or zone.
    """

    def __init__(
        self,
        robot_id: int,
        hardware: Hardware,
        arena: ArenaMap,
        zone_id: int,
        config: RuntimeConfig,
        policy: str,
        agent,
    ) -> None:
        if policy not in POLICIES:
            raise ConfigError(f"policy {policy!r} unknown; allowed: {', '.join(POLICIES)}")
        if not is_integer(zone_id):  # True found zone 1, and broke the first report of it
            raise ConfigError(f"zone_id must be an integer, got {zone_id!r}")
        if not isinstance(config, RuntimeConfig):
            raise ConfigError(f"config must be a RuntimeConfig (RuntimeConfig.from_dict for a mapping), got "
                              f"{type(config).__name__}")
        if not isinstance(hardware, Hardware):
            raise ConfigError(f"hardware must be a Hardware of devices, got {type(hardware).__name__}")
        arena.zone(zone_id)
        self.id = robot_id
        self.hw = hardware
        self.arena = arena
        self.config = config
        self.policy = policy
        self.agent = agent
        self.zone_id = zone_id
        self.extra_zones: dict[int, float] = {}  # zone id → until (taken over from a recharging robot)
        self.task = _Task()
        self.dead = False
        self.empty_reads = 0  # zero battery readings in a row
        self.gauge_read_t: float | None = None  # time of the last good battery reading
        self.gauge_lost = False  # no good battery reading for `gauge_lost_s`
        self.good: dict[str, object] = {}  # sensor → its last good reading
        self.failing: dict[str, int] = {}  # device → bad readings (failed calls) in a row, while it fails
        self.clock_raw: float | None = None  # the last good clock reading
        self.clock_pending: float | None = None  # the last glitch reading (a reset, if the next agrees)
        self.clock_offset = 0.0  # the clock's resets so far (the runtime's time is the clock's less this)
        self.shown: Message | None = None
        self.announce: tuple[Message, float] | None = None
        self.accepted: Message | None = None  # the zone-exchange accept to show again on arrival
        self.request: tuple[SignalType, float] | None = None  # own open request and when it began
        self.request_done: set[SignalType] = set()
        self.answered: list[tuple[SignalType, float, float, float]] = []  # (signal, x, y, t)
        self.handover: dict[int, float] = {}  # zone → since when a rat there is announced
        self.owner_chasing: dict[int, float] = {}  # zone → when its robot was last seen chasing a rat there
        self.queue_since: float | None = None  # when it began to wait for a taken charger
        self.waypoint = 0
        self.passes = 0
        self.reported: list[tuple[float, float]] = []
        self.doubt: tuple[float, float] | None = None
        self.contact_since: float | None = None
        self.chase_since: float | None = None
        self.call_since: float | None = None
        self.help_since: float | None = None
        self.last_percept = Percept()
        self.progress: tuple[float, float, float] | None = None
        self.escape_until = -1.0
        self._loops: dict[tuple[int, ...], list[tuple[float, float]]] = {}  # patrol loop of each zone set

    # -- the loop --------------------------------------------------------------------------

    def step(self, perceive: Callable[[np.ndarray], Percept]) -> TickRecord:
        """Capture an image, perceive it and tick (the single-robot loop).

        A capture or `perceive` that throws, or returns something other than a `Percept`
        (or None), is a `perception_error` event on the record and the tick runs on an empty
        percept: nothing is seen that tick (an old percept placed around the moved robot would
        be a ghost; a chased rat out of view ends the chase after `lost_target_s`, as any).
        """
        if self.hw.camera is None:
            raise ConfigError("this robot has no camera; feed percepts to tick() instead")
        try:
            percept = perceive(self.hw.camera.capture())
            if percept is not None and not isinstance(percept, Percept):
                raise TypeError(f"perceive returned {type(percept).__name__}, not a Percept")
        except Exception as err:  # noqa: BLE001 - a robot whose camera or perception fails ticks on seeing nothing
            record = self.tick(None)
            faults: list[dict] = []
            self._fault("perception", {"event": "perception_error", "error": f"{type(err).__name__}: {err}"}, faults)
            record.events[:0] = faults  # first on the record
            return record
        record = self.tick(percept)
        self._device_ok("perception", record.events)
        return record

    def tick(self, percept: Percept | None) -> TickRecord:
        """One control tick: `sense` then `act` on the fuzzified readings.

        Args:
            percept: this tick's perception, or None when perception failed (nothing is seen
                this tick; the failure is on the caller's log).

        Raises:
            TypeError: `percept` is neither a `Percept` nor None (a caller's mistake, not a device's).
        """
        if percept is not None and not isinstance(percept, Percept):
            raise TypeError(f"tick takes a Percept or None, got {type(percept).__name__}")
        readings = self.sense(percept)
        if isinstance(readings, TickRecord):
            return readings
        return self.act(self.agent.observe(readings))

    def sense(self, percept: Percept | None) -> Readings | TickRecord:
        """First half of a tick: read the devices and the percept, return the raw `Readings`.

        A lab that runs many robots fuzzifies all their readings in one vectorised call
        (`agent.fuzzify.fuzzify_many`) and then calls `act` on each. A dead robot returns
        its (final) `TickRecord` instead.

        Every device reading is checked here, once: a clock reading that is not finite, a
        battery level outside [0, 1], a pose with a non-finite part, or a
        reading of the wrong type is a `sensor_fault` event and the last good reading is
        used instead; with none yet, the wheels stop and the tick returns its record. The
        battery counts as empty (the robot dies) after `EMPTY_READS` zero readings in a row.
        """
        events: list[dict] = []
        t = self._time(_read(self.hw.clock.now), events)
        stamp = 0.0 if t is None else t  # the record's time
        if self.dead:
            if "drive" in self.failing:  # the stop did not go through: a dead robot must not drive on
                self._actuate("drive", self.hw.drive.set_wheel_speeds, (0.0, 0.0), events)
            if "tower" in self.failing:
                self._actuate("tower", self.hw.tower.show, (OFF_FRAME,), events)
            return TickRecord(stamp, Behaviour.DEAD, None, None, events=events)
        level = _read(self.hw.battery.level)
        ok = is_real(level) and 0.0 <= level <= 1.0
        if ok and level == 0.0:
            self._device_ok("battery", events)
            self.empty_reads += 1
            if self.empty_reads >= EMPTY_READS:
                return self._die(stamp, events)
            battery = self.good.get("battery")  # one zero may be a voltage sag under load: keep the last level
        else:
            self.empty_reads = 0
            battery = self._checked("battery", level, ok, events)
        battery = self._gauge(battery, ok and level != 0.0, t, events)  # a zero is no level: a sag, or empty
        raw = _read(self.hw.odometry.pose)
        ok = isinstance(raw, (tuple, list)) and len(raw) == 3
        ok = ok and is_real(raw[0]) and is_real(raw[1]) and is_real(raw[2])
        pose = self._checked("odometry", (float(raw[0]), float(raw[1]), float(raw[2])) if ok else raw, ok, events)
        percept = Percept() if percept is None else percept
        self.last_percept = percept
        if t is None or battery is None or pose is None:
            self._actuate("drive", self.hw.drive.set_wheel_speeds, (0.0, 0.0), events)
            return TickRecord(stamp, self.task.behaviour, self.shown, None, events=events)
        robots, rats, obstacles = self._split(self._place(percept, pose))
        if percept.neutralised:
            events.append({"event": "catch"})
            self._evaluate((1.0, 1.0, 1.0 - battery, 1.0 if self.task.behaviour == Behaviour.ENCIRCLE else 0.0))
            self._set(Behaviour.PATROL, t, events)
        if self.policy == "empathetic":
            self._read_arguments(robots, pose, t, events)
        self._ctx = (t, battery, percept, pose, obstacles, robots, rats, events)
        return self._readings(robots, rats, battery, t)

    def _gauge(self, battery: float | None, ok: bool, t: float | None, events: list[dict]) -> float | None:
        """The battery level to act on. A gauge with no good reading for `gauge_lost_s` is lost (a
        `gauge_lost` event, once): the last good level may be far too high, and a robot that runs its
        battery empty in the field has to be fetched, so the level counts as 0 (critical: the robot
        goes to a charger, shows low battery, and waits there) until a good reading comes again (a
        `gauge_back` event)."""
        if t is None or battery is None:
            return battery
        if ok:
            self.gauge_read_t = t
            if self.gauge_lost:
                self.gauge_lost = False
                events.append({"event": "gauge_back", "level": battery})
            return battery
        if self.gauge_read_t is None:  # its good readings came while the clock failed: count from now
            self.gauge_read_t = t
        if not self.gauge_lost and t - self.gauge_read_t >= self.config.gauge_lost_s:
            self.gauge_lost = True
            events.append({"event": "gauge_lost", "last_level": battery, "since_s": t - self.gauge_read_t})
        return 0.0 if self.gauge_lost else battery

    def _time(self, now, events: list[dict]) -> float | None:
        """The runtime's time from a clock reading: the clock's, less every step no clock takes.

        A step backwards or forwards by more than `clock_jump_s` from the last good reading is a
        glitch: a `sensor_fault` whose tick counts as no time. The next reading that agrees with
        the last good one (a one-off spike) or with the glitch (the clock was reset) carries on,
        so timers never freeze on a bad reading nor leap on one. A reading that is not finite is a
        fault too and leaves the time as it was (None when there is none yet).
        """
        if not is_real(now):
            self._sensor_fault("clock", now, events)
            return self.good.get("clock")
        now, jump = float(now), self.config.clock_jump_s
        if self.clock_raw is None:
            self.clock_raw = now
        elif 0.0 <= now - self.clock_raw <= jump:  # on from the last good reading (or back from a one-off spike)
            self.clock_raw, self.clock_pending = now, None
        elif self.clock_pending is not None and 0.0 <= now - self.clock_pending <= jump:  # the clock was reset:
            self.clock_offset = now - (self.good["clock"] + (now - self.clock_pending))  # the time goes on from it
            self.clock_raw, self.clock_pending = now, None
        else:  # a glitch (or a second one): no time passes, until a reading agrees with one of the two
            self._sensor_fault("clock", now, events)
            self.clock_pending = now
            return self.good["clock"]
        t = now - self.clock_offset  # exactly the clock's reading while it has not been reset
        self.good["clock"] = t
        self._device_ok("clock", events)
        return t

    def _checked(self, sensor: str, value, ok: bool, events: list[dict]):
        """`value` when it passed its check (it becomes the last good one), else the last good
        reading of `sensor` (None when there is none) and a `sensor_fault` event."""
        if ok:
            self.good[sensor] = value
            self._device_ok(sensor, events)
            return value
        self._sensor_fault(sensor, value, events)
        return self.good.get(sensor)

    def _sensor_fault(self, sensor: str, value, events: list[dict]) -> None:
        """A reading of `sensor` failed its check (or raised): a `sensor_fault` event when it is the first
        of a run; the run's length is told when the sensor reads well again (`_device_ok`)."""
        self._fault(sensor, {"event": "sensor_fault", "sensor": sensor, "value": repr(value)}, events)

    def _fault(self, device: str, event: dict, events: list[dict]) -> None:
        """`device` failed once more: `event` is logged when it is the first of a run, and the run counted
        (`_device_ok` ends it). A device that stays broken is one fault, not one a tick."""
        if device not in self.failing:
            events.append(event)
        self.failing[device] = self.failing.get(device, 0) + 1

    def _device_ok(self, device: str, events: list[dict]) -> None:
        """`device` read (or took a command) well: if it had been failing, the run of faults is over (a
        `sensor_back` event for a sensor, `drive_back` / `tower_back` for an actuator, with how many
        readings or calls failed). A device that stays broken is one fault, not one a tick."""
        if not self.failing:  # the usual case, several times a tick
            return
        failed = self.failing.pop(device, None)
        if failed is not None:
            name, count = BACK_EVENTS.get(device, ("sensor_back", "bad_readings"))
            extra = {"sensor": device} if name == "sensor_back" else {}
            events.append({"event": name, **extra, count: failed})

    def _actuate(self, device: str, call, args: tuple, events: list[dict]) -> bool:
        """`call(*args)` on an actuator; True when it went through. One that raises is a
        `drive_fault` / `tower_fault` event (the first of a run of failed calls), and the robot goes on."""
        try:
            call(*args)
        except Exception as err:  # noqa: BLE001 - a motor board or LED strip error must not end the robot's loop
            self._fault(device, {"event": f"{device}_fault", "error": f"{type(err).__name__}: {err}"}, events)
            return False
        self._device_ok(device, events)
        return True

    def _die(self, t: float, events: list[dict]) -> TickRecord:
        """The battery is empty: stop, go dark, for good."""
        self.dead = True
        self._actuate("drive", self.hw.drive.set_wheel_speeds, (0.0, 0.0), events)
        self._actuate("tower", self.hw.tower.show, (OFF_FRAME,), events)
        self.shown = None
        self.task = _Task(Behaviour.DEAD, t)
        events.append({"event": "battery_depleted"})
        return TickRecord(t, Behaviour.DEAD, None, None, events=events)

    def act(self, own: FuzzyState) -> TickRecord:
        """Second half of a tick: decide, choose the behaviour, drive, signal.

        Args:
            own: the fuzzified own state (from this tick's `sense` readings).
        """
        t, battery, percept, pose, obstacles, robots, rats, events = self._ctx
        self.agent.observe(own)
        decision, signals = self._decide(own, robots, t, events)
        self._choose(t, battery, rats, robots, percept, pose, decision, signals, events)
        message = self._message(own, t)
        if message != self.shown and self._actuate("tower", self.hw.tower.show, (encode(message),), events):
            events.append({"event": "signal", "message": str(message)})
            self.shown = message  # a tower that failed keeps what it showed; the next tick tries again
        wheels = self._drive(pose, robots, obstacles, t)
        wheels = self._unstick(pose, wheels, t, events)
        if not (math.isfinite(wheels[0]) and math.isfinite(wheels[1])):  # the last guard: never drive on NaN
            self._fault("wheels", {"event": "drive_fault", "wheels": repr(wheels)}, events)
            wheels = (0.0, 0.0)
        else:
            self._device_ok("wheels", events)
        self._actuate("drive", self.hw.drive.set_wheel_speeds, wheels, events)
        return TickRecord(t, self.task.behaviour, self.shown, own, decision, signals, wheels, events)

    # -- perception ------------------------------------------------------------------------

    @staticmethod
    def _place(percept: Percept, pose: tuple[float, float, float]) -> list[Seen]:
        x, y, yaw = pose
        out = []
        for o in percept.observations:
            a = yaw + o.bearing_rad
            d = o.distance_m + (GRAIN_RADIUS_GUESS_M if o.kind == "grain" else 0.0)  # grain: surface → centre
            out.append(Seen(o, x + d * math.cos(a), y + d * math.sin(a)))
        return out

    def _split(self, seen: list[Seen]) -> tuple[list[Seen], list[Seen], list[tuple[float, float, float]]]:
        """The robots and the rats (nearest first) among what it sees, and the circles (x, y, radius) to keep
        clear of: robots and grain stacks, in the order seen (one pass: a tick sees a dozen things)."""
        robots, rats, obstacles = [], [], []
        for s in seen:
            kind = s.obs.kind
            if kind == "robot":
                robots.append(s)
                obstacles.append((s.x, s.y, self.config.radius_m))
            elif kind == "rat":
                rats.append(s)
            elif kind == "grain":
                obstacles.append((s.x, s.y, GRAIN_RADIUS_GUESS_M))
        rats.sort(key=lambda s: s.obs.distance_m)
        return robots, rats, obstacles

    def _zones(self, t: float) -> set[int]:
        if self.extra_zones:
            self.extra_zones = {z: until for z, until in self.extra_zones.items() if until > t}
        return {self.zone_id, *self.extra_zones}

    def _mine(self, x: float, y: float, t: float) -> bool:
        return self.arena.zone_at(x, y).id in self._zones(t)

    def _readings(self, robots: list[Seen], rats: list[Seen], battery: float, t: float) -> Readings:
        near = [s for s in robots if s.obs.distance_m <= self.config.near_m]
        if near:
            self.contact_since = t if self.contact_since is None else self.contact_since
        else:
            self.contact_since = None
        chasing = self.task.behaviour in (Behaviour.CHASE, Behaviour.ENCIRCLE, Behaviour.SEARCH)
        self.chase_since = (t if self.chase_since is None else self.chase_since) if chasing else None
        calling = self.request is not None or (
            self.chase_since is not None and t - self.chase_since >= self.config.call_after_s
        )
        self.call_since = (t if self.call_since is None else self.call_since) if calling else None
        helping = self.task.behaviour in (Behaviour.HELP, Behaviour.VERIFY_GRAIN) or bool(self.extra_zones)
        self.help_since = (t if self.help_since is None else self.help_since) if helping else None
        return Readings(
            neighbours_near=len(near),
            contact_time_s=0.0 if self.contact_since is None else t - self.contact_since,
            search_time_s=0.0 if self.chase_since is None else t - self.chase_since,
            calling_time_s=0.0 if self.call_since is None else t - self.call_since,
            neutralised_signal=bool(self.last_percept.neutralised),
            neighbour_distance_m=min((s.obs.distance_m for s in robots), default=None),
            target_bearing_rad=rats[0].obs.bearing_rad if rats else None,
            battery_frac=battery,
            helping_time_s=0.0 if self.help_since is None else t - self.help_since,
        )

    # -- signals ---------------------------------------------------------------------------

    def _read_arguments(self, robots: list[Seen], pose, t: float, events: list[dict]) -> None:
        """Act on argument signals addressed to this robot's zone(s) or its open request."""
        zones = self._zones(t)
        for s in robots:
            msg = s.obs.message
            if msg is None or msg.arg is None:
                continue
            sig, arg = msg.signal, msg.arg
            if sig in ZONE_ARGUMENTS and not self.arena.has_zone(arg):
                events.append({"event": "unknown_zone", "signal": sig.cli_name, "zone": arg})  # a misread, or
                continue  # another map's robot: nothing on this map to act on
            if sig == SignalType.RAT_SPOTTED_YOUR_AREA and arg in zones:
                if self.task.behaviour in (Behaviour.PATROL, Behaviour.HANDOVER):
                    z = self.arena.zone(arg)
                    goal = (min(max(s.x, z.x0 + 0.2), z.x1 - 0.2), min(max(s.y, z.y0 + 0.2), z.y1 - 0.2))
                    events.append({"event": "handover_received", "zone": arg})
                    self._set(Behaviour.SEARCH, t, events, target=goal)
            elif self.request is None:
                continue
            elif sig == SignalType.RECHARGE_GRANTED and (
                self.request[0] == SignalType.LOW_BATTERY and arg == self.zone_id
            ):
                events.append({"event": "recharge_granted"})
                self._close_request(SignalType.LOW_BATTERY)
                self._set(Behaviour.RECHARGE, t, events)
            elif sig == SignalType.ZONE_EXCHANGE_ACCEPT and self.request[0] == SignalType.ZONE_EXCHANGE_REQUEST and (
                arg == self.zone_id or self._accept_from_neighbour(s, arg)
            ):
                if arg != self.zone_id:
                    events.append({"event": "zone_change", "from": self.zone_id, "to": arg})
                    self.zone_id = arg
                    self.passes = 0
                    self.waypoint = 0
                self._close_request(SignalType.ZONE_EXCHANGE_REQUEST)
            elif sig in (SignalType.GRAIN_CHECK_CONFIRM, SignalType.GRAIN_CHECK_DENY) and (
                self.request[0] == SignalType.GRAIN_ANOMALY_UNCERTAIN and arg == self.zone_id
            ):
                confirmed = sig == SignalType.GRAIN_CHECK_CONFIRM
                events.append({"event": "grain_check_result", "confirmed": confirmed})
                if confirmed and self.doubt is not None:
                    self._report(self.doubt, "confirmed", events)
                self.doubt = None
                self._close_request(SignalType.GRAIN_ANOMALY_UNCERTAIN)
                self._set(Behaviour.PATROL, t, events)

    def _accept_from_neighbour(self, s: Seen, zone: int) -> bool:
        """True when a `ZONE_EXCHANGE_ACCEPT` of `zone` can answer this robot's request: the zone is next to its
        own, and the robot showing it stands in that zone or this one (on its way over). The accept names no
        asker, so another swap's accept elsewhere must not be taken."""
        return self.arena.adjacent(zone, self.zone_id) and self.arena.zone_at(s.x, s.y).id in (zone, self.zone_id)

    def _close_request(self, signal: SignalType) -> None:
        self.request = None
        self.request_done.add(signal)

    def _decide(self, own: FuzzyState, robots: list[Seen], t: float, events: list[dict]):
        """Weigh the requests in view (empathetic) or only r(A) (egoistic control group)."""
        requests = [
            s for s in robots
            if s.obs.message is not None and s.obs.message.signal in REQUESTS and not self._answered(s, t)
            and not (s.obs.message.signal == SignalType.CALL_FOR_HELP and self._attended(s, robots))
        ]
        if self.request is not None:  # asking itself: only a neighbour asking the same swap is weighed (else
            if self.request[0] != SignalType.ZONE_EXCHANGE_REQUEST:  # two robots asking each other wait forever)
                return None, ()
            requests = [s for s in requests if s.obs.message.signal == SignalType.ZONE_EXCHANGE_REQUEST]
        if not requests:
            return None, ()
        free = self.task.behaviour in (Behaviour.PATROL, Behaviour.SEARCH, Behaviour.CHASE, Behaviour.HANDOVER) or (
            self.task.behaviour == Behaviour.HELP and t - self.task.since >= self.config.help_commit_s
        )
        if not free:
            return None, ()
        signals = tuple(s.obs.message for s in requests)
        decision = self.agent.decide(own, list(signals))
        self.agent.record(own)
        events.append(
            {
                "event": "decision",
                "mode": decision.mode,
                "r_a": decision.r_own,
                "r_b": [None if r is None else float(r) for r in decision.r_signals],
                "signals": [str(m) for m in signals],
                "chosen": decision.chosen,
            }
        )
        if decision.mode == "empathetic":
            self._answer(requests[decision.chosen], t, events)
        return decision, signals

    @staticmethod
    def _attended(caller: Seen, robots: list[Seen]) -> bool:
        """True when another robot already stands next to a caller (the pair can encircle)."""
        return any(r is not caller and math.dist((r.x, r.y), (caller.x, caller.y)) < 0.5 for r in robots)

    def _answered(self, s: Seen, t: float) -> bool:
        """True for a request already answered (same signal, same place, lately) or moot."""
        if s.obs.message.signal == SignalType.LOW_BATTERY and any(
            math.dist(c, (s.x, s.y)) < 0.35 for c in self.arena.chargers
        ):
            return True  # it is at the charger already
        self.answered = [a for a in self.answered if t - a[3] < self.config.wait_s]
        return any(a[0] == s.obs.message.signal and math.dist((a[1], a[2]), (s.x, s.y)) < 0.8 for a in self.answered)

    def _answer(self, s: Seen, t: float, events: list[dict]) -> None:
        """The empathetic controller: drop the current action and do what the request needs."""
        sig = s.obs.message.signal
        self.answered.append((sig, s.x, s.y, t))
        their_zone = self.arena.zone_at(s.x, s.y).id
        if sig == SignalType.LOW_BATTERY:
            self.extra_zones[their_zone] = t + self.config.takeover_s
            self._announce(Message(SignalType.RECHARGE_GRANTED, arg=their_zone), t)
            events.append({"event": "recharge_grant", "zone": their_zone})
            self.waypoint = 0
            self._set(Behaviour.PATROL, t, events)
        elif sig == SignalType.ZONE_EXCHANGE_REQUEST:
            if their_zone == self.zone_id or not self.arena.adjacent(their_zone, self.zone_id):
                return
            self._announce(Message(SignalType.ZONE_EXCHANGE_ACCEPT, arg=self.zone_id), t)
            self.accepted = Message(SignalType.ZONE_EXCHANGE_ACCEPT, arg=self.zone_id)  # shown again on arrival
            events.append({"event": "zone_exchange_accept", "zone": self.zone_id})
            events.append({"event": "zone_change", "from": self.zone_id, "to": their_zone})
            if self.request is not None:  # it asked the same: this swap answers both (their accept is not needed)
                self._close_request(SignalType.ZONE_EXCHANGE_REQUEST)
            self.zone_id = their_zone
            self.waypoint = 0
            self.passes = 0
            self._set(Behaviour.EXCHANGE_ZONES, t, events, target=(s.x, s.y))
        elif sig == SignalType.GRAIN_ANOMALY_UNCERTAIN:
            events.append({"event": "help_start", "for": sig.cli_name})
            self._set(Behaviour.VERIFY_GRAIN, t, events, target=(s.x, s.y), signal=sig, partner=(s.x, s.y))
        else:
            events.append({"event": "help_start", "for": sig.cli_name})
            self._set(Behaviour.HELP, t, events, target=(s.x, s.y), signal=sig, partner=(s.x, s.y))

    def _announce(self, message: Message, t: float) -> None:
        self.announce = (message, t + self.config.announce_s)

    # -- choosing the behaviour -----------------------------------------------------------

    def _set(self, behaviour: Behaviour, t: float, events: list[dict], **task) -> None:
        if behaviour != self.task.behaviour:
            events.append({"event": "behaviour", "from": self.task.behaviour.value, "to": behaviour.value})
        keep = {k: getattr(self.task, k) for k in ("target", "target_seen", "partner", "signal")}
        keep.update(task)
        if behaviour != self.task.behaviour:
            self.task = _Task(behaviour, t, **keep)
        else:
            for k, v in task.items():
                setattr(self.task, k, v)
        if "target" in task:
            self.task.target_seen = t

    def _choose(self, t, battery, rats, robots, percept, pose, decision, signals, events) -> None:
        cfg, task = self.config, self.task
        # energy first: a robot that cannot reach the charger helps nobody
        if task.behaviour == Behaviour.RECHARGE:
            if battery >= cfg.full_battery:
                events.append({"event": "recharge_done"})
                self._set(Behaviour.PATROL, t, events)
            return
        if battery < cfg.critical_battery:
            if self.request is not None and self.request[0] == SignalType.LOW_BATTERY:
                self._close_request(SignalType.LOW_BATTERY)
            self._set(Behaviour.RECHARGE, t, events)
            return
        if battery < cfg.low_battery and SignalType.LOW_BATTERY not in self.request_done:
            if self.policy == "egoistic":
                self.request_done.add(SignalType.LOW_BATTERY)
                self._set(Behaviour.RECHARGE, t, events)
                return
            if self.request is None:
                self.request = (SignalType.LOW_BATTERY, t)
                events.append({"event": "request", "signal": SignalType.LOW_BATTERY.cli_name})
        if battery >= cfg.full_battery:
            self.request_done.discard(SignalType.LOW_BATTERY)
        if self.request is not None and t - self.request[1] > cfg.wait_s:
            sig = self.request[0]
            events.append({"event": "request_timeout", "signal": sig.cli_name})
            self._close_request(sig)
            self.doubt = None
            if sig == SignalType.LOW_BATTERY:
                self._set(Behaviour.RECHARGE, t, events)
                return
            if task.behaviour == Behaviour.WAIT:
                self._set(Behaviour.PATROL, t, events)
        self._grain(percept, pose, t, events)
        if rats:
            self.passes = 0  # a pass with a rat in it was not uneventful
        self._maybe_exchange(t, events)
        if self.task.behaviour == Behaviour.WAIT:
            return
        if self.task.behaviour in (Behaviour.HELP, Behaviour.VERIFY_GRAIN):
            self._helping(t, rats, robots, percept, pose, events)
            return
        if self.task.behaviour == Behaviour.EXCHANGE_ZONES:
            arrived = (self.arena.zone_at(pose[0], pose[1]).id == self.zone_id
                       and math.dist(pose[:2], self.task.target) <= EXCHANGE_MEET_M)
            if arrived and self.accepted is not None:  # next to the asker now: it reads the accept if it missed it
                self._announce(self.accepted, t)
            if arrived or t - self.task.since > cfg.wait_s:
                self.accepted = None
                self._set(Behaviour.PATROL, t, events)
            return
        self._hunt(t, rats, robots, events)

    def _hunt(self, t: float, rats: list[Seen], robots: list[Seen], events: list[dict]) -> None:
        """The pursuit logic: chase, hand over, search, patrol.

        Egoistic robots chase any rat they see. Empathetic ones leave a rat seen in a neighbour's
        zone to that zone's robot (announced on the tower, unless that robot is seen chasing it
        already), and a rat they chase that runs into a neighbour's zone is announced there and
        left to that zone's robot once it is seen chasing it; with `keep_chase` they chase on
        beside it (BENCHMARKS.md, "The chase that runs into a neighbour's zone").
        """
        cfg, task = self.config, self.task
        empathetic = self.policy == "empathetic"
        chasing = task.behaviour in (Behaviour.CHASE, Behaviour.ENCIRCLE)
        if rats and not chasing and empathetic:  # a rat whose owner was seen chasing it lately (if not now: it may
            rats = [s for s in rats if not self._left_to_owner(s, t)]  # have looked away) is left to it
        if rats:
            if chasing and task.target is not None:
                rat = min(rats, key=lambda s: math.dist((s.x, s.y), task.target))
            else:
                rat = rats[0]
            zone = self.arena.zone_at(rat.x, rat.y).id
            mine = zone in self._zones(t)
            owner_in_view = any(self.arena.zone_at(s.x, s.y).id == zone for s in robots)
            if not chasing and not mine and empathetic and owner_in_view:
                if self._owner_chasing(robots, zone, rat):
                    self.handover[zone] = self.owner_chasing[zone] = t  # its owner has it: leave it, patrol on
                    if task.behaviour == Behaviour.HANDOVER:
                        self._set(Behaviour.PATROL, t, events, target=None)
                    return
                since = self.handover.setdefault(zone, t)
                if t - since < cfg.handover_timeout_s:
                    if since == t:
                        events.append({"event": "rat_spotted", "zone": zone, "mine": False})
                        events.append({"event": "handover", "zone": zone})
                    self._announce(Message(SignalType.RAT_SPOTTED_YOUR_AREA, arg=zone), t)
                    if task.behaviour == Behaviour.SEARCH:
                        return
                    self._set(Behaviour.HANDOVER, t, events)
                    return
            if chasing and not mine and empathetic:  # its rat ran into a neighbour's zone: tell the zone's robot
                owner = not cfg.keep_chase and self._owner_chasing(robots, zone, rat)
                self._announce(Message(SignalType.RAT_SPOTTED_YOUR_AREA, arg=zone), t)
                if zone not in self.handover:
                    self.handover[zone] = t
                    events.append({"event": "handover", "zone": zone})
                if owner:  # it has the rat: leave it, patrol on
                    self.owner_chasing[zone] = t
                    events.append({"event": "chase_handed_over", "zone": zone})
                    self._set(Behaviour.PATROL, t, events, target=None)
                    return
            if not chasing:
                events.append({"event": "rat_spotted", "zone": zone, "mine": mine})
            partner = self._partner(robots, rat)
            behaviour = Behaviour.ENCIRCLE if partner is not None else Behaviour.CHASE
            self._set(behaviour, t, events, target=(rat.x, rat.y), partner=partner)
            return
        self.handover = {z: s for z, s in self.handover.items() if t - s < 2 * cfg.handover_timeout_s}
        if chasing:
            if t - task.target_seen > cfg.lost_target_s:
                events.append({"event": "target_lost"})
                self._set(Behaviour.SEARCH, t, events)
            return
        if task.behaviour == Behaviour.SEARCH and t - task.since > cfg.search_s:
            self._set(Behaviour.PATROL, t, events, target=None)
        elif task.behaviour == Behaviour.HANDOVER:
            self._set(Behaviour.PATROL, t, events, target=None)

    def _left_to_owner(self, rat: Seen, t: float) -> bool:
        """True for a rat outside this robot's zones whose zone's robot was seen chasing there within
        `handover_timeout_s`."""
        zone = self.arena.zone_at(rat.x, rat.y).id
        seen_chasing = self.owner_chasing.get(zone, -math.inf)
        return zone not in self._zones(t) and t - seen_chasing < self.config.handover_timeout_s

    @staticmethod
    def _partner(robots: list[Seen], rat: Seen) -> tuple[float, float] | None:
        """A robot already next to the rat: encircle it together."""
        near = [s for s in robots if math.dist((s.x, s.y), (rat.x, rat.y)) < 0.6]
        if not near:
            return None
        best = min(near, key=lambda s: math.dist((s.x, s.y), (rat.x, rat.y)))
        return (best.x, best.y)

    def _owner_chasing(self, robots: list[Seen], zone: int, rat: Seen) -> bool:
        chasing = (SignalType.CHASING, SignalType.ENCIRCLING, SignalType.CALL_FOR_HELP, SignalType.SEARCHING)
        return any(
            s.obs.message is not None
            and s.obs.message.signal in chasing
            and self.arena.zone_at(s.x, s.y).id == zone
            and math.dist((s.x, s.y), (rat.x, rat.y)) < 1.2
            for s in robots
        )

    def _helping(self, t, rats, robots, percept, pose, events) -> None:
        """The empathetic controller's running jobs: assist a chase, verify grain."""
        cfg, task = self.config, self.task
        if task.behaviour == Behaviour.HELP:
            near_rats = [s for s in rats if task.partner is None or math.dist((s.x, s.y), task.partner) < 1.5]
            if near_rats:
                rat = near_rats[0]
                partner = self._partner(robots, rat) or task.partner
                events.append({"event": "help_joined"})
                self._set(Behaviour.ENCIRCLE, t, events, target=(rat.x, rat.y), partner=partner)
                return
            caller = self._find(robots, task.partner)
            if caller is not None:
                self._set(Behaviour.HELP, t, events, target=(caller.x, caller.y), partner=(caller.x, caller.y))
            elif t - task.since > cfg.help_commit_s and t - task.target_seen > cfg.lost_target_s:
                events.append({"event": "help_end", "reason": "caller_lost"})
                self._set(Behaviour.PATROL, t, events, target=None, partner=None, signal=None)
            return
        # verify grain: go to the stack nearest to the caller and look closely
        stacks = [s for s in self._place(percept, pose) if s.obs.kind == "grain"]
        if task.partner is not None and stacks:
            stack = min(stacks, key=lambda s: math.dist((s.x, s.y), task.partner))
            if math.dist((stack.x, stack.y), task.partner) < 1.5:
                self._set(Behaviour.VERIFY_GRAIN, t, events, target=(stack.x, stack.y))
        close = [g for g in percept.grain if g.distance_m <= cfg.inspect_m]
        if close and task.target is not None:
            reading = min(close, key=lambda g: g.distance_m)
            confirmed = reading.anomaly >= cfg.grain_certain
            zone = self.arena.zone_at(*task.partner).id if task.partner else self.zone_id
            sig = SignalType.GRAIN_CHECK_CONFIRM if confirmed else SignalType.GRAIN_CHECK_DENY
            self._announce(Message(sig, arg=zone), t)
            events.append({"event": "grain_check", "confirmed": confirmed, "zone": zone})
            events.append({"event": "help_end", "reason": "checked"})
            self._set(Behaviour.PATROL, t, events, target=None, partner=None, signal=None)
        elif t - task.since > cfg.wait_s:
            events.append({"event": "help_end", "reason": "timeout"})
            self._set(Behaviour.PATROL, t, events, target=None, partner=None, signal=None)

    @staticmethod
    def _find(robots: list[Seen], near: tuple[float, float] | None) -> Seen | None:
        if near is None or not robots:
            return None
        best = min(robots, key=lambda s: math.dist((s.x, s.y), near))
        return best if math.dist((best.x, best.y), near) < 0.8 else None

    def _grain(self, percept: Percept, pose, t: float, events: list[dict]) -> None:
        """Report certain colour anomalies; ask a neighbour to check an uncertain one."""
        cfg = self.config
        if self.task.behaviour in (Behaviour.VERIFY_GRAIN, Behaviour.RECHARGE):
            return
        x, y, yaw = pose
        for g in percept.grain:
            if g.anomaly < GRAIN_DOUBT:
                continue  # looks normal: nothing to report or ask about
            gx = x + (g.distance_m + GRAIN_RADIUS_GUESS_M) * math.cos(yaw + g.bearing_rad)
            gy = y + (g.distance_m + GRAIN_RADIUS_GUESS_M) * math.sin(yaw + g.bearing_rad)
            if any(math.dist(p, (gx, gy)) < 0.5 for p in self.reported) or not self._mine(gx, gy, t):
                continue  # known already, or another robot's area
            if g.anomaly >= cfg.grain_certain:
                self._report((gx, gy), "certain", events)
                self._announce(Message(SignalType.GRAIN_ANOMALY_CERTAIN, arg=self.zone_id), t)
                if self.doubt is not None and math.dist(self.doubt, (gx, gy)) < 0.5:
                    self.doubt = None
            elif self.policy == "empathetic" and self.request is None and self.doubt is None:  # an uncertain one
                if SignalType.GRAIN_ANOMALY_UNCERTAIN in self.request_done:
                    continue
                self.doubt = (gx, gy)
                self.request = (SignalType.GRAIN_ANOMALY_UNCERTAIN, t)
                events.append({"event": "grain_doubt"})
                events.append({"event": "request", "signal": SignalType.GRAIN_ANOMALY_UNCERTAIN.cli_name})
                self._set(Behaviour.WAIT, t, events, target=None)

    def _report(self, where: tuple[float, float], how: str, events: list[dict]) -> None:
        self.reported.append(where)
        events.append({"event": "grain_report", "how": how, "x": round(where[0], 3), "y": round(where[1], 3)})

    # -- output ----------------------------------------------------------------------------

    def _message(self, own: FuzzyState, t: float) -> Message:
        """What the tower shows: a fresh announcement, an open request, or the current activity."""
        if self.announce is not None:
            if t < self.announce[1]:
                return self.announce[0]
            self.announce = None
        b = self.task.behaviour
        if self.request is not None:
            signal = self.request[0]
        elif b in (Behaviour.CHASE, Behaviour.ENCIRCLE) and self.chase_since is not None and (
            t - self.chase_since >= self.config.call_after_s
        ):
            signal = SignalType.CALL_FOR_HELP
        else:
            signal = ACTIVITY_SIGNALS.get(b, SignalType.PATROLLING)
        return own.to_message(signal)

    def _evaluate(self, outcome: tuple[float, float, float, float]) -> None:
        self.agent.evaluate(np.clip(np.asarray(outcome, dtype=np.float64), 0.0, 1.0))

    def _drive(self, pose, robots: list[Seen], obstacles: list[tuple[float, float, float]],
               t: float) -> tuple[float, float]:
        cfg, task, b = self.config, self.task, self.task.behaviour
        me = (pose[0], pose[1])
        goal: tuple[float, float] | None
        speed, arrive = 1.0, 0.05
        if b == Behaviour.DEAD or b == Behaviour.WAIT:
            return (0.0, 0.0)
        if b == Behaviour.RECHARGE:
            goal, free = self._charger(me, robots, t)
            arrive = 0.02 if free else 0.05
            if goal is not None and math.dist(me, goal) <= arrive:
                return (0.0, 0.0)  # on the charger, or first in its queue: stand (a wall's push would spin it)
            if goal is not None and free:
                obstacles = [o for o in obstacles if math.dist(o[:2], goal) > CHARGER_BUSY_M]
        elif b == Behaviour.CHASE and task.target is not None:
            goal = task.target
            arrive = 0.1
        elif b == Behaviour.ENCIRCLE and task.target is not None:
            goal = encircle_point(task.target, task.partner, me, 0.12)
            arrive = 0.03
        elif self._scanning(me):
            turn = SEARCH_TURN * cfg.max_speed_mps
            return (-turn, turn)
        elif b in (Behaviour.HELP, Behaviour.SEARCH, Behaviour.VERIFY_GRAIN,
                   Behaviour.EXCHANGE_ZONES) and task.target is not None:
            goal = task.target
            arrive = 0.35 if b in (Behaviour.HELP, Behaviour.EXCHANGE_ZONES) else 0.1
            if b == Behaviour.VERIFY_GRAIN:  # arrive close: 0.1 off the stand-off, the stack can be beyond inspect_m
                obstacles = [o for o in obstacles if math.dist(o[:2], goal) > 0.05]
                goal = self._stand_off(me, goal, GRAIN_RADIUS_GUESS_M + cfg.radius_m + 0.05)
                arrive = 0.03
        else:
            goal = self._patrol_goal(me)
        return wheel_speeds(pose, goal, obstacles, self.arena, cfg, speed=speed, arrive_m=arrive)

    def _charger(self, me: tuple[float, float], robots: list[Seen],
                 t: float) -> tuple[tuple[float, float] | None, bool]:
        """Where to recharge, and whether the charger is free: the nearest charger no other robot in view stands
        on (within `CHARGER_BUSY_M` and nearer to it than this one), else a place `CHARGER_QUEUE_M` off the
        nearest, on this robot's side, to wait for it (pressing onto a taken charger boxes its robot in).
        After `wait_s` of waiting any charger counts as free (its robot may be dead: better pushed than
        waited for). (None, False) on a map without chargers."""
        if not self.arena.chargers:
            return None, False
        chargers = sorted(self.arena.chargers, key=lambda c: math.dist(c, me))
        for c in chargers:
            mine = math.dist(me, c)
            if not any(math.dist((s.x, s.y), c) <= min(CHARGER_BUSY_M, mine) for s in robots):
                self.queue_since = None
                return c, True
        self.queue_since = t if self.queue_since is None else self.queue_since
        if t - self.queue_since > self.config.wait_s:
            return chargers[0], True
        return self._stand_off(me, chargers[0], CHARGER_QUEUE_M), False

    def _unstick(self, pose, wheels: tuple[float, float], t: float, events: list[dict]) -> tuple[float, float]:
        """Escape a dead end: no 5 cm of progress for `STALL_S` (`BUMP_S` while the bumper
        touches something) → back off turning for a second."""
        if self.escape_until > t:
            return (-0.3 * self.config.max_speed_mps, 0.6 * self.config.max_speed_mps)
        # zero wheels may be a dead end; a search turning on the spot goes nowhere on purpose
        wants_to_move = self.task.behaviour not in (Behaviour.WAIT, Behaviour.DEAD) and not self._scanning(pose)
        if self.progress is None or math.dist(self.progress[:2], pose[:2]) > 0.05 or not wants_to_move:
            self.progress = (pose[0], pose[1], t)
            return wheels
        touching = _read(self.hw.contact.touching)
        if isinstance(touching, _Raised) or not isinstance(touching, (bool, np.bool_)):  # "no" or NaN is no reading:
            self._sensor_fault("contact", touching, events)  # a bumper that cannot be read counts as not touching
            touching = False
        else:
            self._device_ok("contact", events)
        limit = BUMP_S if touching else STALL_S
        if t - self.progress[2] > limit and self.task.behaviour not in (Behaviour.ENCIRCLE, Behaviour.RECHARGE):
            events.append({"event": "stalled", "behaviour": self.task.behaviour.value, "bumped": limit == BUMP_S})
            self.escape_until = t + 1.0
            self.progress = (pose[0], pose[1], t)
            if self.task.behaviour == Behaviour.PATROL:
                self.waypoint += 1
        return wheels

    def _scanning(self, me) -> bool:
        """True while a search stands at its place (within `SEARCH_REACH_M`) and turns to look round it."""
        task = self.task
        return (task.behaviour == Behaviour.SEARCH and task.target is not None
                and math.dist(me[:2], task.target) <= SEARCH_REACH_M)

    @staticmethod
    def _stand_off(me: tuple[float, float], goal: tuple[float, float], d: float) -> tuple[float, float]:
        dx, dy = me[0] - goal[0], me[1] - goal[1]
        n = math.hypot(dx, dy)
        if n <= d or n < 1e-9:
            return me
        return (goal[0] + dx / n * d, goal[1] + dy / n * d)

    def _patrol_goal(self, me: tuple[float, float]) -> tuple[float, float]:
        """Next corner of the patrol loop (over the own zone, then any taken-over zone)."""
        zones = (self.zone_id, *sorted(self.extra_zones))
        points = self._loops.get(zones)
        if points is None:
            points = [p for z in zones for p in patrol_waypoints(self.arena.zone(z), self.arena, 0.3)]
            self._loops[zones] = points
        self.waypoint %= len(points)
        if math.dist(me, points[self.waypoint]) < 0.15:
            self.waypoint = (self.waypoint + 1) % len(points)
            if self.waypoint == 0:
                self.passes += 1
        return points[self.waypoint]

    def _maybe_exchange(self, t: float, events: list[dict]) -> None:
        """After enough uneventful passes, ask a neighbour to swap zones."""
        cfg = self.config
        if (
            self.policy == "empathetic"
            and cfg.exchange_after_passes > 0
            and self.passes >= cfg.exchange_after_passes
            and self.request is None
            and not self.extra_zones
            and self.task.behaviour == Behaviour.PATROL
        ):
            self.request = (SignalType.ZONE_EXCHANGE_REQUEST, t)
            events.append({"event": "request", "signal": SignalType.ZONE_EXCHANGE_REQUEST.cli_name,
                           "passes": self.passes})


def bearing_to(pose: tuple[float, float, float], point: tuple[float, float]) -> float:
    """Bearing of `point` seen from `pose`, radians, positive to the left, in [-π, π)."""
    return wrap(math.atan2(point[1] - pose[1], point[0] - pose[0]) - pose[2])
