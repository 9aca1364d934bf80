"""Tests for swarm/world.py: kinematics, collisions, catching, grain, batteries."""

import math

import numpy as np
import pytest

from ledcomm.errors import ConfigError
from swarm.config import Anomaly, BatteryConfig, Placement, RatConfig, WorldConfig
from swarm.world import NO_ANOMALY, World2D, charger_positions

STILL_RAT = RatConfig(speed_mps=0.0, wander_rad_s=0.0, seek_grain=False)


def world(robots=((1.0, 1.0, 0.0),), rats=(), grain=(), battery=None, **kw):
    cfg = WorldConfig(robots=len(robots), rats=len(rats), slip_sigma=kw.pop("slip_sigma", 0.0),
                      placement=Placement(robots=robots, rats=rats, grain=grain,
                                          battery=battery or (1.0,) * len(robots)), **kw)
    return World2D(cfg, np.random.default_rng(0))


def run(w, wheels, seconds, dt=0.05, seed=1):
    rng = np.random.default_rng(seed)
    reports = [w.step(dt, np.asarray(wheels, float), rng) for _ in range(int(round(seconds / dt)))]
    return reports


class TestKinematics:
    def test_straight_line(self):
        w = world()
        run(w, [[0.2, 0.2]], 2.0)
        assert w.robot_pos[0] == pytest.approx([1.4, 1.0], abs=1e-9)

    def test_turn_in_place(self):
        w = world()
        run(w, [[-0.06, 0.06]], 1.0)  # omega = 0.12 / 0.12 = 1 rad/s
        assert w.robot_yaw[0] == pytest.approx(1.0) and w.robot_pos[0] == pytest.approx([1.0, 1.0])

    def test_top_speed_is_enforced(self):
        w = world()
        run(w, [[5.0, 5.0]], 1.0)
        assert w.robot_pos[0, 0] == pytest.approx(1.25)

    def test_slip_noise_perturbs_but_is_seeded(self):
        a, b = world(slip_sigma=0.1), world(slip_sigma=0.1)
        run(a, [[0.2, 0.2]], 2.0, seed=4)
        run(b, [[0.2, 0.2]], 2.0, seed=4)
        assert np.array_equal(a.robot_pos, b.robot_pos) and a.robot_pos[0, 0] != pytest.approx(1.4, abs=1e-6)

    @pytest.mark.parametrize(("wheels", "message"), [
        ([0.2, 0.2], r"wheels: shape .* expected \(1, 2\)"),
        ([[0.2, 0.2], [0.1, 0.1]], r"wheels: shape .* expected \(1, 2\)"),
        ([[0.2, 0.2, 0.2]], r"wheels: shape .* expected \(1, 2\)"),
        ([[np.nan, 0.2]], r"wheels: non-finite speeds for robots \[0\]"),
        ([[np.inf, np.inf]], r"wheels: non-finite speeds for robots \[0\]"),
        ([["a", "b"]], r"wheels: expected \(N, 2\) real numbers, got an array of dtype <U1"),
        ([[0.2 + 1j, 0.2]], r"wheels: expected \(N, 2\) real numbers, got an array of dtype complex128"),
        ([[0.2, 0.2], [0.1]], r"wheels: expected \(N, 2\) real numbers, got a ragged list"),
    ])
    def test_bad_wheels_are_refused_before_anything_moves(self, wheels, message):
        w = world()
        before = (w.robot_pos.copy(), w.time_s)
        with pytest.raises(ConfigError, match=message):
            w.step(0.05, wheels, np.random.default_rng(0))
        assert np.array_equal(w.robot_pos, before[0]) and w.time_s == before[1]

    @pytest.mark.parametrize(("dt", "message"), [
        (float("nan"), r"dt=nan must be a finite number of seconds > 0"),  # NaN used to empty every battery
        (-0.05, r"dt=-0.05 must be a finite number of seconds > 0"),  # time ran backwards
        (0.0, r"dt=0.0 must be a finite number"),
        (True, r"dt=True must be a finite number"),
        (10.0, r"dt=10: at top speed a body moves .* and could pass through another"),
    ])
    def test_a_step_that_is_no_physics_step_is_refused(self, dt, message):
        for call in (lambda w: w.step(dt, [[0.2, 0.2]], np.random.default_rng(0)),
                     lambda w: w.advance(dt, 3, [[0.2, 0.2]], np.random.default_rng(0))):
            w = world()
            with pytest.raises(ConfigError, match=message):
                call(w)
            assert w.time_s == 0.0 and w.robot_pos.tolist() == [[1.0, 1.0]] and w.battery[0] > 0


class TestCollisions:
    def test_wall_stops_robot(self):
        w = world()
        run(w, [[0.25, 0.25]], 20.0)
        assert w.robot_pos[0, 0] == pytest.approx(3.0 - w.config.robot_radius_m) and w.contact[0]

    def test_grain_is_solid(self):
        w = world(grain=((1.5, 1.0, 0.2),))
        run(w, [[0.25, 0.25]], 6.0)
        gap = math.dist(w.robot_pos[0], (1.5, 1.0)) - 0.2 - w.config.robot_radius_m
        assert gap > -0.01 and w.contact[0]

    def test_robots_do_not_overlap(self):
        w = world(robots=((1.0, 1.0, 0.0), (1.5, 1.0, math.pi)))
        run(w, [[0.2, 0.2], [0.2, 0.2]], 5.0)
        assert math.dist(*w.robot_pos) >= 2 * w.config.robot_radius_m - 0.01


class TestCatch:
    def test_one_robot_needs_two_seconds(self):
        w = world(rats=((1.2, 1.0),), rat=STILL_RAT)
        reports = run(w, [[0.0, 0.0]], 2.2)
        caught = [i for i, r in enumerate(reports) if r.neutralised]
        assert caught and caught[0] * 0.05 == pytest.approx(1.95, abs=0.051)
        assert reports[caught[0]].neutralised == [(0, (0,))] and w.goal_reached

    def test_two_robots_need_one_second(self):
        w = world(robots=((1.0, 1.0, 0.0), (1.4, 1.0, math.pi)), rats=((1.2, 1.0),), rat=STILL_RAT)
        reports = run(w, [[0.0, 0.0]] * 2, 1.5)
        caught = [i for i, r in enumerate(reports) if r.neutralised]
        assert caught[0] * 0.05 == pytest.approx(0.95, abs=0.051)
        assert reports[caught[0]].neutralised == [(0, (0, 1))]

    def test_a_second_robot_arriving_late_needs_its_own_second(self):
        """One robot has held the rat 1.2 s when a second arrives: the pair catches it after 1 s together
        (not at once), unless the first one's 2 s come first."""
        w = world(robots=((1.0, 1.0, 0.0), (1.9, 1.0, math.pi)), rats=((1.2, 1.0),), rat=STILL_RAT)
        run(w, [[0.0, 0.0]] * 2, 1.2)  # robot 0 alone, 0.2 m off; robot 1 0.7 m off
        assert w.rat_active[0] and w.pair_s[0] == 0.0
        w.robot_pos[1] = (1.4, 1.0)  # robot 1 within catch distance now
        reports = run(w, [[0.0, 0.0]] * 2, 1.0)
        caught = [i for i, r in enumerate(reports) if r.neutralised]
        assert caught[0] * 0.05 == pytest.approx(0.75, abs=0.051)  # robot 0's 2 s: 1.2 + 0.8 (the 16th step)
        assert reports[caught[0]].neutralised == [(0, (0, 1))]

    def test_a_pair_needs_one_second_together(self):
        w = world(robots=((1.0, 1.0, 0.0), (1.9, 1.0, math.pi)), rats=((1.2, 1.0),), rat=STILL_RAT, catch_s=5.0)
        run(w, [[0.0, 0.0]] * 2, 1.5)
        w.robot_pos[1] = (1.4, 1.0)
        reports = run(w, [[0.0, 0.0]] * 2, 1.5)
        caught = [i for i, r in enumerate(reports) if r.neutralised]
        assert caught[0] * 0.05 == pytest.approx(0.95, abs=0.051)  # the pair's 1 s, counted from robot 1's arrival

    def test_leaving_resets_the_hold(self):
        w = world(rats=((1.2, 1.0),), rat=STILL_RAT)
        run(w, [[0.0, 0.0]], 1.5)
        run(w, [[-0.25, -0.25]], 1.0)  # back off
        assert w.hold_s[0] == 0.0 and w.rat_active[0]


class TestRats:
    def test_flee_nearby_robot(self):
        w = world(rats=((1.5, 1.0),), rat=RatConfig(wander_rad_s=0.0, seek_grain=False))
        run(w, [[0.0, 0.0]], 2.0)
        assert w.rat_pos[0, 0] > 1.7  # ran away along +x

    def test_eat_grain(self):
        w = world(robots=((0.3, 0.3, 0.0),), rats=((2.0, 2.0),), grain=((2.3, 2.0, 0.2),),
                  rat=RatConfig(wander_rad_s=0.0, damage_per_s=0.1))
        run(w, [[0.0, 0.0]], 10.0)
        assert w.grain_lost > 0.1 and w.grain_amount[0] == pytest.approx(1.0 - w.grain_lost)


class TestBattery:
    def test_drains_faster_when_moving(self):
        a, b = world(), world()
        run(a, [[0.0, 0.0]], 10.0)
        run(b, [[0.25, 0.25]], 10.0)
        bc = BatteryConfig()
        assert 1 - a.battery[0] == pytest.approx(10 * bc.idle_share / bc.runtime_s)
        assert 1 - b.battery[0] == pytest.approx(10 / bc.runtime_s, rel=0.05)

    def test_a_full_battery_on_a_charger_stays_full_and_charging(self):
        cx, cy = charger_positions(3.0, 3.0, 1)[0]
        w = world(robots=((cx, cy, 0.0),), battery=(0.999,), chargers=1)
        flips = 0
        for _ in range(40):
            before = bool(w.charging[0])
            run(w, [[0.0, 0.0]], 0.05)
            flips += before != bool(w.charging[0])
        assert w.battery[0] == 1.0 and w.charging[0] and flips == 1  # on once, never off

    def test_depletes_and_dies(self):
        w = world(battery=(0.0005,))
        reports = run(w, [[0.25, 0.25]], 2.0)
        assert any(r.depleted == [0] for r in reports) and not w.alive[0]
        x = w.robot_pos[0, 0]
        run(w, [[0.25, 0.25]], 1.0)
        assert w.robot_pos[0, 0] == x  # a dead robot does not move

    def test_charges_on_a_charger(self):
        cx, cy = charger_positions(3.0, 3.0, 1)[0]
        w = world(robots=((cx, cy, 0.0),), battery=(0.5,), chargers=1)
        run(w, [[0.0, 0.0]], 6.0)
        assert w.charging[0] and w.battery[0] == pytest.approx(0.5 + 6.0 / 600.0)


class TestAnomalies:
    def test_scheduled(self):
        w = world(grain=((1.5, 2.0, 0.2),), anomalies=(Anomaly(0.5, 0, "subtle"),))
        assert w.anomaly[0] == NO_ANOMALY
        reports = run(w, [[0.0, 0.0]], 1.0)
        assert [r.anomalies for r in reports if r.anomalies] == [[(0, "subtle")]] and w.anomaly[0] == 1


class TestAdvance:
    STATE = ("robot_pos", "robot_yaw", "robot_v", "alive", "battery", "charging", "contact", "rat_pos", "rat_yaw",
             "rat_active", "rat_eating", "hold_s", "pair_s", "grain_amount", "anomaly", "time_s", "grain_lost")

    @staticmethod
    def layout(seed, grain=(), **kw):
        """Robots by still rats, on the chargers and with nearly empty batteries, nudged about at random: catches,
        empty batteries, charging and the goal all come up."""
        rng = np.random.default_rng(seed)
        rats = ((0.5, 0.5), (1.5, 1.5), (0.5, 1.5))
        robots = [(x + dx, y + dy, 0.0) for x, y in rats for dx, dy in ((0.15, 0.0), (-0.1, 0.1))]
        robots += [(*spot, 0.0) for spot in charger_positions(2.0, 2.0, 2)]
        cfg = WorldConfig(robots=len(robots), rats=len(rats), width_m=2.0, height_m=2.0, chargers=2, rat=STILL_RAT,
                          battery=BatteryConfig(runtime_s=20.0),
                          placement=Placement(robots=tuple(robots), rats=rats, grain=grain,
                                              battery=tuple(rng.uniform(0.0, 0.1, len(robots)))), **kw)
        return World2D(cfg, rng)

    def frames(self, seed, frames=60, steps=5, until_goal=False, **kw):
        """Two copies of a world, one stepped `steps` times a frame and one advanced `steps` steps a frame with
        the same wheels and draws: yields their reports and whether the worlds agree, frame by frame, then the
        next number of each generator."""
        a, b = self.layout(seed, **kw), self.layout(seed, **kw)
        ra, rb, wheels = np.random.default_rng(seed + 1), np.random.default_rng(seed + 1), np.random.default_rng(seed)
        for _ in range(frames):
            command = wheels.uniform(-0.05, 0.05, (8, 2))
            stepped = []
            for _ in range(steps):
                stepped.append(a.step(0.05, command, ra))
                if until_goal and stepped[-1].goal_reached:
                    break
            advanced = b.advance(0.05, steps, command, rb, until_goal)
            yield stepped, advanced, all(np.array_equal(getattr(a, name), getattr(b, name)) for name in self.STATE)
        yield ra.random(), rb.random()

    def test_is_as_many_steps_in_a_row(self):
        seen = set()
        for seed in range(6):
            *frames, (next_a, next_b) = self.frames(seed)
            for stepped, advanced, same in frames:
                assert advanced == stepped and same
                seen.update(k for k in ("neutralised", "depleted", "charging", "goal_reached")
                            for r in advanced if getattr(r, k))
            assert next_a == next_b
        assert seen == {"neutralised", "depleted", "charging", "goal_reached"}

    def test_stops_after_the_step_that_reaches_the_goal(self):
        for stepped, advanced, same in self.frames(1, steps=3, until_goal=True):  # the last catch is mid-frame
            assert advanced == stepped and same
            if any(r.goal_reached for r in advanced):  # an episode ends here (advance drew for the steps not run)
                break
        assert len(advanced) < 3 and advanced[-1].goal_reached and not any(r.goal_reached for r in advanced[:-1])

    def test_with_random_anomalies_it_steps_one_by_one(self):
        *frames, (next_a, next_b) = self.frames(3, frames=40, grain=((1.0, 1.0, 0.15),), anomaly_rate_per_s=0.5)
        assert all(advanced == stepped and same for stepped, advanced, same in frames)
        assert any(r.anomalies for _stepped, advanced, _same in frames for r in advanced)
        assert next_a == next_b

    def test_bad_wheels_are_refused_before_anything_moves(self):
        w = world()
        with pytest.raises(ConfigError, match=r"wheels: non-finite speeds for robots \[0\]"):
            w.advance(0.05, 5, np.array([[np.nan, 0.2]]), np.random.default_rng(0))
        assert w.time_s == 0.0 and w.robot_pos.tolist() == [[1.0, 1.0]]

    @pytest.mark.parametrize("steps", [0, -1, 2.0, True])
    def test_a_step_count_that_is_no_positive_integer_is_refused(self, steps):
        w = world()
        with pytest.raises(ValueError, match="steps must be a positive integer"):
            w.advance(0.05, steps, np.zeros((1, 2)), np.random.default_rng(0))
        assert w.time_s == 0.0


class TestCollisionEdges:
    def test_robots_on_the_same_point_are_pushed_apart(self):
        w = world(robots=((1.5, 1.5, 0.0), (1.5, 1.5, math.pi)))
        run(w, [[0.0, 0.0]] * 2, 0.5)
        assert math.dist(*w.robot_pos) >= 2 * w.config.robot_radius_m - 0.01

    def test_a_robot_at_a_stacks_centre_is_pushed_out(self):
        w = world(robots=((1.5, 1.5, 0.0),), grain=((1.5, 1.5, 0.15),))
        run(w, [[0.0, 0.0]], 0.05)
        assert math.dist(w.robot_pos[0], (1.5, 1.5)) >= 0.15 + w.config.robot_radius_m - 1e-9


class TestLayout:
    def test_random_layout_is_seeded_and_valid(self):
        cfg = WorldConfig()
        a, b = World2D(cfg, np.random.default_rng(3)), World2D(cfg, np.random.default_rng(3))
        assert np.array_equal(a.robot_pos, b.robot_pos) and np.array_equal(a.grain, b.grain)
        assert a.robot_pos.shape == (5, 2) and a.rat_pos.shape == (4, 2) and a.grain.shape == (3, 3)
        for i, z in enumerate(a.zones):
            assert a.map.zone(z).contains(*a.robot_pos[i])

    def test_grain_stacks_that_do_not_fit_are_refused_not_dropped(self):
        """20 stacks pass the config's 0..20 but the default 3 x 3 m arena holds fewer: an error naming the field,
        where the world used to hold fewer stacks than asked (and an anomaly on a missing stack failed mid-episode)."""
        with pytest.raises(ConfigError, match=r"world.grain_stacks=20: only \d+ stacks fit in the 3 x 3 m arena"):
            World2D(WorldConfig(grain_stacks=20), np.random.default_rng(0))

    @pytest.mark.parametrize("seed", range(4))
    def test_a_crowded_layout_places_each_body_where_it_comes_closest_to_clear(self, seed):
        """64 robots and 64 rats in 4 m: no try clears every stack and robot, so the best one is taken, never a
        point inside a stack (the last try was, before)."""
        w = World2D(WorldConfig(robots=64, rats=64), np.random.default_rng(seed))
        r = w.config.robot_radius_m
        for x, y in w.robot_pos:
            assert all(math.dist((x, y), g[:2]) > g[2] for g in w.grain)  # its centre outside every stack
        run(w, [[0.0, 0.0]] * 64, 0.1)
        for x, y in w.robot_pos:
            assert all(math.dist((x, y), g[:2]) - g[2] - r > -0.01 for g in w.grain)


@pytest.mark.parametrize("rng", [0, None, np.random.RandomState(0)])
def test_the_world_takes_a_seeded_generator_only(rng):
    with pytest.raises(TypeError, match="numpy.random.Generator"):
        World2D(WorldConfig(), rng)
