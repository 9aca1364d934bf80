"""Tests for firmware/config.py: zones, the arena map and runtime settings."""

import pytest

from firmware.config import ArenaMap, RuntimeConfig, Zone, grid_zones
from ledcomm.errors import ConfigError


class TestZone:
    def test_contains_and_centre(self):
        z = Zone(3, 0.0, 0.0, 1.5, 3.0)
        assert z.contains(0.0, 0.0) and not z.contains(1.5, 1.0)
        assert z.centre == (0.75, 1.5)

    def test_bad_corners(self):
        with pytest.raises(ConfigError, match="zone 1: corners"):
            Zone(1, 1.0, 0.0, 0.5, 1.0)

    def test_bad_id(self):
        with pytest.raises(ConfigError, match="zone.id=64"):
            Zone(64, 0, 0, 1, 1)

    @pytest.mark.parametrize(
        ("corners", "message"),
        [
            (("0", 0, 1, 1), r"zone\[2\].x0 must be a number, got '0'"),
            ((0, 0, float("inf"), 1), r"zone\[2\].x1=inf out of range \[0.0, 50.0\]"),
            ((0, float("nan"), 1, 1), r"zone\[2\].y0=nan out of range"),
        ],
    )
    def test_bad_corner_values_name_the_corner(self, corners, message):
        with pytest.raises(ConfigError, match=message):
            Zone(2, *corners)


class TestGridZones:
    @pytest.mark.parametrize("n", [1, 2, 3, 5, 7, 10])
    def test_cover_arena_exactly(self, n):
        zones = grid_zones(3.0, 4.0, n)
        assert len(zones) == n and [z.id for z in zones] == list(range(n))
        area = sum((z.x1 - z.x0) * (z.y1 - z.y0) for z in zones)
        assert area == pytest.approx(12.0)

    def test_two_zones_left_right(self):
        a, b = grid_zones(3.0, 3.0, 2)
        assert (a.x0, a.x1, b.x0, b.x1) == (0.0, 1.5, 1.5, 3.0)

    def test_too_many(self):
        with pytest.raises(ConfigError, match="n=65 out of range 1..64"):
            grid_zones(3, 3, 65)

    @pytest.mark.parametrize("n", [2.5, "2", True])
    def test_n_must_be_an_int(self, n):
        with pytest.raises(ConfigError, match=f"zones: n={n!r} must be an int in 1..64"):
            grid_zones(3, 3, n)


class TestArenaMap:
    def test_zone_lookup(self):
        m = ArenaMap(3.0, 3.0, grid_zones(3.0, 3.0, 2), ((1.5, 0.2),))
        assert m.zone_at(0.2, 2.9).id == 0 and m.zone_at(2.9, 0.1).id == 1
        assert m.zone_at(-1.0, 1.0).id == 0  # outside: nearest zone
        assert m.adjacent(0, 1)

    def test_unknown_zone(self):
        m = ArenaMap(3.0, 3.0, grid_zones(3.0, 3.0, 2), ())
        with pytest.raises(ConfigError, match="no zone with id 7"):
            m.zone(7)

    def test_charger_outside(self):
        with pytest.raises(ConfigError, match=r"arena.chargers: \(5.0, 1.0\) lies outside"):
            ArenaMap(3.0, 3.0, grid_zones(3.0, 3.0, 1), ((5.0, 1.0),))

    @pytest.mark.parametrize("chargers", [((1, 1, 1),), (1.0, 1.0), (("1", 1),)])
    def test_charger_not_a_pair(self, chargers):
        with pytest.raises(ConfigError, match=r"arena.chargers: each charger must be an \(x, y\) pair in metres"):
            ArenaMap(3.0, 3.0, grid_zones(3.0, 3.0, 1), chargers)

    def test_duplicate_ids(self):
        z = Zone(0, 0, 0, 1, 1)
        with pytest.raises(ConfigError, match="ids must be unique"):
            ArenaMap(3.0, 3.0, (z, z), ())


class TestRuntimeConfig:
    def test_defaults_match_the_source_model(self):
        c = RuntimeConfig()
        assert c.max_speed_mps == 0.25 and c.catch_m == 0.25

    @pytest.mark.parametrize(
        ("field", "value", "message"),
        [
            ("max_speed_mps", 0.0, r"runtime.max_speed_mps=0.0 out of range \(0.0, 5.0\]"),
            ("low_battery", 1.5, r"runtime.low_battery=1.5 out of range"),
            ("low_battery", 1.0, r"runtime.low_battery=1.0 out of range \(0.0, 1.0\)"),
            ("critical_battery", 0.5, r"runtime.critical_battery=0.5 out of range \(0.0, 0.25\)"),
            ("critical_battery", 0.25, r"runtime.critical_battery=0.25 out of range \(0.0, 0.25\)"),  # as its doc says
            ("critical_battery", 0, r"runtime.critical_battery=0 out of range \(0.0, 0.25\)"),
            ("radius_m", 10**400, r"runtime.radius_m=1000.* out of range"),  # was an OverflowError
            ("call_after_s", float("nan"), "runtime.call_after_s=nan"),
            ("memory", "big", "runtime.memory must be an integer, got 'big'"),
            ("memory", 6.5, "runtime.memory must be an integer, got 6.5"),
            ("memory", 3, r"runtime.memory=3 out of range \[6, 100000\]"),
            ("exchange_after_passes", 1.5, "runtime.exchange_after_passes must be an integer, got 1.5"),
            ("exchange_after_passes", True, "runtime.exchange_after_passes must be an integer, got True"),
            ("clock_jump_s", 0.0, r"runtime.clock_jump_s=0.0 out of range \(0.0, 3600.0\]"),
            ("keep_chase", "yes", "runtime.keep_chase='yes' must be true or false"),
            ("keep_chase", 1, "runtime.keep_chase=1 must be true or false"),
        ],
    )
    def test_bad_values_name_the_field(self, field, value, message):
        with pytest.raises(ConfigError, match=message):
            RuntimeConfig(**{field: value})

    def test_from_dict_rejects_unknown(self):
        with pytest.raises(ConfigError, match="runtime: unknown key\\(s\\) speed"):
            RuntimeConfig.from_dict({"speed": 1})
        assert RuntimeConfig.from_dict({"call_after_s": 3.0}).call_after_s == 3.0
