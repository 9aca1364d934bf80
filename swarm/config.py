"""Configuration of a lab episode: the world, its rats and batteries, and the run itself.

Frozen dataclasses validated when built (`ConfigError` names the field and its range), so
a bad configuration fails before an episode starts. Defaults are the source model's
warehouse: 3 m × 3 m (4 m × 4 m from 6 robots on), robots at 0.25 m/s, rats at 0.15 m/s,
catch within 0.25 m for 2 s (1 s with two robots).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from firmware.config import RuntimeConfig, check_count, check_range
from ledcomm.cores import available_cores
from ledcomm.errors import ConfigError, document_fields, reject_unknown
from ledcomm.values import is_real

MODES: tuple[str, ...] = ("camera", "channel", "oracle")
POLICIES: tuple[str, ...] = ("egoistic", "empathetic")
MAX_RENDER_WORKERS = 8
"""Most render processes `camera` mode starts (each holds a pybullet scene, a detector and a decoder)."""
RUNTIME_FOLLOWS_WORLD = {"max_speed_mps": "robot_speed_mps", "catch_m": "catch_m", "radius_m": "robot_radius_m",
                         "wheel_base_m": "wheel_base_m"}
"""Runtime settings an episode takes from its world (the robots' body and the catch rule)."""
LAYOUT_MARGIN_M = 0.2
"""A random layout keeps robots and rats this far inside their zone or the arena (`swarm.world`)."""
GRAIN_MARGIN_M = 0.5
"""A random grain stack keeps this far from the walls besides its radius (`swarm.world`)."""
ANOMALY_KINDS: tuple[str, ...] = ("certain", "subtle", "false_alarm")
"""Grain colour anomalies: plainly discoloured; discoloured but only a close look tells;
looks odd from afar but is fine on a close look."""


@dataclass(frozen=True)
class RatConfig:
    """How rats move and eat.

    Attributes:
        speed_mps: top speed, m/s.
        radius_m: body radius, m.
        flee_m: a robot closer than this makes the rat run, m.
        wander_rad_s: heading noise while wandering, rad/√s.
        damage_per_s: grain units eaten per second while at a stack.
        seek_grain: True: rats head for the nearest grain when not fleeing.
    """

    speed_mps: float = 0.15
    radius_m: float = 0.05
    flee_m: float = 0.7
    wander_rad_s: float = 1.5
    damage_per_s: float = 0.02
    seek_grain: bool = True

    def __post_init__(self) -> None:
        check_range("rats", "speed_mps", self.speed_mps, 0.0, 5.0)
        check_range("rats", "radius_m", self.radius_m, 0.0, 1.0, open_lo=True)
        check_range("rats", "flee_m", self.flee_m, 0.0, 20.0)
        check_range("rats", "wander_rad_s", self.wander_rad_s, 0.0, 20.0)
        check_range("rats", "damage_per_s", self.damage_per_s, 0.0, 10.0)
        if not isinstance(self.seek_grain, bool):
            raise ConfigError(f"rats.seek_grain={self.seek_grain!r} must be true or false")


@dataclass(frozen=True)
class BatteryConfig:
    """Battery drain and charging (the prototype runs ~40 min).

    Attributes:
        runtime_s: seconds a full battery lasts driving at top speed.
        idle_share: share of the full-speed drain drawn when standing still (electronics, LEDs), [0, 1].
        charge_s: seconds from empty to full on a charger.
        initial: (low, high) range the starting charge is drawn from, in [0, 1].
    """

    runtime_s: float = 2400.0
    idle_share: float = 0.35
    charge_s: float = 600.0
    initial: tuple[float, float] = (0.7, 1.0)

    def __post_init__(self) -> None:
        check_range("battery", "runtime_s", self.runtime_s, 0.0, 1e7, open_lo=True)
        check_range("battery", "idle_share", self.idle_share, 0.0, 1.0)
        check_range("battery", "charge_s", self.charge_s, 0.0, 1e7, open_lo=True)
        object.__setattr__(self, "initial", _low_high("battery", "initial", self.initial, 0.0, 1.0))


@dataclass(frozen=True)
class Anomaly:
    """A grain colour anomaly that appears during the episode.

    Attributes:
        t_s: when it appears, seconds.
        grain: index of the stack.
        kind: one of `ANOMALY_KINDS`.
    """

    t_s: float
    grain: int
    kind: str

    def __post_init__(self) -> None:
        check_range("anomaly", "t_s", self.t_s, 0.0, 1e6)
        if isinstance(self.grain, bool) or not isinstance(self.grain, int):
            raise ConfigError(f"anomaly.grain={self.grain!r} must be a stack index (an integer)")
        if self.kind not in ANOMALY_KINDS:
            raise ConfigError(f"anomaly.kind={self.kind!r} unknown; allowed: {', '.join(ANOMALY_KINDS)}")


@dataclass(frozen=True)
class Placement:
    """Fixed starting positions (scenarios); a random layout is drawn where this is None.

    Attributes:
        robots: (x, y, yaw) per robot, metres / radians.
        rats: (x, y) per rat.
        grain: (x, y, radius) per stack.
        zones: patrol zone id per robot (default: robot i patrols zone i).
        battery: starting charge per robot (default: drawn from `BatteryConfig.initial`).
        rat_headings: initial heading per rat, radians (default: random).
    """

    robots: tuple[tuple[float, float, float], ...]
    rats: tuple[tuple[float, float], ...] = ()
    grain: tuple[tuple[float, float, float], ...] = ()
    zones: tuple[int, ...] | None = None
    battery: tuple[float, ...] | None = None
    rat_headings: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for name, what in (("robots", "(x, y, yaw)"), ("rats", "(x, y)"), ("grain", "(x, y, radius)")):
            if not isinstance(getattr(self, name), (tuple, list)):
                raise ConfigError(f"placement.{name}={getattr(self, name)!r}: expected a list of {what}")
            for i, pt in enumerate(getattr(self, name)):
                if not isinstance(pt, (tuple, list)) or len(pt) != len(what.split(",")):
                    raise ConfigError(f"placement.{name}[{i}]={pt!r}: expected {what}")
                for j, v in enumerate(pt):
                    check_range("placement", f"{name}[{i}][{j}]", v, -1e6, 1e6)
                if name == "grain":
                    check_range("placement", f"grain[{i}] radius", pt[2], 0.0, 1.0, open_lo=True)
        for name in ("zones", "battery", "rat_headings"):
            seq = getattr(self, name)
            if seq is not None and not isinstance(seq, (tuple, list)):
                raise ConfigError(f"placement.{name}={seq!r}: expected a list, one value per "
                                  f"{'rat' if name == 'rat_headings' else 'robot'}")
        for i, z in enumerate(self.zones or ()):
            if isinstance(z, bool) or not isinstance(z, int):
                raise ConfigError(f"placement.zones[{i}]={z!r} must be a zone id (an integer)")
        for i, yaw in enumerate(self.rat_headings or ()):
            check_range("placement", f"rat_headings[{i}]", yaw, -1e6, 1e6)
        # frozen, and hashable: tuples of the values checked, not the caller's lists (which could change after)
        for name in ("robots", "rats", "grain"):
            object.__setattr__(self, name, tuple(tuple(pt) for pt in getattr(self, name)))
        for name in ("zones", "battery", "rat_headings"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, tuple(getattr(self, name)))


@dataclass(frozen=True)
class WorldConfig:
    """The warehouse.

    Attributes:
        robots: number of robots, 1..64.
        rats: number of rats, 0..64.
        width_m, height_m: arena size; None picks 3 m (≤ 5 robots) or 4 m (more).
        grain_stacks: number of grain stacks (random layout), 0..20.
        grain_radius_m: (low, high) radius range of random stacks, m.
        chargers: charging stations (at the wall mid-points, then corners), 0..8.
        charger_radius_m: a robot whose centre is this close to a charger charges, m.
        robot_radius_m: robot body radius (prototype 1: Ø 14.9 cm), m.
        wheel_base_m: robot wheel base, m.
        robot_speed_mps: robot top speed, m/s.
        slip_sigma: relative wheel-slip noise (std of a multiplicative factor per wheel and step).
        catch_m: catch distance, centre to centre, m.
        catch_s: hold time for one robot, s.
        catch_pair_s: hold time with two or more robots within catch distance, s.
        fov_deg: camera field of view (prototype 1 turret: ~240°), degrees.
        range_m: farthest a camera sees a robot's tower (and grain, chargers), m.
        rat_range_m: farthest `oracle` mode sees a rat (small, low, often behind grain), m; also
            `channel` mode's when no measured rat sightings table is given (`swarm.sightings`).
        rat_near_m: nearest `channel` mode sees a rat, from the robot's centre, m (below `rat_range_m`), when no
            measured rat sightings table is given: closer, the rat's back is below the bottom of
            the picture (the rendered camera sits 16 cm up with a 47° vertical view;
            `swarm.scene.rat_blind_m` derives it). The cameras of `camera` mode have this blind
            zone by themselves; `oracle` sees every rat.
        camera_height_m: camera height above the floor, m (the rendered robot's: 16 cm).
        tower_height_m: height of the tower's middle row, m (the rendered robot's: 11 cm).
        ambient: room light relative to nominal, >= 0.
        anomaly_rate_per_s: chance per second per stack that a random anomaly appears.
        anomalies: scheduled anomalies.
        rat: rat behaviour.
        battery: battery model.
        placement: fixed layout, or None for a random one.
    """

    robots: int = 5
    rats: int = 4
    width_m: float | None = None
    height_m: float | None = None
    grain_stacks: int = 3
    grain_radius_m: tuple[float, float] = (0.12, 0.2)
    chargers: int = 2
    charger_radius_m: float = 0.1
    robot_radius_m: float = 0.0745
    wheel_base_m: float = 0.12
    robot_speed_mps: float = 0.25
    slip_sigma: float = 0.05
    catch_m: float = 0.25
    catch_s: float = 2.0
    catch_pair_s: float = 1.0
    fov_deg: float = 240.0
    range_m: float = 3.5
    rat_range_m: float = 1.5
    rat_near_m: float = 0.27
    camera_height_m: float = 0.16
    tower_height_m: float = 0.11
    ambient: float = 1.0
    anomaly_rate_per_s: float = 0.0
    anomalies: tuple[Anomaly, ...] = ()
    rat: RatConfig = field(default_factory=RatConfig)
    battery: BatteryConfig = field(default_factory=BatteryConfig)
    placement: Placement | None = None

    def __post_init__(self) -> None:
        o = "world"
        object.__setattr__(self, "robots", check_count(o, "robots", self.robots, 1, 64))
        object.__setattr__(self, "rats", check_count(o, "rats", self.rats, 0, 64))
        _of_type(o, "rat", self.rat, RatConfig)
        _of_type(o, "battery", self.battery, BatteryConfig)
        _of_type(o, "placement", self.placement, Placement, optional=True)
        if not isinstance(self.anomalies, (tuple, list)):
            raise ConfigError(f"world.anomalies must be a sequence of Anomaly, got {type(self.anomalies).__name__}")
        object.__setattr__(self, "anomalies", tuple(self.anomalies))  # frozen: a list becomes a tuple
        for i, a in enumerate(self.anomalies):
            _of_type(o, f"anomalies[{i}]", a, Anomaly)
        side = 3.0 if self.robots <= 5 else 4.0
        # which sides were left to the robot count (not a field: `with_overrides` reads it, `replace` drops it)
        object.__setattr__(self, "_auto_sides", (self.width_m is None, self.height_m is None))
        object.__setattr__(self, "width_m", side if self.width_m is None else self.width_m)
        object.__setattr__(self, "height_m", side if self.height_m is None else self.height_m)
        check_range(o, "width_m", self.width_m, 0.5, 50.0)
        check_range(o, "height_m", self.height_m, 0.5, 50.0)
        object.__setattr__(self, "grain_stacks", check_count(o, "grain_stacks", self.grain_stacks, 0, 20))
        object.__setattr__(self, "grain_radius_m", _low_high(o, "grain_radius_m", self.grain_radius_m, 0.0, 1.0,
                                                             open_lo=True))
        object.__setattr__(self, "chargers", check_count(o, "chargers", self.chargers, 0, 8))
        check_range(o, "charger_radius_m", self.charger_radius_m, 0.0, 1.0, open_lo=True)
        check_range(o, "robot_radius_m", self.robot_radius_m, 0.0, 1.0, open_lo=True)
        check_range(o, "wheel_base_m", self.wheel_base_m, 0.0, 1.0, open_lo=True)
        check_range(o, "robot_speed_mps", self.robot_speed_mps, 0.0, 5.0, open_lo=True)
        check_range(o, "slip_sigma", self.slip_sigma, 0.0, 0.5)
        check_range(o, "catch_m", self.catch_m, 0.0, 5.0, open_lo=True)
        check_range(o, "catch_s", self.catch_s, 0.0, 600.0)
        check_range(o, "catch_pair_s", self.catch_pair_s, 0.0, self.catch_s)
        check_range(o, "fov_deg", self.fov_deg, 0.0, 360.0, open_lo=True)
        check_range(o, "range_m", self.range_m, 0.0, 100.0, open_lo=True)
        check_range(o, "rat_range_m", self.rat_range_m, 0.0, self.range_m, open_lo=True)
        check_range(o, "rat_near_m", self.rat_near_m, 0.0, self.rat_range_m, open_hi=True)
        check_range(o, "camera_height_m", self.camera_height_m, 0.0, 2.0)
        check_range(o, "tower_height_m", self.tower_height_m, 0.0, 2.0)
        check_range(o, "ambient", self.ambient, 0.0, 100.0)
        check_range(o, "anomaly_rate_per_s", self.anomaly_rate_per_s, 0.0, 10.0)
        for a in self.anomalies:
            if not 0 <= a.grain < self.n_grain:
                raise ConfigError(f"anomaly.grain={a.grain} out of range 0..{self.n_grain - 1}")
        p = self.placement
        if p is not None:
            if len(p.robots) != self.robots:
                raise ConfigError(f"placement.robots has {len(p.robots)} poses for world.robots={self.robots}")
            if len(p.rats) != self.rats:
                raise ConfigError(f"placement.rats has {len(p.rats)} positions for world.rats={self.rats}")
            for name, pts in (("robots", p.robots), ("rats", p.rats), ("grain", p.grain)):
                for pt in pts:
                    if not (0 < pt[0] < self.width_m and 0 < pt[1] < self.height_m):
                        raise ConfigError(f"placement.{name}: ({pt[0]}, {pt[1]}) lies outside the arena")
            for name, seq, n in (("zones", p.zones, self.robots), ("battery", p.battery, self.robots),
                                 ("rat_headings", p.rat_headings, self.rats)):
                if seq is not None and len(seq) != n:
                    raise ConfigError(f"placement.{name} needs {n} values, got {len(seq)}")
            if p.battery is not None:
                for i, b in enumerate(p.battery):
                    check_range("placement", f"battery[{i}]", b, 0.0, 1.0)
            for i, z in enumerate(p.zones or ()):
                if not 0 <= z < self.robots:
                    raise ConfigError(f"placement.zones[{i}]={z}: the arena has zones 0..{self.robots - 1} "
                                      "(one per robot)")
        else:
            self._check_room()

    def _check_room(self) -> None:
        """A random layout needs room: each robot's zone, and the grain stacks inside their wall margin."""
        from firmware.config import grid_zones

        smallest = min(min(z.x1 - z.x0, z.y1 - z.y0) for z in grid_zones(self.width_m, self.height_m, self.robots))
        if smallest <= 2 * LAYOUT_MARGIN_M:
            raise ConfigError(f"world: {self.robots} robots in a {self.width_m:g} x {self.height_m:g} m arena get "
                              f"patrol zones {smallest:.2f} m across; a random layout needs more than "
                              f"{2 * LAYOUT_MARGIN_M:g} m (a larger arena or fewer robots)")
        need = 2 * (GRAIN_MARGIN_M + self.grain_radius_m[1])
        if self.grain_stacks and min(self.width_m, self.height_m) <= need:
            raise ConfigError(f"world: grain stacks of radius up to {self.grain_radius_m[1]:g} m need an arena "
                              f"wider than {need:g} m, got {self.width_m:g} x {self.height_m:g} m "
                              "(a larger arena, smaller stacks or grain_stacks: 0)")

    def check_step(self, dt, name: str) -> float:
        """A physics step of this world, `dt` seconds, as a float.

        Raises:
            ConfigError: `dt` (named `name`) is not a finite number > 0, or is so long that at top speed a body
                moves more than half the smallest radius in it (and could pass through another).
        """
        if not is_real(dt) or dt <= 0:
            raise ConfigError(f"{name}={dt!r} must be a finite number of seconds > 0")
        step_m = max(self.robot_speed_mps, self.rat.speed_mps) * dt
        body_m = min(self.robot_radius_m, self.rat.radius_m)
        if step_m > 0.5 * body_m:
            raise ConfigError(f"{name}={dt:g}: at top speed a body moves {step_m:.3g} m a step, more than half the "
                              f"smallest radius ({body_m:g} m), and could pass through another; use a shorter step")
        return float(dt)

    @property
    def n_grain(self) -> int:
        """Number of grain stacks (the placement's, or `grain_stacks`)."""
        return len(self.placement.grain) if self.placement is not None else self.grain_stacks


@dataclass(frozen=True)
class EpisodeConfig:
    """One episode.

    Attributes:
        world: the warehouse.
        runtime: robot runtime settings (catch distance and top speed follow `world`).
        mode: perception mode, one of `MODES`.
        policy: one of `POLICIES`.
        seed: seeds every random draw of the episode.
        duration_s: simulated seconds at most.
        physics_dt_s: fixed physics step, s.
        camera_hz: camera (and control) rate; a whole number of physics steps per frame.
        stop_at_goal: end when every rat is neutralised.
        resolution: (width, height) of robot cameras in `camera` mode, pixels.
        channel_path: a measured `channel.json` for `channel` mode, or None for the placeholder model.
        sightings_path: a measured `rat_sightings.json` for `channel` mode, or None for the shipped
            one (`swarm.sightings`; the geometric rule of `rat_near_m` and `rat_range_m` when none ships).
        detector: YOLO weights for `camera` mode, or None for the shipped detector.
        mirror_filter: the mirror-image filter behind `camera` mode's detector: `"shipped"` (the
            shipped one behind the shipped detector, none behind other weights), a weights path, or
            None (the detector's boxes as they come).
        detector_imgsz: the input size `camera` mode's detector runs at, a multiple of 32 (None: the
            size its weights were trained at; larger finds more small objects and takes longer).
        decoder: LED decoder for `camera` mode (`cnn`, `classical`, or a weights path), or None for the shipped cnn.
        name: scenario name, or "warehouse".
        render_workers: processes rendering `camera` mode's views (0: in the episode's own
            process; None: one per available core (`available_cores`), up to `MAX_RENDER_WORKERS`
            and the robot count, none on one core or for one robot). Changes the speed, never
            the result.
    """

    world: WorldConfig = field(default_factory=WorldConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)
    mode: str = "oracle"
    policy: str = "empathetic"
    seed: int = 0
    duration_s: float = 180.0
    physics_dt_s: float = 0.05
    camera_hz: float = 4.0
    stop_at_goal: bool = True
    resolution: tuple[int, int] = (320, 240)
    channel_path: str | None = None
    sightings_path: str | None = None
    detector: str | None = None
    mirror_filter: str | None = "shipped"
    detector_imgsz: int | None = None
    decoder: str | None = None
    name: str = "warehouse"
    render_workers: int | None = None

    def __post_init__(self) -> None:
        o = "episode"
        _of_type(o, "world", self.world, WorldConfig)
        _of_type(o, "runtime", self.runtime, RuntimeConfig)
        if self.mode not in MODES:
            raise ConfigError(f"episode.mode={self.mode!r} unknown; allowed: {', '.join(MODES)}")
        if self.policy not in POLICIES:
            raise ConfigError(f"episode.policy={self.policy!r} unknown; allowed: {', '.join(POLICIES)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"episode.seed={self.seed!r} must be an integer >= 0")
        check_range(o, "duration_s", self.duration_s, 0.0, 1e6, open_lo=True)
        check_range(o, "physics_dt_s", self.physics_dt_s, 0.0, 0.5, open_lo=True)
        check_range(o, "camera_hz", self.camera_hz, 0.0, 60.0, open_lo=True)
        steps = 1.0 / (self.camera_hz * self.physics_dt_s)
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ConfigError(
                f"episode.camera_hz={self.camera_hz} with physics_dt_s={self.physics_dt_s}: "
                "a camera frame must span a whole number of physics steps"
            )
        if self.frames < 1:
            raise ConfigError(f"episode.duration_s={self.duration_s} is shorter than one camera frame "
                              f"({self.frame_dt_s:g} s at camera_hz {self.camera_hz:g})")
        self.world.check_step(self.physics_dt_s, "episode.physics_dt_s")
        if self.frame_dt_s >= self.runtime.clock_jump_s:
            raise ConfigError(f"episode.camera_hz={self.camera_hz:g}: its control period ({self.frame_dt_s:g} s) must "
                              f"be shorter than runtime.clock_jump_s={self.runtime.clock_jump_s:g} (a longer step "
                              "reads as a clock glitch)")
        for name, kind in (("stop_at_goal", bool), ("name", str)):
            if not isinstance(getattr(self, name), kind):
                raise ConfigError(f"episode.{name}={getattr(self, name)!r} must be a {kind.__name__}")
        if self.mode == "camera":
            self._check_renderable()
        if self.mirror_filter is not None and not isinstance(self.mirror_filter, str):
            raise ConfigError(f"episode.mirror_filter={self.mirror_filter!r} must be \"shipped\", a path or null")
        if self.detector_imgsz is not None:
            from detectors.detector import check_imgsz

            try:
                check_imgsz(self.detector_imgsz)
            except ConfigError:
                raise ConfigError(f"episode.detector_imgsz={self.detector_imgsz!r} must be a multiple of 32 in "
                                  "32..1280, or null") from None
        for name in ("channel_path", "sightings_path", "detector", "decoder"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, str) or not value.strip()):  # "" read as the shipped one
                raise ConfigError(f"episode.{name}={value!r} must be a path (a non-empty string) or null")
        if self.render_workers is not None:
            if isinstance(self.render_workers, bool) or not isinstance(self.render_workers, int):
                raise ConfigError(f"episode.render_workers={self.render_workers!r} must be an integer or null")
            check_range(o, "render_workers", self.render_workers, 0, MAX_RENDER_WORKERS)
        if not isinstance(self.resolution, (tuple, list)) or len(self.resolution) != 2 or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in self.resolution
        ):
            raise ConfigError(f"episode.resolution={self.resolution!r} must be [width, height] in pixels")
        object.__setattr__(self, "resolution", tuple(self.resolution))
        w, h = self.resolution
        check_range(o, "resolution[0]", w, 16, 4096)
        check_range(o, "resolution[1]", h, 16, 4096)
        follow = {key: getattr(self.world, world_key) for key, world_key in RUNTIME_FOLLOWS_WORLD.items()}
        if any(getattr(self.runtime, key) != v for key, v in follow.items()):
            object.__setattr__(self, "runtime", replace(self.runtime, **follow))

    def _check_renderable(self) -> None:
        """`camera` mode renders the world in `sim_render`, whose arena builds only so many of each object."""
        problem = self.render_limit()
        if problem is not None:
            raise ConfigError(f"episode: camera mode {problem} (channel and oracle mode take more)")

    def render_limit(self) -> str | None:
        """What keeps `sim_render` from building this world ("renders at most 15 robots, got 20"), or None. Camera
        mode and the episode video render it."""
        from sim_render.config import ArenaConfig

        w = self.world
        for name, count, rule in (("robots", w.robots, "max_robots"), ("rats", w.rats, "max_rats"),
                                  ("grain stacks", w.n_grain, "max_grain"), ("chargers", w.chargers, "n_chargers")):
            most = ArenaConfig._RULES[rule][2]
            if count > most:
                return f"renders at most {most} {name}, got {count}"
        return None

    @property
    def steps_per_frame(self) -> int:
        """Physics steps per camera frame."""
        return round(1.0 / (self.camera_hz * self.physics_dt_s))

    @property
    def workers(self) -> int:
        """Render processes `camera` mode starts (`render_workers`, with None resolved for this machine)."""
        if self.render_workers is not None:
            return self.render_workers
        n = min(available_cores(), MAX_RENDER_WORKERS, self.world.robots)
        return n if n >= 2 else 0  # one worker would only add the hand-over to the same work

    @property
    def frames(self) -> int:
        """Camera frames the episode runs at most: the whole frames within `duration_s`."""
        return math.floor(self.duration_s / self.frame_dt_s + 1e-9)

    @property
    def frame_dt_s(self) -> float:
        """Seconds between camera frames (= control ticks)."""
        return self.steps_per_frame * self.physics_dt_s


def _low_high(owner: str, name: str, value, lo: float, hi: float, *, open_lo: bool = False) -> tuple[float, float]:
    """Check a [low, high] pair of numbers within [lo, hi] (`check_range` on each), low <= high; returns it as a
    tuple (a frozen config keeps no list of its caller's, which could change after the check)."""
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ConfigError(f"{owner}.{name}={value!r} must be [low, high]")
    a, b = (check_range(owner, f"{name}[{i}]", v, lo, hi, open_lo=open_lo) for i, v in enumerate(value))
    if a > b:
        raise ConfigError(f"{owner}.{name}=({a}, {b}): low must be <= high")
    return a, b


def _of_type(owner: str, name: str, value, cls: type, optional: bool = False) -> None:
    """Refuse a section of the wrong kind by name (a mapping where a `RatConfig` belongs, None for the battery)."""
    if not (isinstance(value, cls) or (optional and value is None)):
        article = "an" if cls.__name__[0] in "AEIOU" else "a"
        raise ConfigError(f"{owner}.{name} must be {article} {cls.__name__}{' or None' if optional else ''}, "
                          f"got {type(value).__name__}")


def with_overrides(config: EpisodeConfig, **changes) -> EpisodeConfig:
    """A copy of `config` with episode fields and `robots` / `rats` (world fields) changed.

    Raises:
        ConfigError: a field neither an episode's nor `robots` / `rats` (named), or a bad value.
    """
    world_keys = {"robots", "rats"}
    reject_unknown(changes, sorted({f.name for f in fields(EpisodeConfig)} - {"world"} | world_keys), "with_overrides")
    world_changes = {k: v for k, v in changes.items() if k in world_keys and v is not None}
    episode_changes = {k: v for k, v in changes.items() if k not in world_keys and v is not None}
    world = config.world
    if world_changes:
        if world.placement is not None:
            raise ConfigError("a scenario's robot and rat counts are fixed by its placement; drop --robots / --rats")
        auto_width, auto_height = world._auto_sides  # a side the robot count chose is chosen again
        kw = dict(world_changes)
        if auto_width:
            kw["width_m"] = None
        if auto_height:
            kw["height_m"] = None
        world = replace(world, **kw)
    return replace(config, world=world, **episode_changes)


def _tuples(value):
    """YAML lists → tuples, recursively (the frozen configs hold tuples)."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def episode_from_dict(data: dict) -> EpisodeConfig:
    """Build an `EpisodeConfig` from a (YAML) mapping; nested `world` (with `rat`, `battery`,
    `placement`, `anomalies`) and `runtime` sections; missing keys keep their defaults.

    Raises:
        ConfigError: unknown keys (named, with the allowed ones) or invalid values.
    """
    from firmware.config import build

    if not isinstance(data, dict):
        raise ConfigError(f"episode config: expected a mapping, got {type(data).__name__}")
    data = {k: _tuples(v) for k, v in data.items()}
    with document_fields("episode config"):  # a value of the wrong type deep inside is named, not a traceback
        world = dict(_mapping(data.pop("world", None), "world"))
        for key, cls in (("rat", RatConfig), ("battery", BatteryConfig)):
            if key in world:
                world[key] = build(cls, _mapping(world[key], f"world.{key}"), f"world.{key}")
        if world.get("placement") is not None:
            world["placement"] = build(Placement, _mapping(world["placement"], "world.placement"), "world.placement")
        if "anomalies" in world:
            if not isinstance(world["anomalies"], tuple):
                raise ConfigError(f"world.anomalies: expected a list, got {_yaml_kind(world['anomalies'])}")
            world["anomalies"] = tuple(build(Anomaly, _mapping(a, f"world.anomalies[{i}]"), f"world.anomalies[{i}]")
                                       for i, a in enumerate(world["anomalies"]))
        runtime_fields = _mapping(data.pop("runtime", None), "runtime")
        runtime = build(RuntimeConfig, runtime_fields, "runtime")
        world_config = build(WorldConfig, world, "world")
        for key, world_key in RUNTIME_FOLLOWS_WORLD.items():  # EpisodeConfig would overwrite them silently
            if key in runtime_fields and getattr(runtime, key) != getattr(world_config, world_key):
                raise ConfigError(f"runtime.{key}={runtime_fields[key]!r}: the robots' runtime takes it from "
                                  f"world.{world_key} ({getattr(world_config, world_key)}); set that instead")
        return build(EpisodeConfig, {**data, "world": world_config, "runtime": runtime}, "episode")


def _mapping(value, owner: str) -> dict:
    """A config section: a mapping (its lists made tuples), or {} for a missing one."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"{owner}: expected a mapping, got {_yaml_kind(value)}")
    return {k: _tuples(v) for k, v in value.items()}


def _yaml_kind(value) -> str:
    return "a list" if isinstance(value, (list, tuple)) else type(value).__name__


def load_episode_config(path) -> EpisodeConfig:
    """Read an episode configuration from a YAML file (`yaml.safe_load`).

    Raises:
        ConfigError: unreadable file, invalid YAML, or an invalid configuration.
    """
    return read_episode_config(path)[0]


def read_episode_config(path) -> tuple[EpisodeConfig, frozenset[str]]:
    """`load_episode_config`, and the top-level keys the file sets (what it chose, not left to the defaults).

    Raises:
        ConfigError: as `load_episode_config`.
    """
    from ledcomm.errors import in_file
    from ledcomm.yamlfile import load_yaml_mapping

    data = load_yaml_mapping(path, "episode config", empty_ok=True)
    with in_file(path):
        return episode_from_dict(data), frozenset(data)
