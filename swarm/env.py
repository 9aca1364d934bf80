"""A PettingZoo `ParallelEnv` over the same 2-D warehouse (for learning controllers).

One env step is one camera frame: every robot acts, then the world integrates
`steps_per_frame` physics steps. Perception is the geometric `oracle` or `channel`
stand-in, over the whole `fov_deg` every step (an episode's channel mode follows camera
mode's turret schedule, which needs the firmware's behaviours; here actions choose them);
channel mode samples the channel model and rat sightings table an episode of the same
config would (`channel_path`, `sightings_path`, else the shipped ones).
Actions are either a behaviour choice (`action_type="behaviour"`: patrol own zone, chase the
nearest rat, approach the nearest robot, go to a charger, stop), turned
into wheel speeds by the firmware's controllers, or wheel speeds directly
(`action_type="wheels"`, each in [-1, 1] × top speed). The team shares one reward: +1 per
rat neutralised, −1 per grain unit lost, −1 per battery that runs empty. A robot whose
battery is empty is terminated (and leaves `agents`); the episode ends when every rat is
neutralised (all terminated), at `duration_s` (all truncated) or when no robot is left.

Seeding follows Gymnasium: `reset(seed=s)` plays the episode of seed `s` and seeds the
generator that draws the episode seed of every later `reset()` without one; a first
`reset()` without a seed is `reset(seed=config.seed)`.

Observation of a robot, float32 (16,): battery, x / width, y / height, cos yaw, sin yaw;
nearest rat seen (flag, cos bearing, sin bearing, distance / range); nearest robot seen
(same four); nearest grain seen (flag, distance / range); share of rats still active.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from firmware.behaviours import patrol_waypoints, wheel_speeds
from ledcomm.errors import ConfigError, StateError
from swarm.config import EpisodeConfig, WorldConfig, episode_from_dict
from swarm.episode import load_channel, load_sightings
from swarm.sensing import GeometricPerception
from swarm.world import World2D

ENV_BEHAVIOURS: tuple[str, ...] = ("patrol", "chase", "approach", "recharge", "stop")
ACTION_TYPES: tuple[str, ...] = ("behaviour", "wheels")
OBS_SIZE = 16


class WarehouseEnv(ParallelEnv):
    """The warehouse as a parallel multi-agent environment.

    Args:
        config: episode configuration (`mode` must be oracle or channel; `duration_s`
            sets the truncation horizon), or a mapping for `episode_from_dict`.
        action_type: "behaviour" (Discrete) or "wheels" (Box).
        render_mode: None (no rendering).

    Raises:
        ConfigError: not a configuration, camera mode, an unknown action type, a render mode, or (channel mode)
            a channel model or rat sightings table that does not load.
    """

    metadata = {"name": "ledcomm_warehouse_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, config: EpisodeConfig | None = None, action_type: str = "behaviour",
                 render_mode: str | None = None) -> None:
        if config is None:
            config = EpisodeConfig(world=WorldConfig(robots=3, rats=2), duration_s=60.0)
        elif isinstance(config, dict):
            config = episode_from_dict(config)
        if not isinstance(config, EpisodeConfig):
            raise ConfigError(f"WarehouseEnv config: expected an EpisodeConfig, a mapping or None, "
                              f"got {type(config).__name__}")
        if config.mode == "camera":
            raise ConfigError("WarehouseEnv supports mode oracle or channel (camera mode renders too slowly to learn)")
        if action_type not in ACTION_TYPES:
            raise ConfigError(f"action_type {action_type!r} unknown; allowed: {', '.join(ACTION_TYPES)}")
        if render_mode is not None:
            raise ConfigError(f"render_mode {render_mode!r} unsupported: WarehouseEnv renders nothing (use None; "
                              "`ledcomm run` makes videos)")
        self.config = config
        # channel mode's error model and rat sightings table, as an episode loads them (a missing file fails here)
        self._channel = load_channel(config.channel_path)[0] if config.mode == "channel" else None
        self._sightings = load_sightings(config.sightings_path, config.world) if config.mode == "channel" else None
        self.action_type = action_type
        self.render_mode = render_mode
        self.possible_agents = [f"robot_{i}" for i in range(config.world.robots)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.max_steps = config.frames
        self.world: World2D | None = None
        self._episode_seeds: np.random.Generator | None = None  # draws the seed of each unseeded reset
        self._obs_spaces = {a: spaces.Box(-1.0, 1.0, shape=(OBS_SIZE,), dtype=np.float32) for a in self.possible_agents}
        self._act_spaces = {
            a: spaces.Discrete(len(ENV_BEHAVIOURS)) if action_type == "behaviour"
            else spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
            for a in self.possible_agents
        }

    def observation_space(self, agent: str) -> spaces.Box:
        """The same Box for every agent (one object per agent, as PettingZoo expects)."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        """Discrete(5) behaviours or Box(-1, 1, (2,)) wheel speeds."""
        return self._act_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode: the one of `seed`, or one drawn from the last seed given (see the module docstring).

        Raises:
            ConfigError: `seed` is not None or an integer >= 0.
        """
        if seed is None and self._episode_seeds is not None:
            seed = int(self._episode_seeds.integers(2**63))
        else:
            if seed is None:
                seed = self.config.seed
            elif isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ConfigError(f"reset: seed={seed!r} must be an integer >= 0 or None")
            seed = int(seed)
            self._episode_seeds = np.random.default_rng(seed)
        cfg = self.config
        seeds = np.random.SeedSequence(seed).spawn(3)
        self.rng_physics, self.rng_perception = np.random.default_rng(seeds[1]), np.random.default_rng(seeds[2])
        self.world = World2D(cfg.world, np.random.default_rng(seeds[0]))
        self.perception = GeometricPerception(self.world, cfg.mode, cfg.runtime.inspect_m, self._channel,
                                              sightings=self._sightings)
        self.agents = list(self.possible_agents)
        self.steps = 0
        self.waypoints = [0] * len(self.agents)
        self.commands = np.zeros((len(self.agents), 2))
        self.neutralised: set[int] = set()
        self._perceive()
        return self._observations(), {a: {} for a in self.agents}

    def _perceive(self) -> None:
        self.percepts, _ = self.perception.perceive([None] * len(self.possible_agents), self.neutralised,
                                                    self.rng_perception)
        self.neutralised = set()

    def _observations(self) -> dict[str, np.ndarray]:
        w, c = self.world, self.world.config
        out = {}
        for agent in self.agents:
            i = self._index[agent]
            obs = np.zeros(OBS_SIZE, dtype=np.float32)
            obs[0:5] = (w.battery[i], w.robot_pos[i, 0] / c.width_m, w.robot_pos[i, 1] / c.height_m,
                        math.cos(w.robot_yaw[i]), math.sin(w.robot_yaw[i]))
            p = self.percepts[i]
            for k, kind in ((5, "rat"), (9, "robot")):
                seen = p.of_kind(kind)
                if seen:
                    o = seen[0]
                    obs[k:k + 4] = (1.0, math.cos(o.bearing_rad), math.sin(o.bearing_rad),
                                    min(1.0, o.distance_m / c.range_m))
            grain = p.of_kind("grain")
            if grain:
                obs[13:15] = (1.0, min(1.0, grain[0].distance_m / c.range_m))
            obs[15] = w.rat_active.mean() if len(w.rat_active) else 0.0
            out[agent] = np.clip(obs, -1.0, 1.0)
        return out

    def _checked(self, agent: str, action):
        """`action` as `_wheels` takes it: a behaviour index, or a (left, right) pair of floats.

        Raises:
            ConfigError: the action is not in the agent's space (wheel speeds must also be finite).
        """
        space = self._act_spaces[agent]
        if self.action_type == "behaviour":
            if not isinstance(action, bool) and space.contains(action):
                return int(action)
            raise ConfigError(f"{agent} action {action!r} out of {space} "
                              f"(0..{space.n - 1}: {', '.join(ENV_BEHAVIOURS)})")
        try:
            a = np.asarray(action)
        except ValueError:  # a ragged nesting
            a = None
        if a is not None and a.shape == (2,) and a.dtype.kind in "iuf":
            left, right = a.tolist()
            if math.isfinite(left) and math.isfinite(right):  # beyond ±1 is clipped, as a motor driver does
                return min(max(left, -1.0), 1.0), min(max(right, -1.0), 1.0)
        raise ConfigError(f"{agent} action {action!r} is not a {space} action (two finite wheel speeds, "
                          "left and right; beyond [-1, 1] they are clipped)")

    def _wheels(self, i: int, action) -> tuple[float, float]:
        cfg, w = self.config, self.world
        top = cfg.world.robot_speed_mps
        if self.action_type == "wheels":
            return (action[0] * top, action[1] * top)
        name = ENV_BEHAVIOURS[action]
        pose = (float(w.robot_pos[i, 0]), float(w.robot_pos[i, 1]), float(w.robot_yaw[i]))
        p = self.percepts[i]
        grain = p.of_kind("grain")
        obstacles = np.array([(pose[0] + (o.distance_m + 0.15) * math.cos(pose[2] + o.bearing_rad),
                               pose[1] + (o.distance_m + 0.15) * math.sin(pose[2] + o.bearing_rad), 0.15)
                              for o in grain]).reshape(-1, 3)
        goal = None
        if name in ("chase", "approach"):
            seen = p.of_kind("rat" if name == "chase" else "robot")
            if seen:
                o = seen[0]
                goal = (pose[0] + o.distance_m * math.cos(pose[2] + o.bearing_rad),
                        pose[1] + o.distance_m * math.sin(pose[2] + o.bearing_rad))
        elif name == "recharge" and len(w.chargers):
            goal = tuple(min(w.chargers, key=lambda ch: math.dist(ch, pose[:2])))
        if name == "patrol" or (goal is None and name != "stop"):
            points = patrol_waypoints(w.map.zone(w.zones[i]), w.map, 0.3)
            goal = points[self.waypoints[i] % len(points)]
            if math.dist(goal, pose[:2]) < 0.15:
                self.waypoints[i] += 1
        if name == "stop":
            return (0.0, 0.0)
        return wheel_speeds(pose, goal, obstacles, w.map, self.config.runtime, arrive_m=0.05)

    def step(self, actions: dict):
        """Act, then advance one camera frame.

        Args:
            actions: agent → action for agents in `agents` (an agent left out keeps its last command).

        Raises:
            StateError: no episode yet, or it is over (call `reset()`).
            ConfigError: `actions` is not a mapping, names an agent not in `agents`, or holds an
                action outside that agent's space; nothing changes then.
        """
        if self.world is None:
            raise StateError("step: no episode yet; call reset() first")
        if not self.agents:
            raise StateError("step: episode over; call reset()")
        if not isinstance(actions, Mapping):
            raise ConfigError(f"step: actions must be a mapping agent -> action, got {type(actions).__name__}")
        live = set(self.agents)
        foreign = [str(a) for a in actions if a not in live]
        if foreign:
            raise ConfigError(f"step: actions for {', '.join(foreign)}, not among the agents in play "
                              f"({', '.join(self.agents)})")
        checked = [(self._index[a], self._checked(a, action)) for a, action in actions.items()]
        for i, action in checked:
            self.commands[i] = self._wheels(i, action)
        cfg, w = self.config, self.world
        reward = 0.0
        for _ in range(cfg.steps_per_frame):
            report = w.step(cfg.physics_dt_s, self.commands, self.rng_physics)
            reward += len(report.neutralised) - report.grain_eaten - len(report.depleted)
            for _rat, catchers in report.neutralised:
                self.neutralised.update(catchers)
        self.steps += 1
        self._perceive()
        done = w.goal_reached
        truncated = self.steps >= self.max_steps
        observations = self._observations()
        rewards = {a: float(reward) for a in self.agents}
        terminations = {a: bool(done or not w.alive[self._index[a]]) for a in self.agents}
        truncations = {a: bool(truncated and not terminations[a]) for a in self.agents}
        infos = {a: {"rats_left": int(w.rat_active.sum()), "grain_lost": float(w.grain_lost)} for a in self.agents}
        self.agents = [a for a in self.agents if not (terminations[a] or truncations[a])]
        return observations, rewards, terminations, truncations, infos

    def render(self) -> None:
        """No rendering (use `ledcomm run` for videos)."""
        return None

    def close(self) -> None:
        return None


def parallel_env(**kwargs) -> WarehouseEnv:
    """PettingZoo-style constructor."""
    return WarehouseEnv(**kwargs)
