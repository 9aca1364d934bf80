"""Tests of detectors/bench_channel.py: fitting the channel model from outcomes, and the reproduction check."""

import dataclasses

import numpy as np
import pytest

from detectors.bench_channel import axis_fits, check_channel, fit_channel, point_conditions
from detectors.bench_metrics import row_string
from detectors.bench_sweeps import NOMINAL, REFERENCE_REFLECTANCE, distinct_points, plan_sweeps
from ledcomm.channel import ChannelModel, Conditions
from ledcomm.codec import decode, encode, random_message
from ledcomm.errors import ConfigError, DecodeError

SWEEPS = ["distance", "bearing", "occlusion", "reflection", "ambient", "distance_x_ambient"]


def _undetected(symbols):
    for d in range(1, 6):
        out = list(symbols)
        out[0], out[1] = (out[0] + d) % 6, (out[1] - d) % 6
        try:
            decode(out)
            return out
        except DecodeError:
            continue
    raise AssertionError("no undetected variant")


def _records(point, n, p_found, p_correct, p_undetected, rng):
    """n records of `point`: found with p_found; of the found, read right / undetected-wrong / detected-wrong."""
    recs = []
    for i in range(n):
        shown = list(encode(random_message(rng)).symbols)
        found = i < round(p_found * n)
        k = i if found else 0
        n_found = round(p_found * n)
        if k < round(p_correct * n_found):
            read = shown
        elif k < round((p_correct + p_undetected) * n_found):
            read = _undetected(shown)
        else:
            read = list(shown)
            read[5] = (read[5] + 2) % 6
        rows = row_string(read)
        recs.append({"shown": row_string(shown), "truth": row_string(shown), "height_px": 10.0, "in_view": True,
                     "conditions": {"occlusion": point.occlusion, "reflection": 1.0 if point.reflectance else 0.0},
                     "pred": {"d": rows}, "det": {"found": found}, "e2e": {"d": rows} if found else {}})
    return recs


@pytest.fixture
def bench(rng):
    """Entries and per-point records where success falls with distance, bearing, occlusion and darkness."""
    entries = plan_sweeps(SWEEPS, quick=True)
    samples = {}
    for p in distinct_points(entries):
        badness = (abs(np.log(p.distance_m / NOMINAL.distance_m)) / 2 + p.bearing_deg / 40 + p.occlusion
                   + abs(np.log(p.ambient)) / 4 + p.reflectance / 2)
        p_found = float(np.clip(1.0 - badness / 2, 0.1, 1.0))
        p_correct = float(np.clip(0.95 - badness, 0.0, 1.0))
        samples[p] = _records(p, 40, p_found, p_correct, 0.05, rng)
    return entries, samples


class TestPointConditions:
    def test_measured_occlusion_and_reflection(self):
        p = dataclasses.replace(NOMINAL, layout="wall", reflectance=0.5)
        recs = [{"conditions": {"occlusion": 0.2, "reflection": 1.0}}, {"conditions": {"occlusion": 0.4,
                                                                                       "reflection": 1.0}}]
        c = point_conditions(p, recs)
        assert c.occlusion == pytest.approx(0.3) and c.reflection == 1.0
        assert point_conditions(NOMINAL, recs).reflection == 0.0  # no glossy wall, no reflection


class TestFit:
    def test_reproduces_single_axis_points(self, bench):
        entries, samples = bench
        model = fit_channel(entries, samples, "d", True, "test")
        assert not model.placeholder and set(model.axes) == {"distance_m", "bearing_deg", "occlusion", "reflection",
                                                            "ambient"}
        for e in entries:
            if e.sweep not in ("distance", "bearing", "ambient"):
                continue
            recs = samples[e.point]
            found = [r for r in recs if r["det"]["found"]]
            correct = sum(r["e2e"]["d"] == r["shown"] for r in found)
            p = model.probabilities(point_conditions(e.point, recs))
            assert p[3] == pytest.approx(1 - len(found) / len(recs))
            assert p[0] == pytest.approx(correct / len(recs))

    def test_bearing_is_mirrored(self, bench):
        model = fit_channel(*bench, "d", True, "test")
        assert model.probabilities(Conditions(bearing_deg=-28.0)) == pytest.approx(
            model.probabilities(Conditions(bearing_deg=28.0)))
        assert model.nominal_conditions == point_conditions(NOMINAL, bench[1][NOMINAL])
        assert model.probabilities(Conditions(bearing_deg=28.0))[0] < model.probabilities(model.nominal_conditions)[0]

    def test_reflection_bins(self, bench):
        entries, samples = bench
        fit = next(f for f in axis_fits(entries, samples) if f.axis == "reflection")
        assert fit.values == (0.0, 1.0)
        assert [p.reflectance for (p,) in fit.points] == [0.0, REFERENCE_REFLECTANCE]

    def test_row_confusion_rows_sum_to_one(self, bench):
        model = fit_channel(*bench, "d", True, "test")
        conf = np.array(model.row_confusion)
        assert np.allclose(conf.sum(axis=1), 1.0)
        assert conf[6, 6] == 1.0  # no off row was ever shown: identity row

    def test_file_round_trip(self, bench, tmp_path):
        model = fit_channel(*bench, "d", True, "test run")
        loaded = ChannelModel.load(model.save(tmp_path / "channel.json"))
        assert loaded.source == "test run"
        assert loaded.probabilities(Conditions(distance_m=3.0)) == pytest.approx(
            model.probabilities(Conditions(distance_m=3.0)))

    def test_needs_nominal(self, bench):
        entries, samples = bench
        samples = {p: s for p, s in samples.items() if p != NOMINAL}
        with pytest.raises(ConfigError, match="nominal point has no samples"):
            fit_channel(entries, samples, "d", True, "x")


class TestCheck:
    def test_fitted_model_passes(self, bench, rng):
        entries, samples = bench
        model = fit_channel(entries, samples, "d", True, "test")
        check = check_channel(model, entries, samples, "d", True, rng, draws=1500)
        assert check.passed
        assert check.covered >= 10
        grid = [r for r in check.rows if not r.covered]
        assert len(grid) == 6  # quick distance x ambient cells off the one-factor sweeps (0.5 m is nominal)
        doc = check.to_json()
        assert doc["passed"] and doc["covered_within"] == doc["covered_points"]

    def test_wrong_model_fails(self, bench, rng):
        entries, samples = bench
        model = fit_channel(entries, samples, "d", True, "test")
        wrong = dataclasses.replace(model, nominal_detect=0.3)
        check = check_channel(wrong, entries, samples, "d", True, rng, draws=1500)
        assert not check.passed
        assert any(not r.within for r in check.rows if r.sweep == "nominal")

    def test_bad_draws(self, bench, rng):
        model = fit_channel(*bench, "d", True, "test")
        with pytest.raises(ConfigError, match="draws must be >= 1"):
            check_channel(model, *bench, "d", True, rng, draws=0)
