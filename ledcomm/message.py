"""`Message` and `SignalType`: what a robot says with one LED frame.

Code-space layout (7 data rows of base-6 digits = 6^7 = 279,936 codewords, row 8 is the
check symbol, see `ledcomm.codec`):

* **State signals** carry the robot's 9 broadcast parameters (a, n, t, c, d, p, l, f, h of
  Table 2) quantised to 3 levels {0, 0.5, 1}: 3^9 = 19,683 codewords each. Three levels
  because every value of the initial knowledge (Table 2) is 0, 0.5 or 1 except two 0.1s,
  which round to 0; more levels would not fit (4^9 = 262,144 leaves room for one signal
  type only). These are the signals an empathising neighbour evaluates with r(B).
  10 state signals use 196,830 codewords (at most 14 would fit: 14 × 19,683 = 275,562).
* **Argument signals** carry one small integer instead (a zone id, a charger id, a
  reason, a quantised evaluation outcome), each with its own range, packed after the state
  block. Together they use 1,077 codewords (7 × 64 zone ids, 4 reasons, 5^4 evaluations).
* The remaining 82,029 codewords are **reserved**: decoding it raises `DecodeError`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import IntEnum

from ledcomm.errors import StateError, reject_unknown
from ledcomm.values import is_integer, is_number

STATE_PARAMS: tuple[str, ...] = ("a", "n", "t", "c", "d", "p", "l", "f", "h")
"""The 9 broadcast parameters of Table 2, in order (Table 1 without the local flag `e`)."""

STATE_LEVELS: tuple[float, ...] = (0.0, 0.5, 1.0)
"""Membership levels a broadcast state can carry."""

STATE_CODES = len(STATE_LEVELS) ** len(STATE_PARAMS)
"""Codewords one state signal takes: 3^9 = 19,683."""


class SignalType(IntEnum):
    """Every signal a robot can show. Values are stable: they fix the code layout."""

    # state signals (carry the quantised 9-parameter state)
    PATROLLING = 0
    CHASING = 1
    ENCIRCLING = 2
    CALL_FOR_HELP = 3
    HELPING = 4
    ROBOT_NEARBY = 5
    LOW_BATTERY = 6
    ZONE_EXCHANGE_REQUEST = 7
    GRAIN_ANOMALY_UNCERTAIN = 8
    SEARCHING = 9
    # argument signals (carry one small integer)
    RAT_SPOTTED_MY_AREA = 20
    RAT_SPOTTED_YOUR_AREA = 21
    RECHARGE_GRANTED = 22
    ZONE_EXCHANGE_ACCEPT = 23
    GRAIN_ANOMALY_CERTAIN = 24
    GRAIN_CHECK_CONFIRM = 25
    GRAIN_CHECK_DENY = 26
    INACTIVE = 27
    EVALUATION = 28

    @property
    def cli_name(self) -> str:
        """snake_case name used on the command line, e.g. `call_for_help`."""
        return self.name.lower()

    @property
    def carries_state(self) -> bool:
        """True for signals that carry the 9-parameter state."""
        return self in STATE_SIGNALS

    @property
    def arg_count(self) -> int:
        """Number of argument values (0 for state signals)."""
        return ARG_COUNTS.get(self, 0)

    @classmethod
    def of(cls, signal) -> SignalType:
        """A signal given as a `SignalType`, its name or its number (numpy's too; never a bool or a float).

        Raises:
            StateError: anything else, or an unknown name or number.
        """
        if isinstance(signal, SignalType):
            return signal
        if isinstance(signal, str):
            return cls.from_name(signal)
        if is_integer(signal) and signal in cls._value2member_map_:
            return cls(signal)
        raise StateError(f"message signal {signal!r}: give a SignalType, its name (e.g. 'chasing') or its "
                         "number (0-9 state signals, 20-28 argument signals)")

    @classmethod
    def from_name(cls, name: str) -> SignalType:
        """Look a signal up by its snake_case (or enum) name.

        Raises:
            StateError: not a string, or an unknown name; the message lists the allowed ones.
        """
        if not isinstance(name, str):
            raise StateError(f"signal name must be a string, got {name!r}")
        try:
            return cls[name.strip().upper()]
        except KeyError:
            allowed = ", ".join(s.cli_name for s in cls)
            raise StateError(f"unknown signal {name!r}; allowed: {allowed}") from None


STATE_SIGNALS: tuple[SignalType, ...] = tuple(s for s in SignalType if s.value < 20)

N_ZONES = 64
"""Zone ids 0..63 (an arena is split into at most 64 patrol zones)."""

INACTIVE_REASONS: tuple[str, ...] = ("battery_empty", "fault", "stuck", "neutralised")
"""Reasons an inactive robot can give; the argument is the index."""

EVALUATION_COMPONENTS: tuple[str, ...] = ("rat_neutralised", "grain_saved", "energy_spent", "help_given")
"""Components of the evaluation outcome vector Â, each sent at `EVALUATION_LEVELS` levels."""

EVALUATION_LEVELS = 5
"""Levels per evaluation component: 0, 0.25, 0.5, 0.75, 1 (5^4 = 625 codes)."""

ARG_COUNTS: dict[SignalType, int] = {
    SignalType.RAT_SPOTTED_MY_AREA: N_ZONES,
    SignalType.RAT_SPOTTED_YOUR_AREA: N_ZONES,
    SignalType.RECHARGE_GRANTED: N_ZONES,  # the zone the granting robot takes over
    SignalType.ZONE_EXCHANGE_ACCEPT: N_ZONES,
    SignalType.GRAIN_ANOMALY_CERTAIN: N_ZONES,
    SignalType.GRAIN_CHECK_CONFIRM: N_ZONES,
    SignalType.GRAIN_CHECK_DENY: N_ZONES,
    SignalType.INACTIVE: len(INACTIVE_REASONS),
    SignalType.EVALUATION: EVALUATION_LEVELS ** len(EVALUATION_COMPONENTS),
}


@dataclass(frozen=True)
class Message:
    """A signal type plus its payload: a quantised state or one integer argument.

    Attributes:
        signal: the signal type.
        state: for state signals, 9 values in `STATE_LEVELS`, ordered as `STATE_PARAMS`
            (a {parameter: level} mapping is taken through `state_from_mapping`); None for
            argument signals.
        arg: for argument signals, an integer in 0..signal.arg_count-1 (numpy integers are
            stored as int); None for state signals.
    """

    signal: SignalType
    state: tuple[float, ...] | Mapping[str, float] | None = None
    arg: int | None = None

    def __post_init__(self) -> None:
        signal = SignalType.of(self.signal)
        object.__setattr__(self, "signal", signal)
        if signal.carries_state:
            if self.arg is not None:
                raise StateError(f"{signal.cli_name} carries a state, not an argument")
            if self.state is None:
                raise StateError(f"{signal.cli_name} needs a state of {len(STATE_PARAMS)} values")
            state = self.state
            state = state_from_mapping(state) if isinstance(state, Mapping) else validate_levels(state)
            object.__setattr__(self, "state", state)
        else:
            if self.state is not None:
                raise StateError(f"{signal.cli_name} carries an argument, not a state")
            arg = self.arg
            if not is_integer(arg):
                raise StateError(f"{signal.cli_name} needs an integer argument in 0..{signal.arg_count - 1}")
            if not 0 <= arg < signal.arg_count:
                raise StateError(f"{signal.cli_name}: argument {arg} out of range 0..{signal.arg_count - 1}")
            object.__setattr__(self, "arg", int(arg))

    @property
    def state_dict(self) -> dict[str, float] | None:
        """The state as {parameter: level}, or None for argument signals."""
        return None if self.state is None else dict(zip(STATE_PARAMS, self.state, strict=True))

    def to_json(self) -> dict:
        """JSON-ready dict: `{"signal": name, "state": {...} | null, "arg": int | null}`."""
        return {"signal": self.signal.cli_name, "state": self.state_dict, "arg": self.arg}

    @classmethod
    def from_json(cls, data: Mapping) -> Message:
        """Inverse of `to_json`.

        Raises:
            StateError: not a mapping, no "signal" field, a field it does not have (a typo would be lost), or a
                bad field.
        """
        if not isinstance(data, Mapping):
            raise StateError(f"message JSON: expected a mapping, got {type(data).__name__}")
        if "signal" not in data:
            raise StateError("message JSON: missing field 'signal'")
        reject_unknown(data, ("signal", "state", "arg"), "message JSON", StateError)
        return cls(SignalType.from_name(data["signal"]), data.get("state"), data.get("arg"))

    def __str__(self) -> str:
        return self._text

    @functools.cached_property
    def _text(self) -> str:  # computed once: messages are immutable and often printed
        if self.state is None:
            return f"{self.signal.cli_name}(arg={self.arg})"
        body = ",".join(f"{k}={v:g}" for k, v in zip(STATE_PARAMS, self.state, strict=True))
        return f"{self.signal.cli_name}({body})"


def validate_levels(values) -> tuple[float, ...]:
    """Check 9 state values that must already sit on `STATE_LEVELS`.

    Raises:
        StateError: wrong length, NaN, out of [0, 1], or not one of the levels.
    """
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise StateError(f"state must be {len(STATE_PARAMS)} values ({','.join(STATE_PARAMS)}) or a mapping, "
                         f"got {values!r}")
    values = tuple(values)
    if len(values) != len(STATE_PARAMS):
        raise StateError(f"state needs {len(STATE_PARAMS)} values ({','.join(STATE_PARAMS)}), got {len(values)}")
    out = []
    for name, v in zip(STATE_PARAMS, values, strict=True):
        v = _degree(f"state {name}", v)
        if v not in STATE_LEVELS:
            raise StateError(f"state {name}={v}: a message carries only the levels {STATE_LEVELS}; quantise first")
        out.append(v)
    return tuple(out)


def _degree(what: str, value) -> float:
    """`value` as a float in [0, 1].

    Raises:
        StateError: `{what}={value}: ...` for a non-number, NaN or a value outside [0, 1].
    """
    if not is_number(value):
        raise StateError(f"{what}={value!r}: must be a number in [0, 1]")  # a string or a bool is no degree
    try:
        v = float(value)
    except OverflowError:  # an int beyond any float (10**400)
        raise StateError(f"{what}: must be in [0, 1], got an integer too large for a float") from None
    if not 0.0 <= v <= 1.0:  # NaN fails too
        raise StateError(f"{what}={v}: must be in [0, 1]")
    return v + 0.0  # -0.0 is 0.0 (printed "a=-0" and written -0.0 otherwise)


def quantise(value: float) -> float:
    """Nearest of `STATE_LEVELS` (ties go up: 0.25 → 0.5, 0.75 → 1).

    Raises:
        StateError: `value` is not a number in [0, 1] (NaN included).
    """
    if type(value) is not float or not 0.0 <= value <= 1.0:  # the common case skips the checks (a hot path)
        value = _degree("quantise value", value)
    return math.floor(value * 2 + 0.5) / 2


def state_from_mapping(
    mapping: dict[str, float], *, default: float | None = None, quantize: bool = False
) -> tuple[float, ...]:
    """Turn {param: value} into the 9-tuple of `STATE_PARAMS`.

    Args:
        mapping: values by parameter name.
        default: value for missing parameters; None makes a missing one an error.
        quantize: round values (the default included) to the nearest level instead of
            rejecting them.

    Raises:
        StateError: not a mapping, unknown or missing parameter, or a bad value (named).
    """
    if not isinstance(mapping, Mapping):
        raise StateError(f"state mapping: expected {{parameter: value}}, got {type(mapping).__name__}")
    unknown = sorted(str(k) for k in set(mapping) - set(STATE_PARAMS))
    if unknown:
        raise StateError(f"unknown state parameter(s) {', '.join(unknown)}; allowed: {','.join(STATE_PARAMS)}")
    values = []
    for name in STATE_PARAMS:
        if name in mapping:
            v = mapping[name]
        elif default is None:
            raise StateError(f"state parameter {name} is missing")
        else:
            v = default
        v = _degree(f"state {name}", v)
        values.append(quantise(v) if quantize else v)
    return validate_levels(values)
