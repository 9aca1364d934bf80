"""The 2-D warehouse: differential-drive robots, rats, grain, chargers, in numpy at a fixed step.

The same dynamics serve every perception mode; pybullet only receives the poses to
render them. One `World2D.step(dt, wheels, rng)` integrates wheel speeds with wheel-slip
noise, moves the rats (wander, seek grain, flee robots, eat), resolves circle and wall
collisions, counts catches, and drains or charges batteries.

The state lives in numpy arrays; the step itself is one function compiled with numba
(`_advance`), since a swarm of ten is too small for numpy's per-call cost to pay: the
random draws stay in numpy, in the order they always had, so a seed gives the same world.
It is compiled when this module is first imported (a few seconds; then cached beside the
source and loaded in a fraction of a second), so no episode's clock counts it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from firmware.config import ArenaMap, grid_zones
from ledcomm.errors import ConfigError
from ledcomm.values import check_rng
from swarm.config import ANOMALY_KINDS, GRAIN_MARGIN_M, LAYOUT_MARGIN_M, WorldConfig

NO_ANOMALY = -1

_GRAIN_TRIES = 200
"""Random positions tried for each grain stack of a random layout before the arena counts as full."""


@dataclass
class StepReport:
    """What happened during one physics step.

    Attributes:
        neutralised: (rat index, catcher robot indices) for rats caught this step.
        depleted: robots whose battery ran empty this step.
        grain_eaten: grain units eaten this step, summed over stacks.
        anomalies: (stack index, kind) of anomalies that appeared this step.
        charging: (robot, battery level after the step) of the robots that began to charge this step.
        t_s: the world's time after the step, seconds.
        goal_reached: whether the goal is reached after the step (`World2D.goal_reached`).
    """

    neutralised: list[tuple[int, tuple[int, ...]]] = field(default_factory=list)
    depleted: list[int] = field(default_factory=list)
    grain_eaten: float = 0.0
    anomalies: list[tuple[int, str]] = field(default_factory=list)
    charging: list[tuple[int, float]] = field(default_factory=list)
    t_s: float = 0.0
    goal_reached: bool = False


def charger_positions(width: float, height: float, n: int, inset: float = 0.2) -> tuple[tuple[float, float], ...]:
    """`n` charger spots: wall mid-points first (bottom, top, left, right), then corners."""
    spots = [
        (width / 2, inset), (width / 2, height - inset), (inset, height / 2), (width - inset, height / 2),
        (inset, inset), (width - inset, height - inset), (inset, height - inset), (width - inset, inset),
    ]
    return tuple(spots[:n])


_F1, _F2, _B1 = numba.float64[:], numba.float64[:, :], numba.boolean[:]  # any layout


@numba.njit(numba.float64(numba.float64), cache=True)
def _wrap(a: float) -> float:
    """`firmware.behaviours.wrap`, compiled for the step."""
    return (a + np.pi) % (2 * np.pi) - np.pi


@numba.njit(numba.types.Tuple((numba.int64[::1], numba.boolean[:, ::1], numba.int64[::1], numba.int64[::1],
                               numba.float64))(
    numba.float64, _F2, _F2, _F1, _F2, _F1, _F1, _B1, _F1, _B1, _B1, _F2, _F1, _B1, _B1, _F1, _F1, _F2, _F1, _F2,
    numba.types.UniTuple(numba.float64, 18), numba.boolean), cache=True)  # compiled (or loaded) on import
def _advance(dt, wheels, slip, noise, robot_pos, robot_yaw, robot_v, alive, battery, charging, contact,
             rat_pos, rat_yaw, rat_active, rat_eating, hold_s, pair_s, grain, grain_amount, chargers, params,
             seek_grain):
    """One physics step in place, compiled: robots, rats, collisions, catches, eating, batteries.

    `params` holds the world's numbers in the order `World2D.__init__` packs them; `slip` (N, 2)
    and `noise` (M,) are the step's standard-normal draws. Returns (the rats caught, catchers
    (M, N) bool, the robots whose battery ran empty, the robots that began to charge, grain eaten).
    """
    (top, wheel_base, robot_r, width, height, rat_speed, rat_r, flee_m, wander, damage, catch_m, catch_s,
     catch_pair_s, charger_r, idle_share, runtime_s, charge_s, slip_sigma) = params
    n, m, g_n = len(robot_pos), len(rat_pos), len(grain)
    # robots: differential drive with multiplicative wheel slip
    for i in range(n):
        go = 1.0 if alive[i] else 0.0
        left = min(max(wheels[i, 0], -top), top) * (1.0 + slip_sigma * slip[i, 0]) * go
        right = min(max(wheels[i, 1], -top), top) * (1.0 + slip_sigma * slip[i, 1]) * go
        v = 0.5 * (left + right)
        robot_yaw[i] = _wrap(robot_yaw[i] + (right - left) / wheel_base * dt)
        robot_pos[i, 0] += v * dt * np.cos(robot_yaw[i])
        robot_pos[i, 1] += v * dt * np.sin(robot_yaw[i])
        robot_v[i] = abs(v)
    # rats: wander, seek the nearest grain stack with grain left, flee live robots within flee_m
    any_live = False
    for g in range(g_n):
        any_live |= grain_amount[g] > 0
    for r in range(m):
        hx, hy = np.cos(rat_yaw[r]), np.sin(rat_yaw[r])
        fx = fy = 0.0
        fleeing = False
        for k in range(n):
            dx, dy = rat_pos[r, 0] - robot_pos[k, 0], rat_pos[r, 1] - robot_pos[k, 1]
            dist = np.hypot(dx, dy) + 1e-9
            if dist < flee_m and alive[k]:
                fleeing = True
                pull = (flee_m - dist) / flee_m
                fx += dx / dist * pull
                fy += dy / dist * pull
        speed = 0.5 * rat_speed
        wx, wy = hx, hy
        if seek_grain and any_live:
            best, best_d, bx, by = -1, np.inf, 0.0, 0.0
            for g in range(g_n):
                if grain_amount[g] > 0:
                    dx, dy = grain[g, 0] - rat_pos[r, 0], grain[g, 1] - rat_pos[r, 1]
                    d = np.hypot(dx, dy)
                    if d < best_d:
                        best, best_d, bx, by = g, d, dx, dy
            wx = 0.6 * (bx / (best_d + 1e-9)) + 0.4 * hx
            wy = 0.6 * (by / (best_d + 1e-9)) + 0.4 * hy
            rat_eating[r] = (best_d - grain[best, 2] - rat_r < 0.04) and not fleeing
            if rat_eating[r]:
                speed = 0.0
        if fleeing:
            x, y = rat_pos[r, 0], rat_pos[r, 1]
            norm = np.hypot(fx, fy) + 1e-9
            wx = fx / norm + 0.5 * (np.exp(-x / 0.15) - np.exp(-(width - x) / 0.15))
            wy = fy / norm + 0.5 * (np.exp(-y / 0.15) - np.exp(-(height - y) / 0.15))
            speed = rat_speed
        err = _wrap(np.arctan2(wy, wx) - rat_yaw[r])
        turn = min(max(err, -4 * dt), 4 * dt)
        rat_yaw[r] = _wrap(rat_yaw[r] + turn + wander * np.sqrt(dt) * noise[r])
        if rat_active[r]:
            rat_pos[r, 0] += speed * dt * np.cos(rat_yaw[r])
            rat_pos[r, 1] += speed * dt * np.sin(rat_yaw[r])
    # collisions: one relaxation pass, movers against movers, then against grain, then the walls
    b = n + int(rat_active.sum())
    movers = np.empty(b, dtype=np.int64)
    movers[:n] = np.arange(n)
    movers[n:] = n + np.flatnonzero(rat_active)
    pos = np.empty((b, 2))
    rad = np.empty(b)
    for a in range(b):
        src = movers[a]
        if src < n:
            pos[a, 0], pos[a, 1], rad[a] = robot_pos[src, 0], robot_pos[src, 1], robot_r
        else:
            pos[a, 0], pos[a, 1], rad[a] = rat_pos[src - n, 0], rat_pos[src - n, 1], rat_r
    touching = np.zeros(b, dtype=np.bool_)
    push = np.zeros((b, 2))
    for a in range(b):
        for c in range(b):
            if a != c:
                dx, dy = pos[a, 0] - pos[c, 0], pos[a, 1] - pos[c, 1]
                dist = np.sqrt(dx * dx + dy * dy)
                overlap = rad[a] + rad[c] - dist
                touching[a] = touching[a] or overlap > -0.005
                if overlap > 0 and dist > 1e-9:
                    share = 0.5 * overlap / dist
                    push[a, 0] += dx * share
                    push[a, 1] += dy * share
                elif overlap > 0:  # on the same point: apart along x, the lower index to the right
                    push[a, 0] += 0.5 * overlap if a < c else -0.5 * overlap
    pos += push
    push[:] = 0.0
    for a in range(b):
        for g in range(g_n):
            dx, dy = pos[a, 0] - grain[g, 0], pos[a, 1] - grain[g, 1]
            dist = np.sqrt(dx * dx + dy * dy)
            overlap = rad[a] + grain[g, 2] - dist
            touching[a] = touching[a] or overlap > -0.005
            if overlap > 0 and dist > 1e-9:
                share = overlap / dist
                push[a, 0] += dx * share
                push[a, 1] += dy * share
            elif overlap > 0:  # at the stack's centre: out along x
                push[a, 0] += overlap
    pos += push
    for a in range(b):
        lo, hi_x, hi_y = rad[a], width - rad[a], height - rad[a]
        touching[a] = (touching[a] or pos[a, 0] <= lo + 0.005 or pos[a, 0] >= hi_x - 0.005
                       or pos[a, 1] <= lo + 0.005 or pos[a, 1] >= hi_y - 0.005)
        x, y = min(max(pos[a, 0], lo), hi_x), min(max(pos[a, 1], lo), hi_y)
        src = movers[a]
        if src < n:
            robot_pos[src, 0], robot_pos[src, 1] = x, y
            contact[src] = touching[a]
        else:
            rat_pos[src - n, 0], rat_pos[src - n, 1] = x, y
    # catches: a rat held within catch_m by one robot for catch_s, or by two at once for catch_pair_s
    caught = np.zeros(m, dtype=np.bool_)
    catchers = np.zeros((m, n), dtype=np.bool_)
    for r in range(m if rat_active.any() else 0):
        if not rat_active[r]:
            hold_s[r] = 0.0
            pair_s[r] = 0.0
            continue
        count = 0
        for k in range(n):
            if alive[k] and np.hypot(rat_pos[r, 0] - robot_pos[k, 0], rat_pos[r, 1] - robot_pos[k, 1]) <= catch_m:
                catchers[r, k] = True
                count += 1
        hold_s[r] = hold_s[r] + dt if count > 0 else 0.0
        pair_s[r] = pair_s[r] + dt if count >= 2 else 0.0
        if (count > 0 and hold_s[r] >= catch_s - 1e-9) or (count >= 2 and pair_s[r] >= catch_pair_s - 1e-9):
            rat_active[r] = False
            rat_eating[r] = False
            caught[r] = True
    # eating: each eating rat bites the stack whose surface is nearest
    eaten = 0.0
    for r in range(m):
        if rat_eating[r] and rat_active[r] and g_n:
            best, best_d = 0, np.inf
            for g in range(g_n):
                d = np.hypot(grain[g, 0] - rat_pos[r, 0], grain[g, 1] - rat_pos[r, 1]) - grain[g, 2]
                if d < best_d:
                    best, best_d = g, d
            bite = min(damage * dt, grain_amount[best])
            grain_amount[best] -= bite
            eaten += bite
    # batteries: drain with motion, charge on a charger
    depleted = np.zeros(n, dtype=np.bool_)
    started = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        on = False
        for h in range(len(chargers)):
            on |= np.hypot(robot_pos[i, 0] - chargers[h, 0], robot_pos[i, 1] - chargers[h, 1]) <= charger_r
        started[i] = on and alive[i] and not charging[i]
        charging[i] = on and alive[i]  # a full battery on a charger stays full, and stays charging
        if charging[i]:
            level = battery[i] + dt / charge_s
        elif alive[i]:
            level = battery[i] - (idle_share + (1.0 - idle_share) * robot_v[i] / top) / runtime_s * dt
        else:
            level = battery[i]
        battery[i] = min(max(level, 0.0), 1.0)
        if alive[i] and not battery[i] > 0.0:
            alive[i] = False
            depleted[i] = True
    return np.flatnonzero(caught), catchers, np.flatnonzero(depleted), np.flatnonzero(started), eaten


@numba.njit(numba.types.Tuple((numba.int64, numba.int64[::1], numba.boolean[:, ::1], numba.int64[::1],
                               numba.boolean[:, ::1], numba.float64[:, ::1], numba.float64[::1], numba.boolean[::1]))(
    numba.float64, numba.int64, _F2, numba.float64[:, :, :], _F2, _F2, _F1, _F1, _B1, _F1, _B1, _B1, _F2, _F1, _B1,
    _B1, _F1, _F1, _F2, _F1, _F2, numba.types.UniTuple(numba.float64, 18), numba.boolean, numba.boolean),
    cache=True)  # compiled (or loaded) on import
def _advance_steps(dt, steps, wheels, slips, noises, robot_pos, robot_yaw, robot_v, alive, battery, charging, contact,
                   rat_pos, rat_yaw, rat_active, rat_eating, hold_s, pair_s, grain, grain_amount, chargers, params,
                   seek_grain, until_goal):
    """`steps` calls of `_advance` with the same wheels, compiled: `slips` (S, N, 2) and `noises` (S, M) are
    each step's draws; with `until_goal` it stops after the step that leaves no rat active.

    Returns (steps run, the step each rat was caught in or -1, its catchers then (M, N) bool, the step each
    battery ran empty in or -1, (S, N) bool the robots that began to charge in each step, (S, N) the battery
    levels after each step, (S,) grain eaten in each step, (S,) bool whether the goal is reached after it).
    A rat is caught and a battery runs empty at most once.
    """
    n, m = len(robot_pos), len(rat_pos)
    caught_in, catchers_then = np.full(m, -1, np.int64), np.zeros((m, n), np.bool_)
    empty_in = np.full(n, -1, np.int64)
    began, levels = np.zeros((steps, n), np.bool_), np.zeros((steps, n))
    eaten, goal = np.zeros(steps), np.zeros(steps, np.bool_)
    for s in range(steps):
        caught, catchers, depleted, started, eaten[s] = _advance(
            dt, wheels, slips[s], noises[s], robot_pos, robot_yaw, robot_v, alive, battery, charging, contact,
            rat_pos, rat_yaw, rat_active, rat_eating, hold_s, pair_s, grain, grain_amount, chargers, params,
            seek_grain)
        for r in caught:
            caught_in[r] = s
            catchers_then[r] = catchers[r]
        for i in depleted:
            empty_in[i] = s
        for i in started:
            began[s, i] = True
        levels[s] = battery
        goal[s] = m > 0 and not rat_active.any()
        if until_goal and goal[s]:
            return s + 1, caught_in, catchers_then, empty_in, began, levels, eaten, goal
    return steps, caught_in, catchers_then, empty_in, began, levels, eaten, goal


class World2D:
    """State and dynamics of one warehouse.

    Arrays (N robots, M rats, G stacks):
        robot_pos (N, 2) m, robot_yaw (N,) rad, robot_v (N,) m/s, battery (N,) in [0, 1],
        alive (N,) bool, contact (N,) bool, charging (N,) bool;
        rat_pos (M, 2), rat_yaw (M,), rat_active (M,) bool, hold_s (M,) s held by any robot, pair_s (M,) s
        held by two or more at once;
        grain (G, 3) x, y, radius; grain_amount (G,) units; anomaly (G,) kind index or -1.

    Args:
        config: the world configuration.
        rng: draws the random layout (when `config.placement` is None).
    """

    def __init__(self, config: WorldConfig, rng: np.random.Generator) -> None:
        if not isinstance(config, WorldConfig):
            raise TypeError(f"World2D takes a WorldConfig, got {type(config).__name__}")
        check_rng(rng)
        self.config = config
        w, h = config.width_m, config.height_m
        n, m = config.robots, config.rats
        chargers = charger_positions(w, h, config.chargers)
        self.chargers = np.array(chargers, dtype=float).reshape(-1, 2)
        zones = grid_zones(w, h, n)
        self.map = ArenaMap(w, h, zones, chargers)
        p = config.placement
        if p is not None:
            self.grain = np.array(p.grain, dtype=float).reshape(-1, 3)
            self.robot_pos = np.array([r[:2] for r in p.robots], dtype=float)
            self.robot_yaw = np.array([r[2] for r in p.robots], dtype=float)
            self.rat_pos = np.array(p.rats, dtype=float).reshape(-1, 2)
            self.rat_yaw = (
                np.array(p.rat_headings, dtype=float) if p.rat_headings is not None else rng.uniform(-np.pi, np.pi, m)
            )
            self.zones = tuple(p.zones) if p.zones is not None else tuple(range(n))
            battery = np.array(p.battery, dtype=float) if p.battery is not None else None
        else:
            self.grain = self._random_grain(rng)
            self.zones = tuple(range(n))
            self.robot_pos = np.array([self._free_point(rng, self.map.zone(z), 0.25) for z in self.zones])
            self.robot_yaw = rng.uniform(-np.pi, np.pi, n)
            self.rat_pos = np.array([self._free_point(rng, None, 0.6) for _ in range(m)]).reshape(-1, 2)
            self.rat_yaw = rng.uniform(-np.pi, np.pi, m)
            battery = None
        if battery is None:
            battery = rng.uniform(*config.battery.initial, n)
        self.battery = battery
        self.robot_v = np.zeros(n)
        self.alive = self.battery > 0
        self.contact = np.zeros(n, dtype=bool)
        self.charging = np.zeros(n, dtype=bool)
        self.rat_active = np.ones(m, dtype=bool)
        self.hold_s = np.zeros(m)
        self.pair_s = np.zeros(m)
        self.grain_amount = np.ones(len(self.grain))
        self.anomaly = np.full(len(self.grain), NO_ANOMALY)
        self.time_s = 0.0
        self.grain_lost = 0.0
        self.rat_eating = np.zeros(m, dtype=bool)
        self._pending = sorted(config.anomalies, key=lambda a: a.t_s)
        rc, b = config.rat, config.battery
        self._params = tuple(float(v) for v in (
            config.robot_speed_mps, config.wheel_base_m, config.robot_radius_m, w, h, rc.speed_mps, rc.radius_m,
            rc.flee_m, rc.wander_rad_s, rc.damage_per_s, config.catch_m, config.catch_s, config.catch_pair_s,
            config.charger_radius_m, b.idle_share, b.runtime_s, b.charge_s, config.slip_sigma))

    # -- layout ------------------------------------------------------------------------------

    def _random_grain(self, rng: np.random.Generator) -> np.ndarray:
        c = self.config
        stacks: list[tuple[float, float, float]] = []
        for _ in range(c.grain_stacks):
            for _try in range(_GRAIN_TRIES):
                r = float(rng.uniform(*c.grain_radius_m))
                x = float(rng.uniform(GRAIN_MARGIN_M + r, c.width_m - GRAIN_MARGIN_M - r))
                y = float(rng.uniform(GRAIN_MARGIN_M + r, c.height_m - GRAIN_MARGIN_M - r))
                clear = all(math.dist((x, y), s[:2]) > r + s[2] + 0.45 for s in stacks)
                clear &= all(math.dist((x, y), ch) > r + 0.35 for ch in self.chargers)
                if clear:
                    stacks.append((x, y, r))
                    break
            else:
                raise ConfigError(
                    f"world.grain_stacks={c.grain_stacks}: only {len(stacks)} stacks fit in the {c.width_m:g} x "
                    f"{c.height_m:g} m arena ({_GRAIN_TRIES} random tries for the next one; stacks keep 0.45 m "
                    "apart and clear of the chargers): fewer stacks, smaller ones or a larger arena")
        return np.array(stacks, dtype=float).reshape(-1, 3)

    def _free_point(self, rng: np.random.Generator, zone, clearance: float) -> tuple[float, float]:
        c = self.config
        x0, y0, x1, y1 = (zone.x0, zone.y0, zone.x1, zone.y1) if zone is not None else (0, 0, c.width_m, c.height_m)
        best, best_gap = None, -math.inf
        for _ in range(500):
            m = LAYOUT_MARGIN_M
            pt = (float(rng.uniform(x0 + m, x1 - m)), float(rng.uniform(y0 + m, y1 - m)))
            gap = min((math.dist(pt, g[:2]) - g[2] - 0.2 for g in self.grain), default=math.inf)
            if zone is None:
                gap = min(gap, min((math.dist(pt, r) - clearance for r in getattr(self, "robot_pos", [])),
                                   default=math.inf))
            if gap > 0:
                return pt
            if gap > best_gap:
                best, best_gap = pt, gap
        return best  # none clears everything: the try that came closest (a crowded arena; collisions push it clear)

    # -- dynamics ----------------------------------------------------------------------------

    def step(self, dt: float, wheels: np.ndarray, rng: np.random.Generator) -> StepReport:
        """Advance the world by `dt` seconds.

        Args:
            dt: step, seconds.
            wheels: (N, 2) commanded (left, right) wheel speeds, m/s (clipped to the top
                speed by the motor driver).
            rng: wheel slip, rat wander and random anomalies.

        Raises:
            ConfigError: `dt` is not a step of this world (`WorldConfig.check_step`), or `wheels` is not
                (N, 2) real numbers, finite.
        """
        dt = self.config.check_step(dt, "dt")
        wheels = self._checked_wheels(wheels)
        c, report = self.config, StepReport()
        self.time_s += dt
        self._anomalies(dt, rng, report)
        n = len(wheels)  # one draw: the wheel slip (N, 2), then the rats' wander (M,), as two draws in a row give
        draws = rng.standard_normal(2 * n + len(self.rat_pos))
        slip, noise = draws[:2 * n].reshape(n, 2), draws[2 * n:]
        caught, catchers, depleted, started, eaten = _advance(
            dt, wheels, slip, noise, self.robot_pos, self.robot_yaw, self.robot_v, self.alive, self.battery,
            self.charging, self.contact, self.rat_pos, self.rat_yaw, self.rat_active, self.rat_eating, self.hold_s,
            self.pair_s, self.grain, self.grain_amount, self.chargers, self._params, bool(c.rat.seek_grain))
        report.neutralised.extend((r, tuple(np.flatnonzero(catchers[r]).tolist())) for r in caught.tolist())
        report.depleted.extend(depleted.tolist())
        report.charging.extend((i, float(self.battery[i])) for i in started.tolist())
        self.grain_lost += eaten
        report.grain_eaten = eaten
        report.t_s, report.goal_reached = self.time_s, self.goal_reached
        return report

    def advance(self, dt: float, steps: int, wheels: np.ndarray, rng: np.random.Generator,
                until_goal: bool = False) -> list[StepReport]:
        """`steps` calls of `step` with the same wheels (what an episode runs between two camera frames),
        stopping after the step that reaches the goal with `until_goal`: the same draws, states and reports.

        Where no anomaly can appear in them (none scheduled, no random ones) the steps run in one compiled
        call, with the draws of all of them taken first (so `until_goal` may leave drawn numbers unused).

        Raises:
            ConfigError: `dt` is not a step of this world (`WorldConfig.check_step`), or `wheels` is not
                (N, 2) real numbers, finite.
            ValueError: `steps` is not a positive integer.
        """
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
            raise ValueError(f"advance: steps must be a positive integer, got {steps!r}")
        steps = int(steps)
        dt = self.config.check_step(dt, "dt")
        if self._pending or (self.config.anomaly_rate_per_s > 0 and len(self.grain)):
            reports: list[StepReport] = []
            for _ in range(steps):
                reports.append(self.step(dt, wheels, rng))
                if until_goal and reports[-1].goal_reached:
                    break
            return reports
        wheels = self._checked_wheels(wheels)
        n, m = len(wheels), len(self.rat_pos)
        draws = rng.standard_normal((steps, 2 * n + m))  # each step's slip (N, 2), then wander (M,), as `step`
        done, caught_in, catchers_then, empty_in, began, levels, eaten, goal = _advance_steps(
            dt, steps, wheels, draws[:, :2 * n].reshape(steps, n, 2), draws[:, 2 * n:], self.robot_pos,
            self.robot_yaw, self.robot_v, self.alive, self.battery, self.charging, self.contact, self.rat_pos,
            self.rat_yaw, self.rat_active, self.rat_eating, self.hold_s, self.pair_s, self.grain, self.grain_amount,
            self.chargers, self._params, bool(self.config.rat.seek_grain), until_goal)
        caught_in, empty_in = caught_in.tolist(), empty_in.tolist()
        reports = []
        for s, (grain_eaten, reached, started, level) in enumerate(zip(
                eaten[:done].tolist(), goal[:done].tolist(), began[:done].tolist(), levels[:done].tolist(),
                strict=True)):
            self.time_s += dt
            self.grain_lost += grain_eaten
            reports.append(StepReport(
                neutralised=[(r, tuple(np.flatnonzero(catchers_then[r]).tolist()))
                             for r, when in enumerate(caught_in) if when == s],
                depleted=[i for i, when in enumerate(empty_in) if when == s],
                grain_eaten=grain_eaten,
                charging=[(i, level[i]) for i, on in enumerate(started) if on],
                t_s=self.time_s,
                goal_reached=reached))
        return reports

    def _checked_wheels(self, wheels: np.ndarray) -> np.ndarray:
        """`wheels` as a C-contiguous float (N, 2) array.

        Raises:
            ConfigError: not (N, 2) real numbers (strings, ragged lists, complex numbers), or a speed that is not
                finite.
        """
        try:
            given = np.asarray(wheels)
        except ValueError:  # ragged
            given = None
        if given is None or given.dtype.kind not in "fiub":
            what = "a ragged list" if given is None else f"an array of dtype {given.dtype}"
            raise ConfigError(f"wheels: expected (N, 2) real numbers, got {what}")
        wheels = np.ascontiguousarray(given, dtype=float)
        if wheels.shape != (len(self.robot_pos), 2):  # the compiled step does not check its indices
            raise ConfigError(f"wheels: shape {wheels.shape}, expected ({len(self.robot_pos)}, 2)")
        if not np.isfinite(wheels).all():  # the compiled step would carry NaN into every pose it touches
            bad = np.flatnonzero(~np.isfinite(wheels).all(axis=1)).tolist()
            raise ConfigError(f"wheels: non-finite speeds for robots {bad}: {wheels[bad].tolist()}")
        return wheels

    def _anomalies(self, dt: float, rng: np.random.Generator, report: StepReport) -> None:
        while self._pending and self._pending[0].t_s <= self.time_s:
            a = self._pending.pop(0)
            self.anomaly[a.grain] = ANOMALY_KINDS.index(a.kind)
            report.anomalies.append((a.grain, a.kind))
        rate = self.config.anomaly_rate_per_s
        if rate > 0 and len(self.grain):
            fresh = (rng.random(len(self.grain)) < rate * dt) & (self.anomaly == NO_ANOMALY)
            for g in np.flatnonzero(fresh):
                kind = int(rng.integers(len(ANOMALY_KINDS)))
                self.anomaly[g] = kind
                report.anomalies.append((int(g), ANOMALY_KINDS[kind]))

    # -- queries -----------------------------------------------------------------------------

    @property
    def goal_reached(self) -> bool:
        """True when there were rats and every one is neutralised."""
        return len(self.rat_active) > 0 and not self.rat_active.any()
