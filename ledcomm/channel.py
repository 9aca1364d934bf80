"""The LED channel model: how often a tower in view is detected and its message read right.

A `ChannelModel` turns viewing conditions (distance, bearing, elevation, ambient light,
occlusion, a reflection in view) into one of four outcomes for one LED frame, and, for the
wrong outcomes, a corrupted frame that a decoder could have read. The swarm's `channel`
perception mode samples it instead of rendering and decoding images.

File format (`channel.json`, format `ledcomm.channel`, version 1)::

    {
      "format": "ledcomm.channel",
      "version": 1,
      "placeholder": false,            # true only for the built-in default
      "source": "free text: command, dataset, decoder, date",
      "nominal": {
        "conditions": {"distance_m": 1.0, "bearing_deg": 0.0, "elevation_deg": 0.0,
                       "ambient": 1.0, "occlusion": 0.0, "reflection": 0.0},
        "detect": 0.99,                # P(tower detected) at the nominal conditions
        "outcomes": [0.97, 0.025, 0.005]   # P(correct, detected-wrong, undetected-wrong | detected)
      },
      "axes": {                        # one sweep per condition, others held at nominal
        "distance_m": {
          "edges": [0.0, 0.5, 1.0, ...],      # k+1 increasing bin edges
          "detect": [...],                    # k probabilities
          "outcomes": [[c, dw, uw], ...],     # k rows, each summing to 1
          "counts": [...]                     # optional: k sample counts the bin was measured on
        },
        ...                            # any subset of CONDITION_AXES
      },
      "row_confusion": [[...7 floats...] x 7]   # P(read symbol | shown symbol), rows sum to 1;
                                               # symbols 0..5 colours, 6 off / not visible
    }

How the sweeps combine: the robustness bench varies one condition at a time around the
nominal point, so the model treats the conditions as independent factors. A probability
at arbitrary conditions is the nominal value times, for every axis, the ratio of that
axis' value in the condition's bin to its value in the nominal condition's bin (clipped
to [0, 1]); this is done for P(detect) and P(correct | detected), so the nominal
conditions give exactly the nominal probabilities. The wrong mass `1 - P(correct)` is split between detected and
undetected errors by the wrong-mass-weighted mean of the axes' undetected shares. A value
outside an axis' edges uses the nearest edge bin.

`default_model()` is a **placeholder built in code** (marked `"placeholder": true`): smooth
guesses shaped like a small-LED camera channel, used only until `ledcomm bench` measures
and writes a real `channel.json`. Numbers it produces are not measurements.
"""

from __future__ import annotations

import bisect
import json
import math
import numbers
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path

import numpy as np

from ledcomm.atomic import atomic_write_text
from ledcomm.codec import N_USED_CODES, symbols_to_codes
from ledcomm.errors import ConfigError, document_fields, in_file, reject_unknown
from ledcomm.frame import N_ROWS, LedFrame, as_frame
from ledcomm.palette import N_CLASSES, N_DATA_SYMBOLS
from ledcomm.values import check_rng, is_integer, is_number
from ledcomm.yamlfile import load_json_mapping

FORMAT = "ledcomm.channel"
VERSION = 1

CONDITION_AXES: tuple[str, ...] = ("distance_m", "bearing_deg", "elevation_deg", "ambient", "occlusion", "reflection")
"""Conditions a model may be binned over, in file order."""

_LIMITS: tuple[tuple[float, float], ...] = ((0.0, math.inf), (-180.0, 180.0), (-90.0, 90.0), (0.0, math.inf),
                                            (0.0, 1.0), (0.0, 1.0))
"""Allowed range of each of `CONDITION_AXES` (distance_m must also be > 0)."""
_LOW, _HIGH = np.array(_LIMITS).T


class Outcome(IntEnum):
    """What became of one frame shown by a tower in view."""

    CORRECT = 0
    DETECTED_WRONG = 1
    UNDETECTED_WRONG = 2
    MISSED = 3


_OUTCOMES: tuple[Outcome, ...] = tuple(Outcome)
"""Every outcome, by its value."""


@dataclass(frozen=True)
class Conditions:
    """Viewing conditions of one tower from one camera.

    Attributes:
        distance_m: camera to tower, metres, > 0.
        bearing_deg: angle of the tower off the optical axis, degrees, in [-180, 180].
        elevation_deg: angle of the tower above (+) or below (-) the optical axis, degrees, [-90, 90].
        ambient: room light relative to nominal (1.0), >= 0.
        occlusion: share of the tower hidden, in [0, 1].
        reflection: 1.0 when a mirror reflection of a robot is in view, else 0.0 (in [0, 1]).
    """

    distance_m: float = 1.0
    bearing_deg: float = 0.0
    elevation_deg: float = 0.0
    ambient: float = 1.0
    occlusion: float = 0.0
    reflection: float = 0.0

    def __post_init__(self) -> None:
        for name, (lo, hi) in zip(CONDITION_AXES, _LIMITS, strict=True):
            v = getattr(self, name)
            if not is_number(v):  # "2" and True are no distances, though float() would take them
                raise ConfigError(f"channel condition {name}={v!r} must be a number")
            try:
                v = float(v)
            except OverflowError:  # an int beyond any float (10**400)
                v = math.inf
            if math.isnan(v) or not lo <= v <= hi or (name == "distance_m" and v <= 0):
                low = f"(0, {hi}]" if name == "distance_m" else f"[{lo}, {hi}]"
                raise ConfigError(f"channel condition {name}={v} out of range {low}")
            object.__setattr__(self, name, v)


def _draw_cumulative(cum: list[float], rng: np.random.Generator) -> int:
    """One index drawn with probability proportional to weights (>= 0, not all 0) given as their running sums."""
    return min(bisect.bisect_right(cum, rng.random() * cum[-1]), len(cum) - 1)


def conditions_array(conditions) -> np.ndarray:
    """`Conditions` objects → float64 (K, 6) in `CONDITION_AXES` order (for the vectorised calls)."""
    rows = [[getattr(c, name) for name in CONDITION_AXES] for c in conditions]
    return np.array(rows, dtype=np.float64).reshape(-1, len(CONDITION_AXES))


def _condition_rows(conditions) -> np.ndarray:
    """Validated float64 (K, 6) conditions from such an array or from a list of `Conditions`.

    Raises:
        ConfigError: another shape, or a value outside its range (NaN included), as `Conditions` checks.
    """
    if isinstance(conditions, (list, tuple)) and all(isinstance(c, Conditions) for c in conditions):
        return conditions_array(conditions)  # each already validated
    try:
        c = np.asarray(conditions, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"channel conditions: not an array of numbers ({err})") from None
    if c.ndim != 2 or c.shape[1] != len(CONDITION_AXES):
        raise ConfigError(f"channel conditions must have shape (K, {len(CONDITION_AXES)}) with columns "
                          f"{', '.join(CONDITION_AXES)}; got {c.shape}")
    ok = (c >= _LOW) & (c <= _HIGH)  # NaN fails both
    ok[:, 0] &= c[:, 0] > 0.0
    if not ok.all():
        row, col = np.argwhere(~ok)[0]
        raise ConfigError(f"channel condition {CONDITION_AXES[col]}={c[row, col]} (row {row}) out of range "
                          f"[{_LOW[col]}, {_HIGH[col]}]")
    return c


@dataclass(frozen=True)
class AxisCurve:
    """One condition's sweep: probabilities per bin.

    Attributes:
        edges: (k+1,) increasing bin edges.
        detect: (k,) P(tower detected) per bin.
        outcomes: (k, 3) P(correct, detected-wrong, undetected-wrong | detected) per bin.
        counts: (k,) samples each bin was measured on, or None.
    """

    edges: tuple[float, ...]
    detect: tuple[float, ...]
    outcomes: tuple[tuple[float, float, float], ...]
    counts: tuple[int, ...] | None = None

    def bin(self, value: float) -> int:
        """Index of the bin holding `value` (values outside the edges use the edge bins)."""
        idx = int(np.searchsorted(self.edges, value, side="right")) - 1
        return min(max(idx, 0), len(self.detect) - 1)


@dataclass(frozen=True)
class ChannelSample:
    """One sampled reading.

    Attributes:
        outcome: what happened to the frame.
        frame: the frame the decoder read (the shown one when CORRECT, a corrupted one for
            the wrong outcomes), or None when MISSED.
    """

    outcome: Outcome
    frame: LedFrame | None


def _objects(*fields: tuple[str, object]) -> None:
    """Refuse a `(name, value)` whose value is not a JSON object."""
    for name, value in fields:
        if not isinstance(value, dict):
            raise ConfigError(f"channel model: '{name}' must be an object, got {type(value).__name__}")


def _number(name: str, value) -> float:
    """A number of the JSON document as a float; a string ("0.9"), a bool or an int beyond any float is refused."""
    if not is_number(value):
        raise ConfigError(f"channel model {name}={value!r}: expected a number")
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(f"channel model {name}: the number is too large") from None


def _numbers(name: str, values) -> tuple[float, ...]:
    """A list of numbers of the JSON document (`_number` on each)."""
    if not isinstance(values, (list, tuple)):
        raise ConfigError(f"channel model {name}={values!r}: expected a list of numbers")
    return tuple(_number(f"{name}[{i}]", v) for i, v in enumerate(values))


def _rows(name: str, rows) -> tuple[tuple[float, ...], ...]:
    """A list of lists of numbers (`_numbers` on each)."""
    if not isinstance(rows, (list, tuple)):
        raise ConfigError(f"channel model {name}={rows!r}: expected a list of lists of numbers")
    return tuple(_numbers(f"{name}[{i}]", r) for i, r in enumerate(rows))


def _probability(name: str, value: float) -> float:
    v = _number(name, value)
    if math.isnan(v) or not 0.0 <= v <= 1.0:
        raise ConfigError(f"channel model {name}={value}: a probability must be in [0, 1]")
    return v


def _is_count(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= 0


def _outcome_row(name: str, row) -> tuple[float, float, float]:
    row = tuple(_probability(name, v) for v in row)
    if len(row) != 3 or abs(sum(row) - 1.0) > 1e-6:
        raise ConfigError(f"channel model {name}: outcomes need 3 probabilities summing to 1, got {list(row)}")
    return row  # type: ignore[return-value]


@dataclass(frozen=True)
class ChannelModel:
    """A measured (or placeholder) LED channel; see the module docstring for the file format.

    Attributes:
        nominal_conditions: the conditions the sweeps are centred on.
        nominal_detect: P(detected) at nominal conditions, in [0, 1].
        nominal_outcomes: (3,) outcome probabilities at nominal conditions (sum 1).
        axes: condition name → `AxisCurve`.
        row_confusion: (7, 7) P(read | shown) per row symbol.
        placeholder: True for the built-in default that nothing measured.
        source: where the numbers came from.
    """

    nominal_conditions: Conditions
    nominal_detect: float
    nominal_outcomes: tuple[float, float, float]
    axes: dict[str, AxisCurve] = field(default_factory=dict)
    row_confusion: tuple[tuple[float, ...], ...] = ()
    placeholder: bool = False
    source: str = ""

    def __post_init__(self) -> None:
        _probability("nominal.detect", self.nominal_detect)
        outcomes = _outcome_row("nominal.outcomes", self.nominal_outcomes)
        object.__setattr__(self, "nominal_outcomes", outcomes)
        for name, curve in self.axes.items():
            if name not in CONDITION_AXES:
                raise ConfigError(f"channel model axis {name!r} unknown; allowed: {', '.join(CONDITION_AXES)}")
            k = len(curve.detect)
            if k == 0 or len(curve.edges) != k + 1:
                raise ConfigError(f"channel model axes.{name}: {len(curve.edges)} edges need {len(curve.edges) - 1} "
                                  f"detect values (one a bin), got {k}")
            if not np.isfinite(curve.edges).all() or any(np.diff(curve.edges) <= 0):
                raise ConfigError(f"channel model axes.{name}.edges must be finite and increase, "
                                  f"got {list(curve.edges)}")
            for v in curve.detect:
                _probability(f"axes.{name}.detect", v)
            if len(curve.outcomes) != k:
                raise ConfigError(f"channel model axes.{name}.outcomes needs {k} rows, got {len(curve.outcomes)}")
            for row in curve.outcomes:
                _outcome_row(f"axes.{name}.outcomes", row)
            counts = curve.counts
            if counts is not None and (len(counts) != k or not all(_is_count(c) for c in counts)):
                raise ConfigError(f"channel model axes.{name}.counts must be {k} integers >= 0, got {list(counts)}")
        conf = np.asarray(self.row_confusion, dtype=float)
        if conf.shape != (N_CLASSES, N_CLASSES) or np.isnan(conf).any() or (conf < 0).any():
            raise ConfigError(f"channel model row_confusion must be a {N_CLASSES}x{N_CLASSES} matrix of probabilities")
        if not np.allclose(conf.sum(axis=1), 1.0, atol=1e-6):
            raise ConfigError("channel model row_confusion rows must each sum to 1")
        object.__setattr__(self, "row_confusion", tuple(tuple(float(v) for v in r) for r in conf))
        object.__setattr__(self, "_conf", conf)
        object.__setattr__(self, "_row_error", 1.0 - np.diag(conf))
        wrong = []  # per shown symbol: running sums of P(read | shown) over the other symbols
        for shown in range(N_CLASSES):
            p = conf[shown].copy()
            p[shown] = 0.0
            if p.sum() <= 0:
                p = np.ones(N_CLASSES)
                p[shown] = 0.0
            wrong.append(np.cumsum(p).tolist())
        object.__setattr__(self, "_wrong_cumulative", tuple(wrong))
        object.__setattr__(self, "_row_cumulatives", {})  # frame symbols -> `_row_cumulative` (a cache)
        self._build_tables()

    # -- probabilities -------------------------------------------------------------------

    def probabilities(self, conditions: Conditions) -> tuple[float, float, float, float]:
        """P(correct), P(detected-wrong), P(undetected-wrong), P(missed) at `conditions` (sum 1)."""
        return tuple(float(v) for v in self.probabilities_many([conditions])[0])

    def probabilities_many(self, conditions) -> np.ndarray:
        """Vectorised `probabilities`: conditions (K, 6) in `CONDITION_AXES` order, or K `Conditions` → (K, 4).

        Raises:
            ConfigError: conditions of another shape, or a value out of its range (NaN included).
        """
        return np.array(self._outcome_rows(conditions), dtype=np.float64).reshape(-1, 4)

    def _outcome_rows(self, conditions) -> list[tuple[float, float, float, float]]:
        """The four outcome probabilities of each condition row, validated (`_condition_rows`), as plain floats."""
        return [self._bin_probabilities(key) for key in self._bins(_condition_rows(conditions))]

    def _bins(self, c: np.ndarray) -> list[tuple[int, ...]]:
        """The bin of each validated condition row (K, 6) on each of the model's axes, in `axes` order."""
        bins = np.empty((len(c), len(self._tables)), dtype=np.int64)  # type: ignore[attr-defined]
        for a, (name, t) in enumerate(self._tables.items()):  # type: ignore[attr-defined]
            bins[:, a] = t["inner_edges"].searchsorted(c[:, CONDITION_AXES.index(name)], side="right")
        return [tuple(row) for row in bins.tolist()]  # below / above all inner edges: the end bins

    def _bin_probabilities(self, bins: tuple[int, ...]) -> tuple[float, float, float, float]:
        """The four outcome probabilities of conditions in `bins` (one per axis): a function of the bins alone,
        since every axis is a step function, so they are kept per combination of bins (a swarm's towers are
        seen at similar conditions again and again)."""
        cache = self._probabilities  # type: ignore[attr-defined]
        row = cache.get(bins)
        if row is None:
            p_detect, p_correct = self.nominal_detect, self.nominal_outcomes[0]
            wrong = undetected = 0.0
            for t, i in zip(self._tables.values(), bins, strict=True):  # type: ignore[attr-defined]
                detect_ratio, correct_ratio = t["ratios"][i]
                bin_wrong, bin_undetected = t["sums"][i]
                p_detect, p_correct = p_detect * detect_ratio, p_correct * correct_ratio
                wrong, undetected = wrong + bin_wrong, undetected + bin_undetected
            p_detect, p_correct = min(max(p_detect, 0.0), 1.0), min(max(p_correct, 0.0), 1.0)
            dw, uw = self.nominal_outcomes[1:]
            share = undetected / wrong if wrong > 0 else (uw / (dw + uw) if dw + uw > 0 else 0.0)
            miss = 1.0 - p_correct
            row = (p_detect * p_correct, p_detect * miss * (1.0 - share), p_detect * miss * share, 1.0 - p_detect)
            if len(cache) >= 100_000:
                cache.clear()
            cache[bins] = row
        return row

    def _build_tables(self) -> None:
        tables = {}
        for name, curve in self.axes.items():
            i0 = curve.bin(getattr(self.nominal_conditions, name))
            detect = np.asarray(curve.detect, dtype=np.float64)
            out = np.asarray(curve.outcomes, dtype=np.float64)
            tables[name] = {
                "inner_edges": np.asarray(curve.edges[1:-1], dtype=np.float64),  # below / above all: end bins
                "ratios": list(zip((detect / detect[i0] if detect[i0] > 0 else np.ones_like(detect)).tolist(),
                                   (out[:, 0] / out[i0, 0] if out[i0, 0] > 0 else np.ones(len(out))).tolist(),
                                   strict=True)),  # per bin: P(detect), P(correct | detected) over the nominal ones
                "sums": list(zip((out[:, 1] + out[:, 2]).tolist(), out[:, 2].tolist(), strict=True)),  # wrong masses
            }
        object.__setattr__(self, "_tables", tables)
        object.__setattr__(self, "_probabilities", {})  # bins -> outcome probabilities (a cache)

    # -- sampling ------------------------------------------------------------------------

    def sample(self, conditions: Conditions, frame: LedFrame, rng: np.random.Generator) -> ChannelSample:
        """Draw what a camera reads of `frame` shown under `conditions`.

        Args:
            conditions: viewing conditions.
            frame: the frame the tower shows (normally a valid message), an `LedFrame` or 8 ints.
            rng: the source of every random draw.

        Returns:
            the outcome and the frame read (None when MISSED). A DETECTED_WRONG frame always
            fails `ledcomm.decode`; an UNDETECTED_WRONG frame decodes to a different message.
        """
        return self.sample_many([conditions], [frame], rng)[0]

    def sample_many(self, conditions, frames, rng: np.random.Generator) -> list[ChannelSample]:
        """Vectorised `sample`: conditions (K, 6) in `CONDITION_AXES` order (or K `Conditions`) and K frames
        (`LedFrame`s or 8 ints each) → K samples.

        One uniform draw per frame picks its outcome; wrong frames then draw their corruption.

        Raises:
            TypeError: `rng` is not a `numpy.random.Generator`.
            ConfigError: malformed conditions (see `probabilities_many`), or not one frame per condition row.
            DecodeError: a frame that is not 8 symbols.
        """
        check_rng(rng)
        rows = self._outcome_rows(conditions)
        if len(frames) != len(rows):  # before any draw
            raise ConfigError(f"sample_many: {len(rows)} condition rows for {len(frames)} frames")
        out = []
        for (p0, p1, p2, p3), u, frame in zip(rows, rng.random(len(rows)).tolist(), frames, strict=True):
            c0 = p0  # running sums: the outcome whose span holds u times the total
            c1 = c0 + p1
            c2 = c1 + p2
            x = u * (c2 + p3)
            outcome = (x >= c0) + (x >= c1) + (x >= c2)
            out.append(self._corrupt(_OUTCOMES[outcome], as_frame(frame), rng))
        return out

    def _corrupt(self, outcome: Outcome, frame: LedFrame, rng: np.random.Generator) -> ChannelSample:
        if outcome == Outcome.MISSED:
            return ChannelSample(outcome, None)
        if outcome == Outcome.CORRECT:
            return ChannelSample(outcome, frame)
        if outcome == Outcome.DETECTED_WRONG:
            return ChannelSample(outcome, LedFrame(self._detected_error(frame.symbols, rng)))
        bad = self._undetected_error(np.array(frame.symbols, dtype=np.int64), rng)
        if bad is None:  # frame was no message (off rows): no valid neighbour to confuse it with
            return ChannelSample(Outcome.DETECTED_WRONG, LedFrame(self._detected_error(frame.symbols, rng)))
        return ChannelSample(outcome, LedFrame(tuple(bad.tolist())))

    def _wrong_symbol(self, shown: int, rng: np.random.Generator) -> int:
        """A symbol other than `shown`, drawn by the row confusions (uniform where they have none)."""
        return _draw_cumulative(self._wrong_cumulative[shown], rng)  # type: ignore[attr-defined]

    def _row_cumulative(self, symbols: tuple[int, ...]) -> list[float]:
        """Running sums of the chance that each row of a frame showing `symbols` is the one read wrong (each
        row's error rate by its symbol, normalised); kept per frame, as towers show the same few frames."""
        cum = self._row_cumulatives.get(symbols)  # type: ignore[attr-defined]
        if cum is None:
            err = self._row_error[np.array(symbols, dtype=np.int64)]  # type: ignore[attr-defined]
            total = err.sum()
            weights = err / total if total > 0 else np.full(len(symbols), 1.0 / len(symbols))
            cum = np.cumsum(weights).tolist()
            if len(self._row_cumulatives) >= 4096:  # type: ignore[attr-defined]
                self._row_cumulatives.clear()  # type: ignore[attr-defined]
            self._row_cumulatives[symbols] = cum  # type: ignore[attr-defined]
        return cum

    def _detected_error(self, symbols: tuple[int, ...], rng: np.random.Generator) -> tuple[int, ...]:
        """One row read wrong (always caught by the check), drawn from the row confusions."""
        row = _draw_cumulative(self._row_cumulative(symbols), rng)
        out = list(symbols)
        out[row] = self._wrong_symbol(symbols[row], rng)
        return tuple(out)

    def _undetected_error(self, symbols: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
        """Two rows read wrong so that the check still holds and the code is a used one."""
        if (symbols >= N_DATA_SYMBOLS).any():
            return None
        cum = self._row_cumulative(tuple(symbols.tolist()))
        for _ in range(64):
            i = _draw_cumulative(cum, rng)
            new = self._wrong_symbol(int(symbols[i]), rng)
            if new >= N_DATA_SYMBOLS:
                continue
            delta = (new - int(symbols[i])) % N_DATA_SYMBOLS
            j = (i + 1 + int(rng.integers(N_ROWS - 1))) % N_ROWS  # any other row
            out = symbols.copy()
            out[i] = new
            last = N_ROWS - 1
            if last in (i, j):  # a data row and the check row move together
                out[j] = (symbols[j] + delta) % N_DATA_SYMBOLS
            else:  # two data rows move in opposite directions: the sum is unchanged
                out[j] = (symbols[j] - delta) % N_DATA_SYMBOLS
            codes, status = symbols_to_codes(out[None])
            if status[0] == 0 and 0 <= codes[0] < N_USED_CODES:
                return out
        return None

    # -- files ---------------------------------------------------------------------------

    def to_json(self) -> dict:
        """The JSON document of the module docstring."""
        axes = {}
        for name in CONDITION_AXES:
            if name in self.axes:
                c = self.axes[name]
                axes[name] = {
                    "edges": list(c.edges),
                    "detect": list(c.detect),
                    "outcomes": [list(r) for r in c.outcomes],
                    **({"counts": list(c.counts)} if c.counts is not None else {}),
                }
        return {
            "format": FORMAT,
            "version": VERSION,
            "placeholder": self.placeholder,
            "source": self.source,
            "nominal": {
                "conditions": {k: getattr(self.nominal_conditions, k) for k in CONDITION_AXES},
                "detect": self.nominal_detect,
                "outcomes": list(self.nominal_outcomes),
            },
            "axes": axes,
            "row_confusion": [list(r) for r in self.row_confusion],
        }

    @classmethod
    def from_json(cls, data: dict) -> ChannelModel:
        """Build a model from its JSON document.

        Raises:
            ConfigError: wrong format or version, a missing field, or a bad value (named).
        """
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ConfigError(f"channel model: 'format' must be {FORMAT!r}")
        if not is_integer(data.get("version")) or data.get("version") != VERSION:  # true and 1.0 equal 1
            raise ConfigError(f"channel model: version {data.get('version')!r} unsupported (this reader: {VERSION})")
        placeholder, source = data.get("placeholder", False), data.get("source", "")
        if not isinstance(placeholder, bool):
            raise ConfigError(f"channel model: 'placeholder' must be true or false, got {placeholder!r}")
        if not isinstance(source, str):
            raise ConfigError(f"channel model: 'source' must be a string, got {source!r}")
        reject_unknown(data, ["format", "version", "placeholder", "source", "nominal", "axes", "row_confusion"],
                       "channel model")
        with document_fields("channel model"):
            nominal, axes_doc = data["nominal"], data.get("axes", {})
            _objects(("nominal", nominal), ("axes", axes_doc))
            _objects(*((f"axes.{k}", v) for k, v in axes_doc.items()))
            reject_unknown(nominal, ["conditions", "detect", "outcomes"], "channel model nominal")
            _objects(("nominal.conditions", nominal.get("conditions", {})))
            reject_unknown(nominal.get("conditions", {}), CONDITION_AXES, "channel model nominal.conditions")
            for name, c in axes_doc.items():
                reject_unknown(c, ["edges", "detect", "outcomes", "counts"], f"channel model axes.{name}")
            axes = {
                name: AxisCurve(
                    edges=_numbers(f"axes.{name}.edges", c["edges"]),
                    detect=_numbers(f"axes.{name}.detect", c["detect"]),
                    outcomes=_rows(f"axes.{name}.outcomes", c["outcomes"]),
                    counts=tuple(c["counts"]) if "counts" in c else None,
                )
                for name, c in axes_doc.items()
            }
            return cls(
                nominal_conditions=Conditions(**nominal.get("conditions", {})),
                nominal_detect=_number("nominal.detect", nominal["detect"]),
                nominal_outcomes=_numbers("nominal.outcomes", nominal["outcomes"]),
                axes=axes,
                row_confusion=_rows("row_confusion", data["row_confusion"]),
                placeholder=placeholder,
                source=source,
            )

    @classmethod
    def load(cls, path: str | Path) -> ChannelModel:
        """Read a `channel.json`.

        Raises:
            ConfigError: the file is missing, not JSON, or not a valid model.
        """
        data = load_json_mapping(path, "channel model")
        with in_file(path):
            return cls.from_json(data)

    def save(self, path: str | Path) -> Path:
        """Write the model atomically (temp file in the same folder, then `os.replace`)."""
        return atomic_write_text(path, json.dumps(self.to_json(), indent=2) + "\n")


def _curve(edges: list[float], detect: list[float], correct: list[float], undetected_share: float) -> AxisCurve:
    outcomes = tuple((c, (1 - c) * (1 - undetected_share), (1 - c) * undetected_share) for c in correct)
    return AxisCurve(tuple(edges), tuple(detect), outcomes)


def default_model() -> ChannelModel:
    """The built-in PLACEHOLDER channel, used until `ledcomm bench` measures a `channel.json`.

    Shapes only: detection and reading fall off with distance, with off-axis viewing near
    the edge of a wide lens, with darkness and glare, with occlusion and with a reflection
    in view. The numbers are guesses, not measurements; the model says so
    (`placeholder=True`).
    """
    share = 0.05  # one check symbol catches all single-row and 80 % of two-row errors
    # hue neighbours are the likely swaps (red: magenta, yellow; green: cyan, yellow; ...)
    neighbours = {0: (5, 3), 1: (4, 3), 2: (5, 4), 3: (0, 1), 4: (1, 2), 5: (0, 2)}
    conf = np.zeros((N_CLASSES, N_CLASSES))
    for s, (u, v) in neighbours.items():
        conf[s, [s, u, v, N_CLASSES - 1]] = (0.97, 0.01, 0.01, 0.01)
    conf[N_CLASSES - 1, N_CLASSES - 1] = 0.94
    conf[N_CLASSES - 1, :N_DATA_SYMBOLS] = 0.01
    return ChannelModel(
        nominal_conditions=Conditions(),
        nominal_detect=0.99,
        nominal_outcomes=(0.97, 0.03 * (1 - share), 0.03 * share),
        axes={
            "distance_m": _curve(
                [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0],
                [0.995, 0.99, 0.97, 0.92, 0.82, 0.68, 0.5, 0.25],
                [0.985, 0.97, 0.94, 0.88, 0.78, 0.64, 0.45, 0.25],
                share,
            ),
            "bearing_deg": _curve(
                [-180.0, -110.0, -60.0, 60.0, 110.0, 180.0],
                [0.85, 0.95, 0.99, 0.95, 0.85],
                [0.9, 0.95, 0.97, 0.95, 0.9],
                share,
            ),
            "ambient": _curve(
                [0.0, 0.2, 0.5, 2.0, 4.0, 100.0],
                [0.6, 0.9, 0.99, 0.93, 0.7],
                [0.6, 0.88, 0.97, 0.9, 0.65],
                share,
            ),
            "occlusion": _curve(
                [0.0, 0.1, 0.3, 0.5, 1.0],
                [0.99, 0.9, 0.7, 0.3],
                [0.97, 0.6, 0.3, 0.1],
                share,
            ),
            "reflection": _curve([0.0, 0.5, 1.0], [0.99, 0.99], [0.97, 0.92], share),
        },
        row_confusion=tuple(tuple(r) for r in conf),
        placeholder=True,
        source="built-in placeholder (ledcomm.channel.default_model); not measured",
    )
