import math

import numpy as np
import pytest

from agent.fuzzify import (
    FuzzifyParams,
    LinguisticVariable,
    Readings,
    Trapezoid,
    falling,
    fuzzify,
    fuzzify_many,
    rising,
    triangle,
    wrap_angle,
)
from agent.state import FuzzyState
from ledcomm.errors import ConfigError, StateError


class TestTrapezoid:
    def test_hand_values(self):
        trap = Trapezoid(1, 2, 3, 5)
        x = [0, 1, 1.5, 2, 2.5, 3, 4, 5, 6]
        np.testing.assert_allclose(trap(x), [0, 0, 0.5, 1, 1, 1, 0.5, 0, 0])

    def test_vectorised_shape(self):
        assert Trapezoid(0, 1, 2, 3)(np.zeros((4, 5))).shape == (4, 5)

    @pytest.mark.parametrize("points", [("a", 1, 2, 3), (0, None, 2, 3), (0, 1, "2", 3)])
    def test_break_points_that_are_no_numbers_are_named(self, points):
        with pytest.raises(ConfigError, match="break points must be numbers"):
            Trapezoid(*points)

    def test_shoulders_and_triangle(self):
        np.testing.assert_allclose(rising(0, 10)([-1, 0, 2.5, 10, 1e9]), [0, 0, 0.25, 1, 1])
        np.testing.assert_allclose(falling(0, 2)([-5, 0, 0.5, 2, 3]), [1, 1, 0.75, 0, 0])
        np.testing.assert_allclose(triangle(0, 1, 3)([0, 0.5, 1, 2, 3]), [0, 0.5, 1, 0.5, 0])

    def test_vertical_edges_make_a_crisp_interval(self):
        np.testing.assert_allclose(Trapezoid(1, 1, 3, 3)([0.99, 1, 2, 3, 3.01]), [0, 1, 1, 1, 0])

    @pytest.mark.parametrize("trap", [Trapezoid(1, 2, 3, 5), rising(0, 3), falling(0.2, 0.95), triangle(-2, -1, 0),
                                      Trapezoid(1, 1, 3, 3), rising(0.2, 0.95)])
    def test_scalar_degree_is_the_array_arithmetic(self, trap, rng):
        finite = [v for v in (trap.a, trap.b, trap.c, trap.d) if math.isfinite(v)]
        x = np.concatenate([rng.uniform(-6, 6, 2000), finite, np.nextafter(finite, 10), np.nextafter(finite, -10)])
        assert [trap.degree(float(v)) for v in x] == trap(x).tolist()

    def test_bad_break_points(self):
        with pytest.raises(ConfigError, match=r"trapezoid \(2, 1, 3, 4\): break points must satisfy a <= b <= c <= d"):
            Trapezoid(2, 1, 3, 4)
        with pytest.raises(ConfigError, match="no NaN"):
            Trapezoid(0, math.nan, 1, 2)


class TestLinguisticVariable:
    def test_degrees_of_every_term(self):
        var = LinguisticVariable("distance", "m", {"close": falling(0, 2), "far": rising(0, 2)})
        degrees = var(np.array([0.0, 0.5, 2.0]))
        np.testing.assert_allclose(degrees["close"], [1, 0.75, 0])
        np.testing.assert_allclose(degrees["far"], [0, 0.25, 1])

    def test_params_expose_all_variables(self):
        names = set(FuzzifyParams().variables())
        assert names == {
            "neighbours_near", "contact_time", "search_time", "calling_time",
            "neighbour_distance", "target_bearing", "battery", "helping_time",
        }  # fmt: skip


class TestFuzzify:
    def test_idle_robot(self):
        state = fuzzify(Readings())
        assert isinstance(state, FuzzyState)
        assert state.to_dict() == {k: (1.0 if k == "f" else 0.0) for k in "antcedplfh"}

    def test_hand_values(self):
        readings = Readings(
            neighbours_near=2,
            contact_time_s=2.5,
            search_time_s=15.0,
            calling_time_s=20.0,
            neutralised_signal=True,
            neighbour_distance_m=0.75,
            target_bearing_rad=-math.pi / 4,
            battery_frac=0.575,
            helping_time_s=5.0,
        )
        expected = {"a": 2 / 3, "n": 0.5, "t": 0.5, "c": 1.0, "e": 1.0, "d": 0.5,
                    "p": 0.5, "l": 0.0, "f": 0.5, "h": 0.25}  # fmt: skip
        assert fuzzify(readings).to_dict() == pytest.approx(expected)

    @pytest.mark.parametrize(
        ("bearing", "p", "l"),
        [
            (0.0, 0.0, 0.0),
            (math.pi / 2, 0.0, 1.0),
            (-math.pi / 2, 1.0, 0.0),
            (math.pi / 4, 0.0, 0.5),
            (math.pi, 0.0, 0.0),
            (-3 * math.pi / 2, 0.0, 1.0),  # wraps to +pi/2: left
            (None, 0.0, 0.0),
        ],
    )
    def test_bearing_positive_is_left(self, bearing, p, l):  # noqa: E741
        state = fuzzify(Readings(target_bearing_rad=bearing))
        assert (state.p, state.l) == pytest.approx((p, l))

    def test_distance(self):
        assert fuzzify(Readings(neighbour_distance_m=0.0)).d == 1.0
        assert fuzzify(Readings(neighbour_distance_m=3.0)).d == 0.0
        assert fuzzify(Readings(neighbour_distance_m=None)).d == 0.0

    def test_custom_params(self):
        params = FuzzifyParams(many_neighbours=1.0, full_battery=0.5, empty_battery=0.0)
        state = fuzzify(Readings(neighbours_near=5, battery_frac=0.25), params)
        assert (state.a, state.f) == (1.0, 0.5)

    def test_many_matches_single(self, rng):
        readings = [
            Readings(
                neighbours_near=int(rng.integers(0, 6)),
                contact_time_s=float(rng.random() * 10),
                search_time_s=float(rng.random() * 60),
                neighbour_distance_m=None if i % 3 == 0 else float(rng.random() * 3),
                target_bearing_rad=None if i % 4 == 0 else float(rng.uniform(-4, 4)),
                battery_frac=float(rng.random()),
            )
            for i in range(20)
        ]
        many = fuzzify_many(readings)
        assert many.shape == (20, 10)
        for row, r in zip(many, readings, strict=True):
            np.testing.assert_array_equal(row, fuzzify(r).values)
        assert fuzzify_many([]).shape == (0, 10)

    def test_many_is_the_vectorised_terms(self, rng):
        """fuzzify_many's scalar arithmetic gives exactly the array terms of `FuzzifyParams.variables`."""
        n = 500
        readings = [
            Readings(
                neighbours_near=int(rng.integers(0, 6)),
                contact_time_s=float(rng.choice([0.0, 5.0, rng.random() * 10])),
                search_time_s=float(rng.random() * 60),
                calling_time_s=float(rng.random() * 20),
                neutralised_signal=bool(i % 5 == 0),
                neighbour_distance_m=None if i % 3 == 0 else float(rng.random() * 3),
                target_bearing_rad=None if i % 4 == 0 else float(rng.choice([math.pi, -math.pi, rng.uniform(-9, 9)])),
                battery_frac=float(rng.choice([0.2, 0.95, rng.random()])),
                helping_time_s=float(rng.random() * 40),
            )
            for i in range(n)
        ]
        params = FuzzifyParams(side_peak_rad=1.0)
        var = params.variables()

        def col(name):
            return np.array([0.0 if getattr(r, name) is None else float(getattr(r, name)) for r in readings])

        seen = np.array([r.target_bearing_rad is not None for r in readings])
        near = np.array([r.neighbour_distance_m is not None for r in readings])
        bearing = wrap_angle(col("target_bearing_rad"))
        expected = np.stack([
            var["neighbours_near"].terms["many"](col("neighbours_near")),
            var["contact_time"].terms["long"](col("contact_time_s")),
            var["search_time"].terms["long"](col("search_time_s")),
            var["calling_time"].terms["long"](col("calling_time_s")),
            col("neutralised_signal"),
            np.where(near, var["neighbour_distance"].terms["close"](col("neighbour_distance_m")), 0.0),
            np.where(seen, var["target_bearing"].terms["right"](bearing), 0.0),
            np.where(seen, var["target_bearing"].terms["left"](bearing), 0.0),
            var["battery"].terms["full"](col("battery_frac")),
            var["helping_time"].terms["long"](col("helping_time_s")),
        ], axis=1)
        np.testing.assert_array_equal(fuzzify_many(readings, params), expected)

    def test_wrap_angle(self):
        np.testing.assert_allclose(wrap_angle([0, math.pi, -math.pi, 3 * math.pi, 2.5 * math.pi]),
                                   [0, math.pi, math.pi, math.pi, 0.5 * math.pi])  # fmt: skip


class TestReadingsValidation:
    @pytest.mark.parametrize(
        ("field", "value", "message"),
        [
            ("neighbours_near", -1, r"neighbours_near=-1: must be an integer in 0..1000000"),
            ("neighbours_near", 1.5, r"neighbours_near=1.5: must be an integer in 0..1000000"),
            ("neighbours_near", 10**400, r"neighbours_near=1000.*: must be an integer in 0..1000000"),  # no float
            ("contact_time_s", -0.1, "contact_time_s=-0.1: must be a finite number of seconds >= 0"),
            ("contact_time_s", 10**400, "contact_time_s=1000.*: must be a finite number of seconds >= 0"),
            ("search_time_s", math.nan, "search_time_s=nan"),
            ("helping_time_s", math.inf, "helping_time_s=inf"),
            ("neutralised_signal", 1, "neutralised_signal=1: must be True or False"),
            ("neighbour_distance_m", -2.0, "neighbour_distance_m=-2.0: must be None or a finite distance >= 0 m"),
            ("target_bearing_rad", math.nan, "target_bearing_rad=nan: must be None or a finite angle"),
            ("battery_frac", 1.2, r"battery_frac=1.2: must be in \[0, 1\]"),
            ("battery_frac", True, r"battery_frac=True: must be in \[0, 1\]"),
        ],
    )
    def test_bad_field(self, field, value, message):
        with pytest.raises(StateError, match=message):
            Readings(**{field: value})


class TestFuzzifyParams:
    @pytest.mark.parametrize(
        ("field", "value", "message"),
        [
            ("long_search_s", 0.0, "long_search_s=0.0: must be a finite number > 0"),
            ("far_neighbour_m", -1.0, "far_neighbour_m=-1.0"),
            ("many_neighbours", math.nan, "many_neighbours=nan"),
            ("side_peak_rad", 2.0, r"side_peak_rad=2.0: must be in \(0, pi/2\]"),
            ("full_battery", 0.1, "need 0 <= empty_battery < full_battery <= 1"),
        ],
    )
    def test_bad_field(self, field, value, message):
        with pytest.raises(ConfigError, match=message):
            FuzzifyParams(**{field: value})

    def test_from_dict(self):
        assert FuzzifyParams.from_dict({"long_search_s": 10}).long_search_s == 10
        with pytest.raises(ConfigError, match="fuzzify: unknown key.*speed"):
            FuzzifyParams.from_dict({"speed": 1})
