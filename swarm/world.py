"""The 2-D warehouse: differential-drive robots, rats, grain, chargers, in numpy at a fixed step.

The same dynamics serve every perception mode; pybullet only receives the poses to
render them. One `World2D.step(dt, wheels, rng)` integrates wheel speeds with wheel-slip
noise, moves the rats (wander, seek grain, flee robots, eat), resolves circle and wall
collisions, counts catches, and drains or charges batteries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from firmware.config import ArenaMap, grid_zones
from swarm.config import ANOMALY_KINDS, WorldConfig

NO_ANOMALY = -1


@dataclass
class StepReport:
    """What happened during one physics step.

    Attributes:
        neutralised: (rat index, catcher robot indices) for rats caught this step.
        depleted: robots whose battery ran empty this step.
        grain_eaten: grain units eaten this step, summed over stacks.
        anomalies: (stack index, kind) of anomalies that appeared this step.
    """

    neutralised: list[tuple[int, tuple[int, ...]]] = field(default_factory=list)
    depleted: list[int] = field(default_factory=list)
    grain_eaten: float = 0.0
    anomalies: list[tuple[int, str]] = field(default_factory=list)


def charger_positions(width: float, height: float, n: int, inset: float = 0.2) -> tuple[tuple[float, float], ...]:
    """`n` charger spots: wall mid-points first (bottom, top, left, right), then corners."""
    spots = [
        (width / 2, inset), (width / 2, height - inset), (inset, height / 2), (width - inset, height / 2),
        (inset, inset), (width - inset, height - inset), (inset, height - inset), (width - inset, inset),
    ]
    return tuple(spots[:n])


class World2D:
    """State and dynamics of one warehouse.

    Arrays (N robots, M rats, G stacks):
        robot_pos (N, 2) m, robot_yaw (N,) rad, robot_v (N,) m/s, battery (N,) in [0, 1],
        alive (N,) bool, contact (N,) bool, charging (N,) bool;
        rat_pos (M, 2), rat_yaw (M,), rat_active (M,) bool, hold_s (M,);
        grain (G, 3) x, y, radius; grain_amount (G,) units; anomaly (G,) kind index or -1.

    Args:
        config: the world configuration.
        rng: draws the random layout (when `config.placement` is None).
    """

    def __init__(self, config: WorldConfig, rng: np.random.Generator) -> None:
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
        self.grain_amount = np.ones(len(self.grain))
        self.anomaly = np.full(len(self.grain), NO_ANOMALY)
        self.time_s = 0.0
        self.grain_lost = 0.0
        self.rat_eating = np.zeros(m, dtype=bool)
        self._pending = sorted(config.anomalies, key=lambda a: a.t_s)

    # -- layout ------------------------------------------------------------------------------

    def _random_grain(self, rng: np.random.Generator) -> np.ndarray:
        c = self.config
        stacks: list[tuple[float, float, float]] = []
        for _ in range(c.grain_stacks):
            for _try in range(200):
                r = float(rng.uniform(*c.grain_radius_m))
                x = float(rng.uniform(0.5 + r, c.width_m - 0.5 - r))
                y = float(rng.uniform(0.5 + r, c.height_m - 0.5 - r))
                clear = all(math.dist((x, y), s[:2]) > r + s[2] + 0.45 for s in stacks)
                clear &= all(math.dist((x, y), ch) > r + 0.35 for ch in self.chargers)
                if clear:
                    stacks.append((x, y, r))
                    break
        return np.array(stacks, dtype=float).reshape(-1, 3)

    def _free_point(self, rng: np.random.Generator, zone, clearance: float) -> tuple[float, float]:
        c = self.config
        x0, y0, x1, y1 = (zone.x0, zone.y0, zone.x1, zone.y1) if zone is not None else (0, 0, c.width_m, c.height_m)
        pt = ((x0 + x1) / 2, (y0 + y1) / 2)
        for _ in range(500):
            pt = (float(rng.uniform(x0 + 0.2, x1 - 0.2)), float(rng.uniform(y0 + 0.2, y1 - 0.2)))
            if all(math.dist(pt, g[:2]) > g[2] + 0.2 for g in self.grain) and (
                zone is not None or all(math.dist(pt, r) > clearance for r in getattr(self, "robot_pos", []))
            ):
                break
        return pt

    # -- dynamics ----------------------------------------------------------------------------

    def step(self, dt: float, wheels: np.ndarray, rng: np.random.Generator) -> StepReport:
        """Advance the world by `dt` seconds.

        Args:
            dt: step, seconds.
            wheels: (N, 2) commanded (left, right) wheel speeds, m/s (clipped to the top
                speed by the motor driver).
            rng: wheel slip, rat wander and random anomalies.
        """
        c, report = self.config, StepReport()
        self.time_s += dt
        self._anomalies(dt, rng, report)
        # robots: differential drive with multiplicative wheel slip
        top = c.robot_speed_mps
        wheels = np.clip(np.asarray(wheels, dtype=float), -top, top)
        slip = 1.0 + c.slip_sigma * rng.standard_normal(wheels.shape)
        left, right = (wheels * slip * self.alive[:, None]).T
        v = 0.5 * (left + right)
        omega = (right - left) / c.wheel_base_m
        self.robot_yaw = (self.robot_yaw + omega * dt + np.pi) % (2 * np.pi) - np.pi
        self.robot_pos += (v * dt)[:, None] * np.stack([np.cos(self.robot_yaw), np.sin(self.robot_yaw)], axis=1)
        self.robot_v = np.abs(v)
        self._move_rats(dt, rng)
        self._collide()
        self._catch(dt, report)
        self._eat(dt, report)
        self._batteries(dt, report)
        return report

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

    def _move_rats(self, dt: float, rng: np.random.Generator) -> None:
        rc = self.config.rat
        m = len(self.rat_pos)
        if m == 0:
            return
        active = self.rat_active
        heading = np.stack([np.cos(self.rat_yaw), np.sin(self.rat_yaw)], axis=1)
        speed = np.full(m, 0.5 * rc.speed_mps)
        # flee: away from every live robot within flee_m, the closer the stronger
        d = self.rat_pos[:, None, :] - self.robot_pos[None, :, :]
        dist = np.hypot(d[..., 0], d[..., 1]) + 1e-9
        near = (dist < rc.flee_m) & self.alive[None, :]
        flee = (d / dist[..., None] * ((rc.flee_m - dist) / rc.flee_m * near)[..., None]).sum(axis=1)
        fleeing = near.any(axis=1)
        # walls push a fleeing rat along them instead of into a corner
        w, h = self.config.width_m, self.config.height_m
        x, y = self.rat_pos[:, 0], self.rat_pos[:, 1]
        wall = np.stack([np.exp(-x / 0.15) - np.exp(-(w - x) / 0.15), np.exp(-y / 0.15) - np.exp(-(h - y) / 0.15)], 1)
        desire = heading.copy()
        if rc.seek_grain and len(self.grain):
            live = self.grain_amount > 0
            if live.any():
                g = self.grain[live]
                dg = g[None, :, :2] - self.rat_pos[:, None, :]
                gd = np.hypot(dg[..., 0], dg[..., 1])
                nearest = np.argmin(gd, axis=1)
                to_grain = dg[np.arange(m), nearest] / (gd[np.arange(m), nearest, None] + 1e-9)
                desire = 0.6 * to_grain + 0.4 * heading
                self.rat_eating = (gd[np.arange(m), nearest] - g[nearest, 2] - rc.radius_m < 0.04) & ~fleeing
                speed = np.where(self.rat_eating, 0.0, speed)
        desire = np.where(fleeing[:, None], flee / (np.hypot(flee[:, 0], flee[:, 1])[:, None] + 1e-9) + 0.5 * wall,
                          desire)
        speed = np.where(fleeing, rc.speed_mps, speed)
        want = np.arctan2(desire[:, 1], desire[:, 0])
        err = (want - self.rat_yaw + np.pi) % (2 * np.pi) - np.pi
        noise = rc.wander_rad_s * math.sqrt(dt) * rng.standard_normal(m)
        self.rat_yaw = (self.rat_yaw + np.clip(err, -4 * dt, 4 * dt) + noise + np.pi) % (2 * np.pi) - np.pi
        step = (speed * dt * active)[:, None] * np.stack([np.cos(self.rat_yaw), np.sin(self.rat_yaw)], axis=1)
        self.rat_pos += step

    def _collide(self) -> None:
        """Push overlapping circles apart (movers only; grain is static) and keep all inside the walls.

        One relaxation pass per physics step: at these speeds a body moves a few centimetres a
        step, so overlaps stay small and one pass resolves them.
        """
        c = self.config
        n = len(self.robot_pos)
        act = np.flatnonzero(self.rat_active)
        pos = np.concatenate([self.robot_pos, self.rat_pos[act]])
        rad = np.concatenate([np.full(n, c.robot_radius_m), np.full(len(act), c.rat.radius_m)])
        d = pos[:, None, :] - pos[None, :, :]
        dist = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
        np.fill_diagonal(dist, np.inf)
        overlap = rad[:, None] + rad[None, :] - dist
        touching = (overlap > -0.005).any(axis=1)
        hit = overlap > 0
        if hit.any():
            share = np.divide(0.5 * overlap, np.maximum(dist, 1e-9), out=np.zeros_like(dist), where=hit)
            pos += np.einsum("ijk,ij->ik", d, share)
        if len(self.grain):
            dg = pos[:, None, :] - self.grain[None, :, :2]
            gd = np.sqrt(np.einsum("ijk,ijk->ij", dg, dg))
            gover = rad[:, None] + self.grain[None, :, 2] - gd
            touching |= (gover > -0.005).any(axis=1)
            ghit = gover > 0
            if ghit.any():
                share = np.divide(gover, np.maximum(gd, 1e-9), out=np.zeros_like(gd), where=ghit)
                pos += np.einsum("ijk,ij->ik", dg, share)
        lo, hi_x, hi_y = rad, c.width_m - rad, c.height_m - rad
        touching |= (pos[:, 0] <= lo + 0.005) | (pos[:, 0] >= hi_x - 0.005) | (pos[:, 1] <= lo + 0.005)
        touching |= pos[:, 1] >= hi_y - 0.005
        np.clip(pos[:, 0], lo, hi_x, out=pos[:, 0])
        np.clip(pos[:, 1], lo, hi_y, out=pos[:, 1])
        self.robot_pos = pos[:n]
        self.rat_pos[act] = pos[n:]
        self.contact = touching[:n]

    def _catch(self, dt: float, report: StepReport) -> None:
        c = self.config
        if not self.rat_active.any():
            return
        d = self.rat_pos[:, None, :] - self.robot_pos[None, :, :]
        within = (np.hypot(d[..., 0], d[..., 1]) <= c.catch_m) & self.alive[None, :]
        count = within.sum(axis=1)
        self.hold_s = np.where((count > 0) & self.rat_active, self.hold_s + dt, 0.0)
        need = np.where(count >= 2, c.catch_pair_s, c.catch_s)
        for r in np.flatnonzero(self.rat_active & (count > 0) & (self.hold_s >= need - 1e-9)):
            self.rat_active[r] = False
            self.rat_eating[r] = False
            report.neutralised.append((int(r), tuple(int(i) for i in np.flatnonzero(within[r]))))

    def _eat(self, dt: float, report: StepReport) -> None:
        rc = self.config.rat
        eating = self.rat_eating & self.rat_active
        if not eating.any() or not len(self.grain):
            return
        dg = self.grain[None, :, :2] - self.rat_pos[:, None, :]
        gd = np.hypot(dg[..., 0], dg[..., 1]) - self.grain[None, :, 2]
        for r in np.flatnonzero(eating):
            g = int(np.argmin(gd[r]))
            bite = min(rc.damage_per_s * dt, self.grain_amount[g])
            self.grain_amount[g] -= bite
            self.grain_lost += bite
            report.grain_eaten += bite

    def _batteries(self, dt: float, report: StepReport) -> None:
        b = self.config.battery
        top = self.config.robot_speed_mps
        drain = (b.idle_share + (1.0 - b.idle_share) * self.robot_v / top) / b.runtime_s * dt
        if len(self.chargers):
            d = self.robot_pos[:, None, :] - self.chargers[None, :, :]
            on = (np.hypot(d[..., 0], d[..., 1]) <= self.config.charger_radius_m).any(axis=1)
        else:
            on = np.zeros(len(self.robot_pos), dtype=bool)
        self.charging = on & self.alive & (self.battery < 1.0)
        before = self.alive.copy()
        self.battery = np.where(self.charging, self.battery + dt / b.charge_s, self.battery - drain * self.alive)
        self.battery = np.clip(self.battery, 0.0, 1.0)
        self.alive = self.alive & (self.battery > 0.0)
        report.depleted.extend(int(i) for i in np.flatnonzero(before & ~self.alive))

    # -- queries -----------------------------------------------------------------------------

    @property
    def goal_reached(self) -> bool:
        """True when there were rats and every one is neutralised."""
        return len(self.rat_active) > 0 and not self.rat_active.any()
