"""`FuzzyState`: a robot's full Table 1 state, ten membership degrees in [0, 1].

The local event flag `e` ("neutralised") is part of the state but not of what a robot
broadcasts; knowledge, similarity and `Message` states use the other nine, in the order of
`ledcomm.message.STATE_PARAMS` (a, n, t, c, d, p, l, f, h).
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ledcomm.errors import StateError
from ledcomm.message import STATE_PARAMS, Message, SignalType, quantise
from ledcomm.values import is_number, is_real

PARAMS: tuple[str, ...] = ("a", "n", "t", "c", "e", "d", "p", "l", "f", "h")
"""The 10 parameters of Table 1, in order."""

BROADCAST_INDEX: tuple[int, ...] = tuple(PARAMS.index(name) for name in STATE_PARAMS)
"""Positions of the 9 broadcast parameters (`STATE_PARAMS`) inside `PARAMS`."""

E_INDEX = PARAMS.index("e")

_broadcast_of = operator.itemgetter(*BROADCAST_INDEX)
"""The 9 broadcast values of a sequence of 10 (`PARAMS` order)."""


def check_unit_array(values, what: str, names: tuple[str, ...] = STATE_PARAMS) -> np.ndarray:
    """Validate an array of membership degrees whose last axis runs over `names`.

    Args:
        values: array-like (..., len(names)).
        what: how the error message calls the array, e.g. "state" or "knowledge".
        names: parameter names of the last axis.

    Returns:
        float64 array, same shape (a copy only where a conversion was needed).

    Raises:
        StateError: not numbers (strings and bools are refused, not converted), wrong last-axis length,
            NaN or a value outside [0, 1]; the message names the offending row, parameter and value.
    """
    try:
        arr = np.asarray(values)
    except (TypeError, ValueError) as exc:
        raise StateError(f"{what}: not an array of numbers ({exc})") from None
    if arr.dtype.kind not in "fiu":  # "0.5" and True are no degrees, though numpy would convert them
        raise StateError(f"{what}: not an array of numbers (got {arr.dtype.name} values)")
    arr = arr.astype(np.float64, copy=False)
    if arr.ndim == 0 or arr.shape[-1] != len(names):
        raise StateError(f"{what}: last axis must have {len(names)} values ({','.join(names)}), got shape {arr.shape}")
    bad = ~((arr >= 0.0) & (arr <= 1.0))  # NaN fails both comparisons
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        row = f"[{', '.join(map(str, where[:-1]))}] " if len(where) > 1 else " "
        raise StateError(f"{what}{row}{names[where[-1]]}={arr[where]}: must be in [0, 1]")
    return arr


@functools.lru_cache(maxsize=4096)
def _state_message(signal: SignalType, levels: tuple[float, ...]) -> Message:
    """The (immutable) message of a signal and quantised state, built and validated once (a robot
    shows the same few again and again)."""
    return Message(signal, levels)


def _param(index: int, name: str) -> property:
    return property(lambda self: float(self.values[index]), doc=f"Membership degree of `{name}`.")


@dataclass(frozen=True, eq=False)
class FuzzyState:
    """Ten membership degrees, one per Table 1 parameter (`PARAMS` order).

    Attributes:
        values: float64 array (10,), each in [0, 1], read-only.

    Raises:
        StateError: wrong length, NaN or a value outside [0, 1] (never clipped here;
            use `from_dict(..., clip=True)` to ask for clipping).
    """

    values: np.ndarray

    def __post_init__(self) -> None:
        arr = check_unit_array(self.values, "state", PARAMS)
        if arr.ndim != 1:
            raise StateError(f"state: needs shape ({len(PARAMS)},), got {arr.shape}")
        arr = arr.copy()
        arr.flags.writeable = False
        object.__setattr__(self, "values", arr)

    a = _param(0, "a (others close)")
    n = _param(1, "n (in touch)")
    t = _param(2, "t (long search)")
    c = _param(3, "c (calling for help)")
    e = _param(4, "e (neutralised, local only)")
    d = _param(5, "d (close to neighbour)")
    p = _param(6, "p (target at right)")
    l = _param(7, "l (target at left)")  # noqa: E741 -- Table 1's own symbol
    f = _param(8, "f (fully charged)")
    h = _param(9, "h (helping)")

    @classmethod
    def many(cls, values) -> list[FuzzyState]:
        """One state per row of (N, 10) degrees (`fuzzify_many`'s output), checked once for the whole block.

        Raises:
            StateError: not (N, 10), NaN or a value outside [0, 1] (the message names the row).
        """
        arr = check_unit_array(values, "states", PARAMS)
        if arr.ndim != 2:
            raise StateError(f"states: needs shape (N, {len(PARAMS)}), got {arr.shape}")
        arr = arr.copy()
        arr.flags.writeable = False  # its rows, each state's values, are read-only views
        # every state's `levels` in one array operation: floor(2v + 0.5) / 2 is `quantise`, float for float
        levels = map(_broadcast_of, (np.floor(arr * 2 + 0.5) / 2).tolist())
        states = []
        for row, row_levels in zip(arr, levels, strict=True):
            state = object.__new__(cls)
            object.__setattr__(state, "values", row)
            object.__setattr__(state, "levels", row_levels)
            states.append(state)
        return states

    @classmethod
    def zeros(cls) -> FuzzyState:
        """All degrees 0: alone, idle, not searching, not charged."""
        return cls(np.zeros(len(PARAMS)))

    @classmethod
    def from_dict(cls, mapping: Mapping[str, float], default: float | None = 0.0, clip: bool = False) -> FuzzyState:
        """Build a state from {parameter: degree}.

        Args:
            mapping: degrees by name (any of `PARAMS`).
            default: degree of missing parameters; None makes a missing one an error.
            clip: clip values outside [0, 1] into it instead of raising (NaN still raises).

        Raises:
            StateError: unknown or missing parameter, NaN, or (without `clip`) a value
                outside [0, 1].
        """
        unknown = sorted(str(k) for k in set(mapping) - set(PARAMS))
        if unknown:
            raise StateError(f"unknown state parameter(s) {', '.join(unknown)}; allowed: {','.join(PARAMS)}")
        if default is not None and not is_real(default):
            raise StateError(f"state default={default!r}: must be a number in [0, 1] or None")
        values = np.empty(len(PARAMS))
        for i, name in enumerate(PARAMS):
            if name in mapping:
                if not is_number(mapping[name]):  # "0.5" and True are no degrees, as check_unit_array has it
                    raise StateError(f"state {name}={mapping[name]!r}: must be a number in [0, 1]")
                try:
                    values[i] = float(mapping[name])
                except OverflowError:
                    raise StateError(f"state {name}: must be a number in [0, 1], got one too large") from None
            elif default is None:
                raise StateError(f"state parameter {name} is missing")
            else:
                values[i] = float(default)
        if clip:
            if np.isnan(values).any():
                name = PARAMS[int(np.argmax(np.isnan(values)))]
                raise StateError(f"state {name}=nan: must be in [0, 1]")
            values = np.clip(values, 0.0, 1.0)
        return cls(values)

    @classmethod
    def from_broadcast(cls, values, e: float = 0.0) -> FuzzyState:
        """Build a state from the 9 broadcast degrees (`STATE_PARAMS` order) plus `e`.

        Args:
            values: array-like (9,) in [0, 1].
            e: the local neutralised flag, in [0, 1].
        """
        arr = check_unit_array(values, "broadcast state")
        if arr.ndim != 1:
            raise StateError(f"broadcast state: needs shape ({len(STATE_PARAMS)},), got {arr.shape}")
        if not is_number(e):
            raise StateError(f"state e={e!r}: must be a number in [0, 1]")
        full = np.empty(len(PARAMS))
        full[list(BROADCAST_INDEX)] = arr
        full[E_INDEX] = e
        return cls(full)

    @classmethod
    def from_message(cls, message: Message, e: float = 0.0) -> FuzzyState:
        """The state a state signal carries (levels 0, 0.5, 1), with local flag `e`.

        Raises:
            StateError: the message is an argument signal (it carries no state).
        """
        if message.state is None:
            raise StateError(f"signal {message.signal.cli_name} carries an argument, not a state")
        return cls.from_broadcast(message.state, e)

    @property
    def broadcast(self) -> np.ndarray:
        """The 9 broadcast degrees, float64 array (9,) in `STATE_PARAMS` order (a copy)."""
        return self.values[list(BROADCAST_INDEX)]

    @functools.cached_property
    def levels(self) -> tuple[float, ...]:
        """The 9 broadcast degrees quantised to the levels {0, 0.5, 1} (`STATE_PARAMS` order): what its
        state signals carry."""
        return tuple(map(quantise, _broadcast_of(self.values.tolist())))

    def to_message(self, signal: SignalType | str) -> Message:
        """A state signal carrying this state quantised to the levels {0, 0.5, 1} (`levels`).

        Raises:
            StateError: unknown signal name, or an argument signal.
        """
        return _state_message(SignalType.of(signal), self.levels)

    def replace(self, **changes: float) -> FuzzyState:
        """A copy with some degrees changed, e.g. `state.replace(c=1.0)`."""
        return FuzzyState.from_dict({**self.to_dict(), **changes}, default=None)

    def to_dict(self) -> dict[str, float]:
        """{parameter: degree} over all 10 parameters."""
        return {name: float(v) for name, v in zip(PARAMS, self.values, strict=True)}

    to_json = to_dict

    @classmethod
    def from_json(cls, data: Mapping[str, float]) -> FuzzyState:
        """Inverse of `to_json`: every parameter must be present."""
        return cls.from_dict(data, default=None)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FuzzyState):
            return NotImplemented
        return bool(np.array_equal(self.values, other.values))

    def __hash__(self) -> int:
        return hash((self.values + 0.0).tobytes())  # + 0.0 turns -0.0 into 0.0: equal states hash alike

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={v:g}" for k, v in zip(PARAMS, self.values, strict=True))
        return f"FuzzyState({body})"


def as_queries(states) -> tuple[np.ndarray, bool]:
    """Normalise one or many broadcast states to a validated (B, 9) matrix.

    Args:
        states: a `FuzzyState`, an array-like (9,) or (B, 9), or a sequence of
            `FuzzyState`s.

    Returns:
        (float64 array (B, 9), True when a single state was given).

    Raises:
        StateError: wrong shape, NaN or a value outside [0, 1].
    """
    if isinstance(states, FuzzyState):
        return states.broadcast[None, :], True
    if isinstance(states, (list, tuple)) and states and all(isinstance(s, FuzzyState) for s in states):
        return np.stack([s.broadcast for s in states]), False
    arr = check_unit_array(states, "state")
    if arr.ndim == 1:
        return arr[None, :], True
    if arr.ndim != 2:
        raise StateError(f"state: needs shape ({len(STATE_PARAMS)},) or (B, {len(STATE_PARAMS)}), got {arr.shape}")
    return arr, False


def as_matrix(states, what: str) -> np.ndarray:
    """Validate a non-empty (m, 9) matrix of broadcast states (e.g. a knowledge base).

    Raises:
        StateError: not 2-D, empty, wrong width, NaN or a value outside [0, 1].
    """
    arr = check_unit_array(states, what)
    if arr.ndim != 2:
        raise StateError(f"{what}: needs shape (m, {len(STATE_PARAMS)}), got {arr.shape}")
    if arr.shape[0] == 0:
        raise StateError(f"{what}: empty; needs at least 1 state")
    return arr
