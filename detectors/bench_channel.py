"""The channel model the swarm's fast mode samples, fitted from the bench's per-sample outcomes.

`fit_channel` turns the one-factor sweeps over the conditions the swarm knows (distance,
bearing, elevation, ambient light, occlusion, a reflection in view) into a
`ledcomm.channel.ChannelModel`: per condition one bin per swept value (edges halfway
between values, geometric halfway on log axes), and in each bin P(tower detected | in
view) and the **whole-frame** outcome probabilities P(correct, detected-wrong,
undetected-wrong | detected). Frames are scored whole, not row by row, because errors
within one frame are correlated (a blurred frame loses many rows at once). Row confusions
(truth × read, over detected frames) only shape the corrupted frames the sampler returns.

Mapping of the sweeps: bearing is swept on one side and mirrored (the scene is symmetric);
occlusion is binned by the **measured** share of the tower hidden (the annotation's row
visibility), not by the placement target; the reflection axis has two bins, no
reflection (the wall layout with a matte wall) and a reflection in view at
`REFERENCE_REFLECTANCE` — other reflectances stay in the report but not in the model.

`check_channel` samples the fitted model at every point it covers and tests that the
message error rate it produces lies inside the 95 % interval measured there.

Format notes (for the owner of `ledcomm.channel`): the format holds everything this needs.
The model is fitted for one decoder (by default `cnn`) behind the detector; when the bench
runs without a detector, P(detect) is 1 wherever the tower is in view (said in `source`).
One limit of the multiplicative combination: an axis moves a probability by the ratio
bin / nominal bin, so where the decoder never reads right at the nominal point
(P(correct) = 0 there) no axis can raise it; the check then fails at the points where
reading works, which is the honest answer for such a decoder. A future version could
store per-axis probabilities and combine them as a product of the axes' own values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from detectors.bench_metrics import frame_outcomes, random_valid_frames, rate
from detectors.bench_sweeps import FACTORS, NOMINAL, REFERENCE_REFLECTANCE, ScenePoint, SweepEntry
from ledcomm.channel import CONDITION_AXES, AxisCurve, ChannelModel, Conditions, Outcome
from ledcomm.errors import ConfigError
from ledcomm.frame import LedFrame
from ledcomm.palette import N_CLASSES

AXIS_LIMITS: dict[str, tuple[float, float]] = {
    "distance_m": (0.0, 100.0),
    "bearing_deg": (-180.0, 180.0),
    "elevation_deg": (-90.0, 90.0),
    "ambient": (0.0, 100.0),
    "occlusion": (0.0, 1.0),
    "reflection": (0.0, 1.0),
}
"""Outer edges of each axis (values outside use the edge bins anyway)."""


def point_conditions(point: ScenePoint, samples: Sequence[dict]) -> Conditions:
    """The channel conditions of a scene point: its geometry and light, the measured occlusion and reflection."""
    occlusion = float(np.mean([s["conditions"]["occlusion"] for s in samples])) if samples else point.occlusion
    reflected = float(np.mean([s["conditions"]["reflection"] for s in samples])) if samples else 0.0
    return Conditions(
        distance_m=point.distance_m,
        bearing_deg=point.bearing_deg,
        elevation_deg=point.elevation_deg,
        ambient=point.ambient,
        occlusion=min(max(occlusion, 0.0), 1.0),
        reflection=1.0 if point.reflectance > 0 and reflected >= 0.5 else 0.0,
    )


def _edges(values: Sequence[float], axis: str, log: bool) -> list[float]:
    lo, hi = AXIS_LIMITS[axis]
    mids = []
    for a, b in zip(values[:-1], values[1:], strict=True):
        mids.append(math.sqrt(a * b) if log and a > 0 else (a + b) / 2.0)
    first = min(lo, values[0] - 1.0) if values[0] <= lo else lo
    last = max(hi, values[-1] + 1.0) if values[-1] >= hi else hi
    return [first, *mids, last]


def _bin_probabilities(samples: Sequence[dict], decoder: str, end_to_end: bool):
    o = frame_outcomes(samples, decoder, end_to_end)
    detect = o.detected / o.in_view if o.in_view else 0.0
    if o.detected:
        outcomes = (o.correct / o.detected, o.detected_wrong / o.detected, o.undetected_wrong / o.detected)
    else:  # nothing detected: the outcome split is never used (P(detect) = 0)
        outcomes = (0.0, 1.0, 0.0)
    return detect, outcomes, o


@dataclass(frozen=True)
class AxisFit:
    """Which points feed one channel axis.

    Attributes:
        axis: the `CONDITION_AXES` name.
        values: (k,) the bin's condition values, increasing.
        points: k tuples of the scene points pooled into each bin.
    """

    axis: str
    values: tuple[float, ...]
    points: tuple[tuple[ScenePoint, ...], ...]


def axis_fits(entries: Sequence[SweepEntry], samples_of: Mapping[ScenePoint, list[dict]]) -> list[AxisFit]:
    """Group the one-factor sweeps that feed channel axes into bins (see the module docstring)."""
    fits = []
    for factor in FACTORS.values():
        if factor.channel_axis is None:
            continue
        mine = [e for e in entries if e.sweep == factor.name]
        if not mine:
            continue
        groups: dict[float, list[ScenePoint]] = {}
        for e in mine:
            p = e.point
            if factor.name == "reflection":
                if p.reflectance not in (0.0, REFERENCE_REFLECTANCE):
                    continue
                value = 0.0 if p.reflectance == 0.0 else 1.0
            elif factor.name == "occlusion":
                value = round(point_conditions(p, samples_of[p]).occlusion, 4)
            else:
                value = float(getattr(p, factor.field))
            groups.setdefault(value, [])
            if p not in groups[value]:
                groups[value].append(p)
            if factor.name == "bearing" and value != 0.0:
                groups.setdefault(-value, [])
                if p not in groups[-value]:
                    groups[-value].append(p)
        values = tuple(sorted(groups))
        fits.append(AxisFit(factor.channel_axis, values, tuple(tuple(groups[v]) for v in values)))
    return fits


def fit_channel(entries: Sequence[SweepEntry], samples_of: Mapping[ScenePoint, list[dict]], decoder: str,
                end_to_end: bool, source: str) -> ChannelModel:
    """Fit the channel model of one decoder from a bench's sweeps.

    Args:
        entries: the sweep entries of the run (the nominal point must have been rendered).
        samples_of: sample records per scene point.
        decoder: the decoder whose outcomes the model describes.
        end_to_end: outcomes behind the detector (True) or on true-box crops (False).
        source: free text recorded in the model (command, decoder, versions).

    Raises:
        ConfigError: the nominal point was not rendered, or holds no sample.
    """
    if not samples_of.get(NOMINAL):
        raise ConfigError("channel model: the nominal point has no samples")
    nominal_detect, nominal_outcomes, nominal_counts = _bin_probabilities(samples_of[NOMINAL], decoder, end_to_end)
    confusion = nominal_counts.confusion.copy()
    axes: dict[str, AxisCurve] = {}
    for fit in axis_fits(entries, samples_of):
        factor = next(f for f in FACTORS.values() if f.channel_axis == fit.axis)
        detect, outcomes, counts = [], [], []
        for pts in fit.points:
            pooled = [s for p in pts for s in samples_of[p]]
            d, o, c = _bin_probabilities(pooled, decoder, end_to_end)
            detect.append(d)
            outcomes.append(o)
            counts.append(c.in_view)
            if not (fit.axis == "bearing_deg" and fit.values[len(detect) - 1] < 0):  # mirrored bins count once
                confusion += c.confusion
        log = factor.log and fit.values[0] > 0
        axes[fit.axis] = AxisCurve(tuple(_edges(list(fit.values), fit.axis, log)), tuple(detect), tuple(outcomes),
                                   tuple(counts))
    conf = confusion.astype(np.float64)
    totals = conf.sum(axis=1, keepdims=True)
    empty = totals[:, 0] == 0
    conf[empty] = np.eye(N_CLASSES)[empty]
    totals[empty] = 1.0
    return ChannelModel(
        nominal_conditions=point_conditions(NOMINAL, samples_of[NOMINAL]),
        nominal_detect=nominal_detect,
        nominal_outcomes=nominal_outcomes,
        axes={a: axes[a] for a in CONDITION_AXES if a in axes},
        row_confusion=tuple(tuple(r) for r in conf / totals),
        placeholder=False,
        source=source,
    )


@dataclass(frozen=True)
class CheckRow:
    """The channel model against the bench at one point.

    Attributes:
        sweep: the sweep the point belongs to (`nominal` for the centre).
        coords: the point's coordinates in that sweep.
        conditions: the channel conditions of the point.
        measured: measured message error rate (end to end: missed or misread) with its CI.
        model: message error rate of `draws` frames sampled from the model.
        draws: frames sampled.
        covered: the model was fitted on this point (the test applies); False for points
            the model only extrapolates to (two-factor grid cells: the independence assumption).
        within: the model's rate lies inside the measured 95 % interval.
    """

    sweep: str
    coords: dict[str, float]
    conditions: dict[str, float]
    measured: dict
    model: float
    draws: int
    covered: bool
    within: bool

    def to_json(self) -> dict:
        return {"sweep": self.sweep, "coords": self.coords, "conditions": self.conditions, "measured": self.measured,
                "model": self.model, "draws": self.draws, "covered": self.covered, "within": self.within}


@dataclass(frozen=True)
class ChannelCheck:
    """The result of `check_channel`: one row per point, and whether every covered point passed."""

    rows: tuple[CheckRow, ...]

    @property
    def passed(self) -> bool:
        return all(r.within for r in self.rows if r.covered)

    @property
    def covered(self) -> int:
        return sum(r.covered for r in self.rows)

    def to_json(self) -> dict:
        grid = [r for r in self.rows if not r.covered]
        return {
            "passed": self.passed,
            "covered_points": self.covered,
            "covered_within": sum(r.within for r in self.rows if r.covered),
            "grid_points": len(grid),
            "grid_within": sum(r.within for r in grid),
            "rows": [r.to_json() for r in self.rows],
        }


def sampled_error_rate(model: ChannelModel, conditions: Conditions, draws: int, rng: np.random.Generator) -> float:
    """Share of `draws` random valid frames that the model does not deliver correctly (missed or misread).

    Draws through `ChannelModel.sample_many`, the path the swarm's `channel` mode takes.
    """
    frames = [LedFrame(tuple(int(s) for s in f)) for f in random_valid_frames(rng, draws)]
    cond = np.tile([getattr(conditions, k) for k in CONDITION_AXES], (draws, 1))
    samples = model.sample_many(cond, frames, rng)
    return sum(s.outcome != Outcome.CORRECT for s in samples) / draws


def check_channel(model: ChannelModel, entries: Sequence[SweepEntry], samples_of: Mapping[ScenePoint, list[dict]],
                  decoder: str, end_to_end: bool, rng: np.random.Generator, draws: int = 2000) -> ChannelCheck:
    """Sample the model at the points it covers and compare with the measured message error rates.

    Covered points: the nominal point and every point a channel axis was fitted on.
    Cells of the `distance_x_ambient` grid are checked too but reported apart (`covered`
    False): the model combines axes as independent factors, and these cells test that.

    Args:
        model: the fitted model.
        entries: the run's sweep entries; samples_of: their sample records.
        decoder: the decoder the model describes; end_to_end: as in `fit_channel`.
        rng: generator for the sampling.
        draws: frames sampled per point (>= 1).
    """
    if draws < 1:
        raise ConfigError(f"channel check draws must be >= 1, got {draws}")
    covered: dict[ScenePoint, tuple[str, dict]] = {NOMINAL: ("nominal", {})}
    for fit in axis_fits(entries, samples_of):
        for pts in fit.points:
            for p in pts:
                if p not in covered:
                    e = next(e for e in entries if e.point == p and FACTORS.get(e.sweep)
                             and FACTORS[e.sweep].channel_axis == fit.axis)
                    covered[p] = (e.sweep, e.coords)
    grid = [(e.point, (e.sweep, e.coords)) for e in entries if e.sweep == "distance_x_ambient"
            and e.point not in covered]
    rows = []
    for (point, (sweep, coords)), is_covered in [*((x, True) for x in covered.items()), *((x, False) for x in grid)]:
        samples = samples_of.get(point)
        if not samples:
            continue
        o = frame_outcomes(samples, decoder, end_to_end)
        measured = rate(o.in_view - o.correct, o.in_view)
        conditions = point_conditions(point, samples)
        model_rate = sampled_error_rate(model, conditions, draws, rng)
        lo, hi = measured["ci95"]
        rows.append(CheckRow(sweep, dict(coords), {k: getattr(conditions, k) for k in CONDITION_AXES}, measured,
                             model_rate, draws, is_covered, bool(lo - 1e-12 <= model_rate <= hi + 1e-12)))
    return ChannelCheck(tuple(rows))
