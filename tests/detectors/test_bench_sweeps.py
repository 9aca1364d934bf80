"""Tests of detectors/bench_sweeps.py: scene points, factors, grids, planning."""

import math

import pytest

from detectors.bench_sweeps import (
    FACTORS,
    GRIDS,
    NOMINAL,
    SWEEP_NAMES,
    ScenePoint,
    check_names,
    distinct_points,
    focal_px,
    motion_blur_px,
    plan_sweeps,
)
from ledcomm.channel import CONDITION_AXES, Conditions
from ledcomm.errors import ConfigError


class TestScenePoint:
    def test_nominal_is_a_clean_view(self):
        assert NOMINAL.layout == "open" and NOMINAL.reflectance == 0 and NOMINAL.occlusion == 0
        assert NOMINAL.bearing_deg == NOMINAL.elevation_deg == 0 and NOMINAL.ambient == 1.0
        Conditions(distance_m=NOMINAL.distance_m)  # a valid channel condition

    def test_height_is_four_thirds(self):
        assert ScenePoint(width=640).height == 480
        assert NOMINAL.height == 240

    def test_json_round_trip(self):
        p = ScenePoint(layout="wall", reflectance=0.5, distance_m=2.0, jpeg_quality=30)
        assert ScenePoint.from_json(p.to_json()) == p

    @pytest.mark.parametrize(("kwargs", "text"), [
        ({"distance_m": 0.0}, "distance_m=0.0 out of range [0.05, 20.0]"),
        ({"ambient": -1.0}, "ambient=-1.0 out of range"),
        ({"width": 100.5}, "width=100.5 must be an integer"),
        ({"layout": "cave"}, "layout 'cave'; allowed: open, wall, occluder"),
        ({"reflectance": 0.3}, "reflectance > 0 needs layout 'wall'"),
        ({"occlusion": 0.3}, "occlusion > 0 needs layout 'occluder'"),
        ({"blur_px": float("nan")}, "blur_px: expected a number"),
    ])
    def test_bad_values_raise(self, kwargs, text):
        with pytest.raises(ConfigError) as err:
            ScenePoint(**kwargs)
        assert text in str(err.value)

    def test_unknown_json_field(self):
        with pytest.raises(ConfigError, match=r"scene point: unknown key\(s\) "):
            ScenePoint.from_json({"speed": 1.0})


class TestFactors:
    @pytest.mark.parametrize("name", list(FACTORS))
    def test_both_sweeps_hold_the_baseline(self, name):
        # the channel model's nominal bin of an axis is measured at the sweep's baseline
        f = FACTORS[name]
        assert f.nominal_value() in f.values
        assert f.nominal_value() in f.quick
        assert f.point(f.nominal_value()) == f.baseline

    def test_channel_axes_are_condition_axes(self):
        axes = {f.channel_axis for f in FACTORS.values() if f.channel_axis}
        assert axes == set(CONDITION_AXES)

    def test_full_sweeps_are_bigger(self):
        assert all(len(f.values) >= len(f.quick) for f in FACTORS.values())

    def test_distance_reaches_from_10_cm(self):
        assert min(FACTORS["distance"].values) == 0.1 and max(FACTORS["distance"].values) >= 5.0


class TestNames:
    def test_none_selects_all(self):
        assert check_names(None) == SWEEP_NAMES

    def test_dedupes_and_strips(self):
        assert check_names([" distance", "distance", "ambient"]) == ("distance", "ambient")

    def test_unknown_lists_allowed(self):
        with pytest.raises(ConfigError) as err:
            check_names(["distance", "fog"])
        assert "unknown factor(s) fog; allowed: distance, bearing" in str(err.value)

    def test_empty(self):
        with pytest.raises(ConfigError, match="give at least one factor"):
            check_names([" "])


class TestPlan:
    def test_nominal_rendered_once(self):
        entries = plan_sweeps(["distance", "ambient", "defocus"], quick=True)
        points = distinct_points(entries)
        assert sum(e.point == NOMINAL for e in entries) == 3
        assert points.count(NOMINAL) == 1
        assert len(points) == len(entries) - 2

    def test_grid_cells(self):
        g = GRIDS["distance_x_ambient"]
        entries = plan_sweeps(["distance_x_ambient"], quick=False)
        assert len(entries) == len(g.x_values) * len(g.y_values)
        assert {tuple(e.coords) for e in entries} == {("distance_m", "ambient")}

    def test_motion_grid_renders_blur(self):
        e = next(e for e in plan_sweeps(["speed_x_exposure"], quick=False)
                 if e.coords == {"speed_mps": 1.0, "exposure_ms": 33.0})
        assert e.point.blur_px == pytest.approx(1.0 * 0.033 * focal_px() / NOMINAL.distance_m, abs=1e-3)

    def test_blur_formula(self):
        assert focal_px(320, 60.0) == pytest.approx(160 / math.tan(math.radians(30)))
        assert motion_blur_px(0.5, 10.0, 2.0) == pytest.approx(0.5 * 0.01 * focal_px() / 2.0)
        assert motion_blur_px(0.0, 33.0, 1.0) == 0.0
