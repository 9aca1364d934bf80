"""The episode runner: the 2-D world and N robot runtimes in lockstep at fixed time steps.

Every camera frame (`camera_hz`), all robots perceive at once (batched in `camera` mode),
then each runtime ticks and sets its wheels; the world then integrates
`steps_per_frame` physics steps. Faults never stop the swarm: a robot whose perception
throws ticks on its last percept, frames that fail to decode reach the robot as
undecoded observations, and a robot whose battery runs empty goes dark; all are logged.

Random streams (layout, physics, perception, and one for the agents, which draw nothing yet: a
stream kept so that adding one leaves the others as they are) are spawned from the episode seed,
so the same configuration and seed give the same metrics and event log.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from agent.agent import Agent, AgentConfig
from agent.fuzzify import Readings, fuzzify_many
from agent.state import FuzzyState
from detectors.shipped import WEIGHTS_DIR
from firmware.percept import Percept
from firmware.runtime import FAULT_EVENTS, Runtime, TickRecord
from ledcomm.channel import ChannelModel, default_model
from ledcomm.message import Message
from swarm.backends import sim_hardware
from swarm.config import EpisodeConfig, WorldConfig
from swarm.sensing import MISSED, GeometricPerception, ReadStats
from swarm.sightings import RatSightings, SightingCounts
from swarm.world import World2D

TIMING_KEYS: tuple[str, ...] = ("physics", "perception", "render", "detect", "decode", "agent")

SHIPPED_CHANNEL = WEIGHTS_DIR / "channel.json"
"""The channel model `ledcomm bench` measured with the shipped decoder."""

SHIPPED_SIGHTINGS = WEIGHTS_DIR / "rat_sightings.json"
"""The rat sightings table `python -m swarm.sightings` measured in camera mode with the shipped weights."""


def load_channel(path: str | None) -> tuple[ChannelModel, str]:
    """Channel mode's model and where it came from.

    Args:
        path: a `channel.json`; None takes the shipped measured model, or the built-in
            placeholder when no measured model ships.
    """
    if path:
        return ChannelModel.load(path), str(path)
    if SHIPPED_CHANNEL.is_file():
        return ChannelModel.load(SHIPPED_CHANNEL), f"shipped {SHIPPED_CHANNEL.name} (measured by ledcomm bench)"
    return default_model(), "built-in placeholder (not measured)"


def load_sightings(path: str | None, world: WorldConfig) -> RatSightings:
    """Channel mode's rat sightings table (its `source` says where it came from).

    Args:
        path: a `rat_sightings.json`; None takes the shipped measured table, or the geometric
            rule of `world.rat_near_m` and `world.rat_range_m` when none ships.
    """
    if path:
        return RatSightings.load(path)
    if SHIPPED_SIGHTINGS.is_file():
        return RatSightings.load(SHIPPED_SIGHTINGS)
    return RatSightings.geometric(world.rat_near_m, world.rat_range_m)


@dataclass
class Trajectories:
    """Poses sampled at every camera frame.

    Attributes:
        t: (T,) seconds.
        robots: (T, N, 3) x, y, yaw.
        rats: (T, M, 2) x, y.
        rat_active: (T, M) bool.
        behaviours: T lists of N behaviour names.
        shown: T lists of N messages (str) or None.
    """

    t: list[float] = field(default_factory=list)
    robots: list[np.ndarray] = field(default_factory=list)
    rats: list[np.ndarray] = field(default_factory=list)
    rat_active: list[np.ndarray] = field(default_factory=list)
    behaviours: list[list[str]] = field(default_factory=list)
    shown: list[list[str | None]] = field(default_factory=list)


@dataclass
class EpisodeResult:
    """Everything an episode produced.

    Attributes:
        config: the configuration it ran.
        metrics: the metrics dict (see `Episode.metrics`).
        events: the event log, one dict per event, time-ordered.
        trajectories: sampled poses.
        world: the final world (grain, chargers, zones for plots).
    """

    config: EpisodeConfig
    metrics: dict
    events: list[dict]
    trajectories: Trajectories
    world: World2D


class Episode:
    """One episode, ready to run.

    Args:
        config: the episode configuration (validated already).
        perception: for `camera` mode, an object with `perceive(world, shown, neutralised, rng)
            -> (percepts, stats)` and a `timing` dict; None builds the mode's stand-in.
        recorder: optional callable `recorder(episode)` called every frame (e.g. a
            `swarm.scene.VideoRecorder`); its time is left out of the wall time.
    """

    def __init__(self, config: EpisodeConfig, perception=None, recorder=None) -> None:
        if not isinstance(config, EpisodeConfig):  # a mapping is `swarm.config.episode_from_dict`'s to read
            raise TypeError(f"an episode runs an EpisodeConfig, got {type(config).__name__} (a mapping: "
                            "swarm.config.episode_from_dict(...))")
        self.config = config
        seeds = np.random.SeedSequence(config.seed).spawn(4)
        self.rng_layout, self.rng_physics, self.rng_perception, self.rng_agents = (
            np.random.default_rng(s) for s in seeds
        )
        self.world = World2D(config.world, self.rng_layout)
        n = config.world.robots
        self.commands = np.zeros((n, 2))
        empathy = config.policy == "empathetic"
        self.runtimes = [
            Runtime(
                i,
                sim_hardware(self.world, i, self.commands),
                self.world.map,
                self.world.zones[i],
                config.runtime,
                config.policy,
                Agent(AgentConfig(capacity=config.runtime.memory, empathy=empathy)),
            )
            for i in range(n)
        ]
        self.fuzzify_params = self.runtimes[0].agent.config.fuzzify
        self.runtimes[0].agent.reward(FuzzyState.zeros())  # load the similarity code before the clock starts
        self.channel_source: str | None = None  # where channel mode's model came from (set by `_perception`)
        self.perception = perception if perception is not None else self._perception()
        self.recorder = recorder
        self.events: list[dict] = []
        self.traj = Trajectories()
        self.timing = dict.fromkeys(TIMING_KEYS, 0.0)
        self.counts = {"shown": 0, "read": 0, "misread": 0, "undecoded": 0, "missed": 0, "faults": 0, "stalls": 0}
        self.decisions = {"egoistic": 0, "empathetic": 0}
        self.rat_counts = SightingCounts()
        self.last: list[TickRecord | None] = [None] * n
        self.shown: list[Message | None] = [None] * n
        self.neutralised_by: set[int] = set()
        self.time_to_goal: float | None = None
        self.depletions = 0  # batteries run empty during the episode (one that starts empty is not counted)
        self.video_s = 0.0

    def _perception(self):
        """The mode's perception: rendered cameras + detectors, or a geometric stand-in."""
        cfg = self.config
        if cfg.mode == "camera":
            from swarm.camera import CameraPerception

            return CameraPerception(
                self.world,
                cfg.resolution,
                cfg.runtime.inspect_m,
                np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(5)[4]),
                behaviours=self.behaviours,
                detector=cfg.detector,
                mirror_filter=cfg.mirror_filter,
                detector_imgsz=cfg.detector_imgsz,
                decoder=cfg.decoder,
                workers=cfg.workers,
            )
        if cfg.mode == "oracle":
            return GeometricPerception(self.world, cfg.mode, cfg.runtime.inspect_m)
        channel, self.channel_source = load_channel(cfg.channel_path)
        return GeometricPerception(self.world, cfg.mode, cfg.runtime.inspect_m, channel,
                                   behaviours=self.behaviours, sightings=load_sightings(cfg.sightings_path, cfg.world))

    def behaviours(self) -> list[str]:
        """Every robot's current behaviour name (the turret schedule of camera and channel mode follows it)."""
        return [rt.task.behaviour.value for rt in self.runtimes]

    def _sightings_source(self) -> str | None:
        """Where channel mode's rat sightings table came from."""
        if self.config.mode != "channel":
            return None
        return self.perception.sightings.source

    def close(self) -> None:
        """Release what the perception holds (the pybullet scene in camera mode)."""
        close = getattr(self.perception, "close", None)
        if close is not None:
            close()

    # -- running -------------------------------------------------------------------------

    def log(self, event: str, t: float | None = None, **fields) -> None:
        """Append one event (time defaults to the world's)."""
        self.events.append({"t": round(self.world.time_s if t is None else t, 4), "event": event, **fields})

    def run(self, progress: bool = False) -> EpisodeResult:
        """Run to the goal or the duration; returns the result."""
        cfg = self.config
        frames = cfg.frames
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=round(frames * cfg.frame_dt_s, 4), unit="sim s", desc=f"{cfg.policy} {cfg.mode}",
                       leave=False)
        wall0 = time.perf_counter()
        for _ in range(frames):
            self.frame()
            if bar is not None:
                bar.update(round(cfg.frame_dt_s, 4))
            if self.time_to_goal is not None and cfg.stop_at_goal:
                break
        wall = time.perf_counter() - wall0 - self.video_s
        if bar is not None:
            bar.close()
        return EpisodeResult(cfg, self.metrics(wall), self.events, self.traj, self.world)

    def frame(self) -> None:
        """One camera frame: perceive, tick every runtime, then the physics steps."""
        cfg, w = self.config, self.world
        t0 = time.perf_counter()
        try:
            percepts, stats = self.perception.perceive(self.shown, self.neutralised_by, self.rng_perception)
        except Exception as err:  # noqa: BLE001 - a whole-batch failure: no robot sees anything this frame
            self.log("perception_error", error=str(err))
            self.counts["faults"] += 1
            percepts, stats = [None] * len(self.runtimes), ReadStats([])
        for i, p in enumerate(percepts):
            if isinstance(p, Exception):
                self.log("perception_error", robot=i, error=str(p))
                self.counts["faults"] += 1
                p = None
            if p is None:  # it sees nothing this frame, but a rat it held was neutralised all the same
                percepts[i] = Percept(neutralised=i in self.neutralised_by)
        self.neutralised_by = set()
        t1 = time.perf_counter()
        inner = 0.0  # camera mode times its render / detect / decode parts itself
        for extra in ("render", "detect", "decode"):
            part = getattr(self.perception, "timing", {}).pop(extra, 0.0)
            self.timing[extra] += part
            inner += part
        self.timing["perception"] += t1 - t0 - inner
        self._count_reads(stats)
        readings = [rt.sense(percepts[i]) for i, rt in enumerate(self.runtimes)]
        live = [i for i, r in enumerate(readings) if isinstance(r, Readings)]
        states = FuzzyState.many(fuzzify_many([readings[i] for i in live], self.fuzzify_params))
        for k, i in enumerate(live):
            readings[i] = self.runtimes[i].act(states[k])
        alive = w.alive.tolist()
        for i, record in enumerate(readings):
            self.last[i] = record
            shown = record.shown if alive[i] else None  # an empty battery powers no LEDs, whatever the runtime set
            if shown is not None and shown != self.shown[i]:
                self.counts["shown"] += 1
            self.shown[i] = shown
            for ev in record.events:
                name = ev.pop("event")
                if name == "decision":
                    self.decisions[ev["mode"]] += 1
                elif name in FAULT_EVENTS:
                    self.counts["faults"] += 1
                elif name == "stalled":
                    self.counts["stalls"] += 1
                self.log(name, t=record.t, robot=i, **ev)
        t2 = time.perf_counter()
        self.timing["agent"] += t2 - t1
        self._sample()
        if self.recorder is not None:  # the video is not part of the simulation: its time is kept apart
            self.recorder(self)
            self.video_s += time.perf_counter() - t2
        t3 = time.perf_counter()
        until_goal = cfg.stop_at_goal and self.time_to_goal is None  # the episode ends at the goal, mid-frame
        for report in w.advance(cfg.physics_dt_s, cfg.steps_per_frame, self.commands, self.rng_physics, until_goal):
            t = report.t_s
            for rat, catchers in report.neutralised:
                self.log("rat_neutralised", t=t, rat=rat, robots=list(catchers))
                self.neutralised_by.update(catchers)
            for r in report.depleted:
                self.log("battery_empty", t=t, robot=r)
                self.depletions += 1
                self.shown[r] = None  # dark from now on: no neighbour reads it in the next frame
            for g, kind in report.anomalies:
                self.log("grain_anomaly", t=t, grain=g, kind=kind)
            for r, level in report.charging:
                self.log("charging", t=t, robot=r, battery=round(level, 4))
            if self.time_to_goal is None and report.goal_reached:
                self.time_to_goal = t
                self.log("goal_reached", t=t)
        self.timing["physics"] += time.perf_counter() - t3

    def _count_reads(self, stats: ReadStats) -> None:
        self.rat_counts.add(stats.rats, stats.rats_unmatched)
        for _observer, shown, read, error in stats.reads:
            if read is None:
                self.counts["missed" if error == MISSED else "undecoded"] += 1
            elif read == shown:
                self.counts["read"] += 1
            else:
                self.counts["misread"] += 1

    def _sample(self) -> None:
        w, tr = self.world, self.traj
        tr.t.append(round(w.time_s, 4))
        tr.robots.append(np.concatenate([w.robot_pos, w.robot_yaw[:, None]], axis=1).copy())
        tr.rats.append(w.rat_pos.copy())
        tr.rat_active.append(w.rat_active.copy())
        tr.behaviours.append(self.behaviours())
        tr.shown.append([None if m is None else str(m) for m in self.shown])

    def metrics(self, wall_s: float) -> dict:
        """The episode's metrics (keys documented in `swarm.report.METRIC_KEYS`)."""
        cfg, w = self.config, self.world
        sim = float(w.time_s)
        total = sum(self.timing.values()) or 1.0
        return {
            "scenario": cfg.name,
            "seed": cfg.seed,
            "policy": cfg.policy,
            "mode": cfg.mode,
            "robots": cfg.world.robots,
            "rats": cfg.world.rats,
            "arena_m": [cfg.world.width_m, cfg.world.height_m],
            "goal_reached": self.time_to_goal is not None,
            "time_to_goal_s": None if self.time_to_goal is None else round(self.time_to_goal, 4),
            "duration_s": cfg.duration_s,
            "rats_neutralised": int((~w.rat_active).sum()),
            "grain_lost": round(float(w.grain_lost), 6),
            "battery_depletions": self.depletions,
            "messages_shown": self.counts["shown"],
            "messages_read": self.counts["read"],
            "messages_misread": self.counts["misread"],
            "messages_undecoded": self.counts["undecoded"],
            "towers_missed": self.counts["missed"],
            "decisions": dict(self.decisions),
            "faults": self.counts["faults"],
            "stalls": self.counts["stalls"],
            "camera": None if cfg.mode != "camera" else {
                "resolution": list(cfg.resolution), "detector": cfg.detector or "shipped",
                "detector_imgsz": self.perception.detector_imgsz, "mirror_filter": cfg.mirror_filter,
                "decoder": cfg.decoder or "shipped cnn"},
            "channel_model": self.channel_source,
            "rat_sightings": self.rat_counts.to_json(),
            "rat_sightings_model": self._sightings_source(),
            "sim_time_s": round(sim, 4),
            "wall_time_s": round(wall_s, 4),
            "real_time_factor": round(sim / wall_s, 3) if wall_s > 0 else None,
            "time_share": {k: round(v / total, 4) for k, v in self.timing.items()},
        }


def run_episode(config: EpisodeConfig, *, progress: bool = False, perception=None, recorder=None) -> EpisodeResult:
    """Build and run one episode (and release its resources)."""
    episode = Episode(config, perception, recorder)
    try:
        return episode.run(progress)
    finally:
        episode.close()
