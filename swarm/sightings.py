"""Rat sightings: how often a camera robot's detector spots a rat in view, by distance and bearing.

`camera` mode finds rats with YOLO: it misses small, far or dimly lit ones, finds some past
the nominal `rat_range_m`, finds fewer at the edge of its picture than in the middle, and
loses a rat that has run into the blind zone below its picture.
`channel` mode draws each rat in view as spotted with the probability this table gives at
its distance and bearing, so both modes see rats alike. The table is measured in `camera`
mode: every frame, each rat the geometric view test holds (within `range_m`, in the
camera's 60°, under half hidden; `swarm.sensing.visible_table`) counts as in view, and as
spotted when a rat detection lies within `swarm.camera.MATCH_RAD` of its bearing.

A camera's misses come in runs (a rat behind a grain stack, dim, or cut by the picture's
edge stays so for a while): measured, a rat in view 0.35-1.5 m away is spotted in 87 % of
frames, but in 95 % after a frame that spotted it and 31 % after one that missed it. The
table keeps this as one `persistence` ρ: for a robot that had the rat in view the frame
before, `channel` mode keeps that frame's outcome with probability ρ and draws afresh from
the table otherwise (a two-state Markov chain whose share of frames spotted is still the
table's; ρ is P(spotted | spotted before) - P(spotted | missed before), measured per
distance bin and averaged over the frame pairs). The camera also misjudges how far a rat
is (up close its box is cut by the bottom of the picture; farther out the range is to the
rat's near side): per
distance bin the table holds the geometric mean and the spread of estimated / true
distance over the rats spotted, and `channel` mode draws its rat distances from them.
Every episode reports these counts
(`rat_sightings` in its metrics); `measure` sums them over camera episodes into a
`rat_sightings.json`. Without a measured file, channel mode uses
`RatSightings.geometric`: every rat from `rat_near_m` to `rat_range_m`.

File format (`rat_sightings.json`, format `swarm.rat_sightings`, version 1)::

    {
      "format": "swarm.rat_sightings",
      "version": 1,
      "source": "free text: command, detector, seeds",
      "edges_m": [0.0, 0.15, ...],     # k+1 increasing distance bin edges, metres
      "bearing_edges_deg": [0, 10, ...],   # b+1 increasing |bearing| bin edges from the camera's axis, degrees
      "p_spot": [[...], ...],          # k rows of b probabilities: P(spotted | rat in view in the bin)
      "persistence": 0.6,              # ρ in [0, 1)
      "distance_ratio": [...],         # k: geometric mean of estimated / true distance of the rats spotted
      "distance_log_sd": [...],        # k: standard deviation of its logarithm
      "in_view": [[...], ...], "spotted": [[...], ...], "unmatched": 0,   # optional: the counts measured
      "transitions": [[n11, n10, n01, n00], ...],  # optional: per distance bin, a rat in view on two frames
                                                   # running: spotted then spotted, spotted then missed, ...
      "log_ratio": [[n, sum, sum of squares], ...]  # optional: per distance bin, log(estimated / true distance)
    }

A rat outside the distance edges is never spotted; a bearing past the last edge takes the
last bearing bin. Run `python -m swarm.sightings --help`.
"""

from __future__ import annotations

import argparse
import bisect
import functools
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from detectors.cli import add_detector_imgsz_argument, add_mirror_filter_arguments, mirror_filter_choice
from ledcomm.atomic import atomic_write_text
from ledcomm.errors import ConfigError, LedcommError, document_fields, in_file, reject_unknown
from ledcomm.yamlfile import load_json_mapping
from swarm.resume import EpisodeStore, code_identity, resume_path

FORMAT, VERSION = "swarm.rat_sightings", 1

DOCUMENT_KEYS = ("format", "version", "source", "edges_m", "bearing_edges_deg", "p_spot", "persistence",
                 "distance_ratio", "distance_log_sd", "in_view", "spotted", "unmatched", "transitions", "log_ratio")
"""The keys a `rat_sightings.json` may hold: the table's, then the counts it was measured from (optional)."""

EDGES_M: tuple[float, ...] = (0.0, 0.15, 0.27, 0.35, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
"""Distance bins sightings are counted in, metres: fine near the robot (the blind zone ends about 0.27 m out)."""

BEARING_EDGES_DEG: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0)
"""|bearing| bins from the camera's axis, degrees (the picture spans ±30°)."""

MIN_RATIO_SAMPLES = 10
"""A distance bin needs this many spotted rats for its measured distance ratio; fewer keep `DEFAULT_RATIO`."""

DEFAULT_RATIO, DEFAULT_LOG_SD = 1.0, 0.05
"""Estimated / true rat distance where nothing was measured: unbiased, 5 % spread (as every other distance)."""

MEASURE_SEEDS = range(100, 108)
"""Seeds `measure` runs by default: apart from the seeds 0-7 `benchmarks/bench_modes.py` compares the modes on."""


def _bins(edges: Sequence[float], values, clip_high: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Bin index of each value and whether it lies inside the edges (past the last edge counts as inside with
    `clip_high`, in the last bin)."""
    v = np.asarray(values, dtype=np.float64)
    k = np.searchsorted(edges, v, side="right") - 1
    last = len(edges) - 2
    if clip_high:
        k = np.where(v >= edges[-1], last, k)
    inside = (k >= 0) & (k <= last)
    return np.minimum(np.maximum(k, 0), last), inside  # np.clip's checks of the integer bounds cost more


def _bin(edges: Sequence[float], value: float, clip_high: bool = False) -> tuple[int, bool]:
    """`_bins` of one value (finite)."""
    k = bisect.bisect_right(edges, value) - 1
    last = len(edges) - 2
    if clip_high and value >= edges[-1]:
        k = last
    return min(max(k, 0), last), 0 <= k <= last


@dataclass
class SightingCounts:
    """Rats in view and spotted per distance and bearing bin, added up over frames (and episodes).

    Attributes:
        edges_m: k+1 increasing distance bin edges, metres.
        bearing_edges_deg: b+1 increasing |bearing| bin edges, degrees.
        in_view: (k, b) int, rats in view per bin.
        spotted: (k, b) int, of those, rats a detection matched.
        unmatched: rat detections that matched no rat in view (false sightings, or rats the view test calls hidden).
        transitions: (k, 4) int, per distance bin (of the later frame), a robot's rat in view on two frames
            running: spotted then spotted, spotted then missed, missed then spotted, missed then missed.
        log_ratio: (k, 3) float, per distance bin, over the rats spotted with a distance estimate:
            count, sum and sum of squares of log(estimated / true distance).
    """

    edges_m: tuple[float, ...] = EDGES_M
    bearing_edges_deg: tuple[float, ...] = BEARING_EDGES_DEG
    in_view: np.ndarray = field(default=None)  # type: ignore[assignment]
    spotted: np.ndarray = field(default=None)  # type: ignore[assignment]
    unmatched: int = 0
    transitions: np.ndarray = field(default=None)  # type: ignore[assignment]
    log_ratio: np.ndarray = field(default=None)  # type: ignore[assignment]
    _last: dict = field(default_factory=dict, repr=False)
    _frame: int = field(default=0, repr=False)

    def __post_init__(self) -> None:
        shape = (len(self.edges_m) - 1, len(self.bearing_edges_deg) - 1)
        self.in_view = np.zeros(shape, np.int64) if self.in_view is None else np.asarray(self.in_view, np.int64)
        self.spotted = np.zeros(shape, np.int64) if self.spotted is None else np.asarray(self.spotted, np.int64)
        self.transitions = (np.zeros((shape[0], 4), np.int64) if self.transitions is None
                            else np.asarray(self.transitions, np.int64))
        if self.in_view.shape != shape or self.spotted.shape != shape or (self.spotted < 0).any() \
                or (self.spotted > self.in_view).any():
            raise ConfigError(f"rat sightings: in_view / spotted must be {shape[0]}x{shape[1]} counts, "
                              "0 <= spotted <= in_view")
        self.log_ratio = (np.zeros((shape[0], 3)) if self.log_ratio is None
                          else np.asarray(self.log_ratio, np.float64))
        if self.transitions.shape != (shape[0], 4) or (self.transitions < 0).any():
            raise ConfigError(f"rat sightings: transitions must be {shape[0]} rows of 4 counts >= 0")
        if self.log_ratio.shape != (shape[0], 3) or not np.isfinite(self.log_ratio).all() \
                or (self.log_ratio[:, [0, 2]] < 0).any():
            raise ConfigError(f"rat sightings: log_ratio must be {shape[0]} rows of (count, sum, sum of squares)")

    def add(self, rats: Sequence[tuple[int, int, float, float, float | None]], unmatched: int = 0) -> None:
        """Count one frame's `(observer, rat, distance_m, bearing_rad, estimated_m)` tuples (`ReadStats.rats`;
        `estimated_m` None: not spotted).

        Call once per frame, in order: a pair seen on the frame before adds a transition.
        Distances outside the edges are left out.
        """
        self._frame += 1
        for observer, rat, true_m, bearing, est_m in rats:  # a handful a frame: one by one, in plain floats
            kk, ok = _bin(self.edges_m, true_m)
            bb, _ = _bin(self.bearing_edges_deg, math.degrees(abs(bearing)), clip_high=True)
            now = est_m is not None
            if ok:
                self.in_view[kk, bb] += 1
                self.spotted[kk, bb] += now
            if ok and now and est_m > 0 and true_m > 0:
                r = math.log(est_m / true_m)
                self.log_ratio[kk] += (1.0, r, r * r)
            before = self._last.get((observer, rat))
            if ok and before is not None and before[0] == self._frame - 1:
                self.transitions[kk, 2 * (not before[1]) + (not now)] += 1
            self._last[(observer, rat)] = (self._frame, now)
        self.unmatched += int(unmatched)

    def persistence(self) -> float:
        """ρ: P(spotted | spotted the frame before) - P(spotted | missed it), per distance bin, weighted by frame
        pairs over the bins where both came up; clipped to [0, 0.99]; 0 without such pairs."""
        t = self.transitions
        after_hit, after_miss = t[:, 0] + t[:, 1], t[:, 2] + t[:, 3]
        both = (after_hit > 0) & (after_miss > 0)
        if not both.any():
            return 0.0
        rho = t[both, 0] / after_hit[both] - t[both, 2] / after_miss[both]
        w = (after_hit + after_miss)[both]
        return float(np.clip((rho * w).sum() / w.sum(), 0.0, 0.99))

    def distance_error(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Per distance bin, the geometric mean of estimated / true distance and the sd of its logarithm
        (`DEFAULT_RATIO`, `DEFAULT_LOG_SD` where fewer than `MIN_RATIO_SAMPLES` rats were spotted)."""
        ratio, sd = [], []
        for n, total, squares in self.log_ratio.tolist():
            if n < MIN_RATIO_SAMPLES:
                ratio.append(DEFAULT_RATIO)
                sd.append(DEFAULT_LOG_SD)
                continue
            mean = total / n
            ratio.append(math.exp(mean))
            sd.append(math.sqrt(max(squares / n - mean * mean, 0.0)))
        return tuple(ratio), tuple(sd)

    def to_json(self) -> dict:
        """`{"edges_m", "bearing_edges_deg", "in_view", "spotted", "unmatched", "transitions", "log_ratio"}` (the
        `rat_sightings` metric)."""
        return {"edges_m": list(self.edges_m), "bearing_edges_deg": list(self.bearing_edges_deg),
                "in_view": self.in_view.tolist(), "spotted": self.spotted.tolist(), "unmatched": self.unmatched,
                "transitions": self.transitions.tolist(), "log_ratio": self.log_ratio.round(9).tolist()}

    @classmethod
    def from_json(cls, data: dict) -> SightingCounts:
        """The counts of a `to_json` document.

        Raises:
            ConfigError: a missing field or counts of the wrong shape.
        """
        with document_fields("rat sightings"):
            return cls(tuple(float(v) for v in data["edges_m"]), tuple(float(v) for v in data["bearing_edges_deg"]),
                       np.array(data["in_view"], np.int64), np.array(data["spotted"], np.int64),
                       int(data.get("unmatched", 0)),
                       np.array(data["transitions"], np.int64) if "transitions" in data else None,
                       np.array(data["log_ratio"], np.float64) if "log_ratio" in data else None)

    @classmethod
    def total(cls, documents: Sequence[dict]) -> SightingCounts:
        """The sum of several `to_json` documents (episode metrics) counted on the same bins.

        Raises:
            ConfigError: the documents were counted on different bins.
        """
        parts = [cls.from_json(d) for d in documents]
        out = cls(parts[0].edges_m, parts[0].bearing_edges_deg) if parts else cls()
        for c in parts:
            if (c.edges_m, c.bearing_edges_deg) != (out.edges_m, out.bearing_edges_deg):
                raise ConfigError(f"rat sightings counted on different bins: {list(out.edges_m)} / "
                                  f"{list(out.bearing_edges_deg)} vs {list(c.edges_m)} / {list(c.bearing_edges_deg)}")
            out.in_view += c.in_view
            out.spotted += c.spotted
            out.unmatched += c.unmatched
            out.transitions += c.transitions
            out.log_ratio += c.log_ratio
        return out

    def rate(self) -> float | None:
        """Share of rats in view that were spotted (None with none in view)."""
        n = int(self.in_view.sum())
        return float(self.spotted.sum()) / n if n else None


@dataclass(frozen=True)
class RatSightings:
    """P(a rat in view is spotted) by distance and bearing: what `channel` mode draws rat sightings from.

    Attributes:
        edges_m: k+1 increasing distance bin edges, metres, the first >= 0.
        bearing_edges_deg: b+1 increasing |bearing| bin edges, degrees, the first >= 0.
        p_spot: k rows of b probabilities in [0, 1].
        persistence: ρ in [0, 1), how often a robot's rat in view keeps the last frame's outcome
            (module docstring).
        distance_ratio: k geometric means (> 0) of estimated / true distance (default: unbiased).
        distance_log_sd: k spreads (>= 0) of its logarithm (default: 5 %).
        source: where the table came from.
        counts: the measured counts behind it, or None (the geometric rule).
    """

    edges_m: tuple[float, ...]
    bearing_edges_deg: tuple[float, ...]
    p_spot: tuple[tuple[float, ...], ...]
    persistence: float = 0.0
    distance_ratio: tuple[float, ...] | None = None
    distance_log_sd: tuple[float, ...] | None = None
    source: str = ""
    counts: SightingCounts | None = None

    def __post_init__(self) -> None:
        for name, e in (("edges_m", self.edges_m), ("bearing_edges_deg", self.bearing_edges_deg)):
            rising = all(b > a for a, b in zip(e, e[1:], strict=False))
            if len(e) < 2 or not all(math.isfinite(v) for v in e) or e[0] < 0 or not rising:
                raise ConfigError(f"rat sightings {name}={list(e)} must be >= 2 increasing finite values >= 0")
        k, b = len(self.edges_m) - 1, len(self.bearing_edges_deg) - 1
        if len(self.p_spot) != k or any(len(row) != b for row in self.p_spot):
            raise ConfigError(f"rat sightings p_spot needs {k} rows of {b} values (one per bin)")
        for i, row in enumerate(self.p_spot):
            for j, v in enumerate(row):
                if not 0.0 <= v <= 1.0:  # also rejects NaN
                    raise ConfigError(f"rat sightings p_spot[{i}][{j}]={v}: must be a probability in [0, 1]")
        if not isinstance(self.persistence, (int, float)) or not 0.0 <= self.persistence < 1.0:
            raise ConfigError(f"rat sightings persistence={self.persistence}: must be in [0, 1)")
        for name, default, lo in (("distance_ratio", DEFAULT_RATIO, 0.0), ("distance_log_sd", DEFAULT_LOG_SD, -1.0)):
            values = getattr(self, name)
            values = (default,) * k if values is None else tuple(float(v) for v in values)
            if len(values) != k or not all(math.isfinite(v) and v > lo for v in values):
                raise ConfigError(f"rat sightings {name}={list(values)}: needs {k} finite values "
                                  f"{'> 0' if lo == 0 else '>= 0'}")
            object.__setattr__(self, name, values)

    @functools.cached_property
    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The distance and bearing edges, p_spot, distance ratios and log spreads as arrays, made once (they
        are looked up every frame)."""
        return (np.asarray(self.edges_m, dtype=np.float64), np.asarray(self.bearing_edges_deg, dtype=np.float64),
                np.asarray(self.p_spot), np.asarray(self.distance_ratio), np.asarray(self.distance_log_sd))

    @property
    def reach_m(self) -> float:
        """Farthest a rat can be spotted, metres (the last distance edge)."""
        return self.edges_m[-1]

    def probability(self, dist_m, bearing_rad) -> np.ndarray:
        """P(spotted) of rats at `dist_m` (metres) and `bearing_rad` from the camera's axis (array-likes)."""
        edges, bearing_edges, p_spot, _, _ = self._arrays
        k, inside = _bins(edges, dist_m)
        b, _ = _bins(bearing_edges, np.degrees(np.abs(np.asarray(bearing_rad, dtype=np.float64))), clip_high=True)
        return np.where(inside, p_spot[k, b], 0.0)

    def estimate_distance(self, dist_m, z) -> np.ndarray:
        """What the camera would take for rats at `dist_m` (metres): the bin's ratio times exp(log sd * z).

        Args:
            dist_m: true distances (array-like).
            z: standard normal draws, one per distance.
        """
        d = np.asarray(dist_m, dtype=np.float64)
        edges, _, _, ratio, log_sd = self._arrays
        k, _ = _bins(edges, d)
        return d * ratio[k] * np.exp(log_sd[k] * np.asarray(z))

    @classmethod
    def geometric(cls, near_m: float, far_m: float) -> RatSightings:
        """Every rat from `near_m` (the camera's blind zone) to `far_m` spotted, none elsewhere, at any bearing."""
        full = (0.0, 180.0)
        if near_m > 0:
            return cls((0.0, near_m, far_m), full, ((0.0,), (1.0,)),
                       source=f"geometric: every rat {near_m:g}-{far_m:g} m")
        return cls((0.0, far_m), full, ((1.0,),), source=f"geometric: every rat within {far_m:g} m")

    @classmethod
    def from_counts(cls, counts: SightingCounts, source: str) -> RatSightings:
        """The measured table: spotted / in view per bin (0 where no rat was in view).

        Raises:
            ConfigError: no rat was in view at all.
        """
        if not counts.in_view.any():
            raise ConfigError("rat sightings: no rat was in view in the episodes counted")
        p = np.divide(counts.spotted, counts.in_view, out=np.zeros(counts.in_view.shape), where=counts.in_view > 0)
        ratio, sd = counts.distance_error()
        return cls(counts.edges_m, counts.bearing_edges_deg, tuple(tuple(float(v) for v in row) for row in p),
                   counts.persistence(), ratio, sd, source, counts)

    def to_json(self) -> dict:
        """The JSON document of the module docstring."""
        doc = {"format": FORMAT, "version": VERSION, "source": self.source, "edges_m": list(self.edges_m),
               "bearing_edges_deg": list(self.bearing_edges_deg),
               "p_spot": [[round(v, 6) for v in row] for row in self.p_spot], "persistence": round(self.persistence, 6),
               "distance_ratio": [round(v, 6) for v in self.distance_ratio],
               "distance_log_sd": [round(v, 6) for v in self.distance_log_sd]}
        if self.counts is not None:
            doc.update({k: v for k, v in self.counts.to_json().items() if k not in doc})
        return doc

    @classmethod
    def from_json(cls, data: dict) -> RatSightings:
        """Build the table from its JSON document.

        Raises:
            ConfigError: wrong format or version, a missing field, or a bad value (named).
        """
        if data.get("format") != FORMAT:
            raise ConfigError(f"rat sightings: 'format' must be {FORMAT!r}")
        if data.get("version") != VERSION:
            raise ConfigError(f"rat sightings: version {data.get('version')!r} unsupported (this reader: {VERSION})")
        reject_unknown(data, DOCUMENT_KEYS, "rat sightings")
        with document_fields("rat sightings"):
            counts = SightingCounts.from_json(data) if "in_view" in data else None
            return cls(tuple(float(v) for v in data["edges_m"]), tuple(float(v) for v in data["bearing_edges_deg"]),
                       tuple(tuple(float(v) for v in row) for row in data["p_spot"]),
                       float(data.get("persistence", 0.0)), data.get("distance_ratio"), data.get("distance_log_sd"),
                       str(data.get("source", "")), counts)

    @classmethod
    def load(cls, path: str | Path) -> RatSightings:
        """Read a `rat_sightings.json`.

        Raises:
            ConfigError: the file is missing, not JSON, or not a valid table.
        """
        data = load_json_mapping(path, "rat sightings")
        with in_file(path):
            return cls.from_json(data)

    def save(self, path: str | Path) -> Path:
        """Write the table atomically (temp file in the same folder, then `os.replace`)."""
        return atomic_write_text(path, json.dumps(self.to_json(), indent=2) + "\n")


def measure(seeds: Sequence[int], duration_s: float, *, detector: str | None = None, decoder: str | None = None,
            mirror_filter: str | None = "shipped", detector_imgsz: int | None = None, progress: bool = False,
            resume: str | Path | None = None) -> RatSightings:
    """Run the default warehouse in `camera` mode on `seeds` and turn its rat sightings into a table.

    Policies alternate with the seed (empathetic on even seeds), so both policies' ways of
    moving are in the sample. Episodes stop at the goal like `ledcomm run`'s.

    Args:
        seeds: episode seeds (>= 1 of them).
        duration_s: simulated seconds at most per episode (> 0).
        detector, decoder: camera mode's weights (None: the shipped ones).
        mirror_filter: the mirror-image filter behind the detector (`EpisodeConfig.mirror_filter`).
        detector_imgsz: the detector's input size (None: the size its weights were trained at).
        progress: show a progress bar over the episodes.
        resume: a file that keeps each finished episode's counts (rewritten atomically after each
            one), so a killed run goes on where it stopped; the caller removes it when done.

    Raises:
        ConfigError: no seeds, a bad `detector_imgsz`, or a `resume` file from other settings (weights, size,
            duration, code), named.
    """
    from tqdm import tqdm

    from datasets.io import sha256_file
    from detectors.shipped import CNN_ONNX, CNN_WEIGHTS, DETECTOR_ONNX, MIRROR_ONNX, MIRROR_WEIGHTS
    from swarm.config import EpisodeConfig
    from swarm.episode import run_episode

    if not seeds:
        raise ConfigError("rat sightings: measure needs at least one seed")
    weights = Path(detector) if detector else DETECTOR_ONNX
    weights_sha = sha256_file(weights)
    size = "" if detector_imgsz is None else f" at imgsz {detector_imgsz}"
    source = (f"camera mode, default warehouse, seeds {list(seeds)}, up to {duration_s:g} s each; "
              f"detector {weights.name}{size} sha256 {weights_sha[:12]}, mirror filter {mirror_filter or 'none'}, "
              f"decoder {decoder or 'shipped cnn'}")
    shipped_decoder = (CNN_WEIGHTS, CNN_ONNX) if decoder in (None, "cnn") else ()
    shipped_mirror = (MIRROR_WEIGHTS, MIRROR_ONNX) if mirror_filter == "shipped" else ()
    settings = {"duration_s": duration_s, "detector": f"{weights.name}{size} sha256 {weights_sha}",
                "decoder": _identity(decoder, shipped_decoder),
                "mirror_filter": _identity(mirror_filter, shipped_mirror), "code": code_identity()}
    configs = {seed: EpisodeConfig(mode="camera", policy="empathetic" if seed % 2 == 0 else "egoistic", seed=int(seed),
                                   duration_s=duration_s, detector=detector, decoder=decoder,
                                   mirror_filter=mirror_filter, detector_imgsz=detector_imgsz)
               for seed in seeds}  # every setting checked before the first episode
    store = EpisodeStore(resume, settings, fmt=PARTIAL_FORMAT, what="rat sightings") if resume else None
    def counts(cfg: EpisodeConfig) -> dict:
        return run_episode(cfg).metrics["rat_sightings"]

    done = {}
    for seed in tqdm(list(seeds), desc="camera episodes", unit="episode", disable=not progress):
        done[seed] = counts(configs[seed]) if store is None else store.run(str(seed), counts, configs[seed])
    return RatSightings.from_counts(SightingCounts.total([done[seed] for seed in seeds]), source)


PARTIAL_FORMAT = "swarm.rat_sightings.episodes"
"""Format of `measure`'s resume file: the settings and each finished episode's counts."""


def _identity(weights: str | Path | None, files: Sequence[Path] = ()) -> str:
    """How a resume file names weights: a file by its SHA-256, a name ("shipped", "cnn") with the SHA-256s of
    the shipped `files` it stands for (a `git pull` between a kill and its resume may change them)."""
    from datasets.io import sha256_file

    if weights is not None and Path(weights).is_file():
        return f"{Path(weights).name} sha256 {sha256_file(Path(weights))}"
    shas = [f"{f.name} sha256 {sha256_file(f)}" for f in files if f.is_file()]
    return " ".join([str(weights), *shas])


def sightings_table(table: RatSightings) -> str:
    """The measured table as text: per distance bin, rats in view and the share spotted (overall and by
    bearing), and the distance estimates' geometric mean ratio ×/ spread."""
    c = table.counts
    be = table.bearing_edges_deg
    head = "distance (m)  in view  spotted  " + "  ".join(f"|b| {lo:g}-{hi:g}°" for lo, hi in zip(be, be[1:],
                                                                                                  strict=False))
    head += "  est/true distance"
    lines = [head]
    for i, (lo, hi) in enumerate(zip(table.edges_m, table.edges_m[1:], strict=False)):
        n, s = int(c.in_view[i].sum()), int(c.spotted[i].sum())
        cells = "  ".join(f"{p:7.2f} ({m:4d})" if m else f"{'-':>7s} ({m:4d})"
                          for p, m in zip(table.p_spot[i], c.in_view[i], strict=True))
        lines.append(f"{lo:4.2f}-{hi:4.2f}     {n:7d}  {s / n if n else float('nan'):7.2f}  {cells}  "
                     f"{table.distance_ratio[i]:5.2f} ×/ {math.exp(table.distance_log_sd[i]):4.2f}")
    return "\n".join(lines)


def _seeds(text: str) -> list[int]:
    """`100-107` or `1,5,9` as a list of seeds."""
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-"))
            return list(range(lo, hi + 1))
        return [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds {text!r}: expected FIRST-LAST or a comma list") from None


def main(argv: Sequence[str] | None = None) -> int:
    from ledcomm.atomic import output_path

    parser = argparse.ArgumentParser(
        prog="python -m swarm.sightings",
        description="Measure in camera mode how often the detector spots a rat in view (by distance and "
                    "bearing), how long its misses last and how far off it takes a rat, and write the "
                    "rat_sightings.json channel mode draws its rat sightings from.")
    parser.add_argument("--out", type=output_path, required=True,
                        help="rat_sightings.json to write (atomically); a killed run started again with the same "
                             "--out and settings goes on from its last finished episode")
    parser.add_argument("--seeds", type=_seeds, default=list(MEASURE_SEEDS),
                        help="episode seeds, FIRST-LAST or a comma list (default 100-107: not the seeds "
                             "bench_modes compares the modes on)")
    parser.add_argument("--duration", type=float, default=60.0,
                        help="simulated seconds per episode at most (default 60)")
    parser.add_argument("--detector", default=None, help="YOLO weights (default: the shipped ones)")
    add_detector_imgsz_argument(parser, "the robots' cameras")
    add_mirror_filter_arguments(parser, "the robots read them", "--detector")
    parser.add_argument("--decoder", default=None, help="cnn, classical or a weights file (default: the shipped cnn)")
    args = parser.parse_args(argv)
    try:
        if not args.duration > 0:
            raise ConfigError(f"--duration {args.duration}: must be > 0")
        table = measure(args.seeds, args.duration, detector=args.detector, decoder=args.decoder,
                        mirror_filter=mirror_filter_choice(args), detector_imgsz=args.detector_imgsz,
                        progress=True, resume=resume_path(args.out))
        table.save(args.out)
    except LedcommError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    resume_path(args.out).unlink(missing_ok=True)
    print(sightings_table(table))
    print(f"persistence {table.persistence:.2f}; rat detections matching no rat in view: {table.counts.unmatched}; "
          f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
