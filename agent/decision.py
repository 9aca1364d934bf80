"""The decision module: egoistic or empathetic, by comparing r(A) with r(B).

A is the agent's own state; each B is a state broadcast by a neighbour, evaluated with
the agent's *own* knowledge (the empathising agent imagines the sender's situation from
what it knows). `r(A) ≥ r(B)` keeps the egoistic controller; otherwise the agent drops its
action and helps (empathetic). With several signals the source model weighs the first
one ("first"); "best" weighs the one with the highest r(B).

Signals may be `FuzzyState`s or decoded `ledcomm.Message`s. Only state signals are
evaluated: argument signals (zone ids, evaluations, ...) carry no state to empathise
with, so they are skipped (their reward is reported as None) and never chosen.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from agent.reward import reward
from agent.similarity import Measure
from agent.state import FuzzyState, as_queries
from ledcomm.errors import ConfigError, StateError
from ledcomm.message import Message
from ledcomm.values import is_integer, is_real

RULES: tuple[str, ...] = ("first", "best")
"""How to pick the one signal weighed against r(A) when several arrive."""

MODES: tuple[str, ...] = ("egoistic", "empathetic")


def check_rule(rule: str) -> str:
    """Validate a signal-selection rule.

    Raises:
        ConfigError: not one of `RULES`.
    """
    if rule not in RULES:
        raise ConfigError(f"rule {rule!r}: unknown; allowed: {', '.join(RULES)}")
    return rule


@dataclass(frozen=True)
class Decision:
    """Outcome of one decision, loggable as JSON.

    Attributes:
        mode: "egoistic" or "empathetic".
        r_own: r(A), the reward of the agent's own state.
        r_signals: r(B) of each incoming signal, in input order; None for a signal not
            evaluated (an argument signal, or any signal when empathy is off).
        candidate: index of the signal weighed against r(A), or None when no state
            signal came in (or empathy is off).
        chosen: index of the signal the agent helps (= `candidate` when empathetic),
            None when egoistic.
        rule: the selection rule used.

    Raises:
        StateError: inconsistent fields (unknown mode, an index out of range, a chosen
            signal in egoistic mode).
    """

    mode: str
    r_own: float
    r_signals: tuple[float | None, ...] = ()
    candidate: int | None = None
    chosen: int | None = None
    rule: str = "first"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise StateError(f"decision mode {self.mode!r}: allowed: {', '.join(MODES)}")
        check_rule(self.rule)
        object.__setattr__(self, "r_signals", tuple(None if r is None else _reward("r_signals", r)
                                                    for r in self.r_signals))
        object.__setattr__(self, "r_own", _reward("r_own", self.r_own))
        for name in ("candidate", "chosen"):
            index = getattr(self, name)
            if index is not None and not (is_integer(index) and 0 <= index < len(self.r_signals)
                                          and self.r_signals[index] is not None):
                raise StateError(f"decision {name}={index!r}: must index an evaluated signal")
        if (self.mode == "empathetic") != (self.chosen is not None):
            raise StateError("decision: an empathetic decision needs a chosen signal, an egoistic one none")
        if self.chosen is not None and self.chosen != self.candidate:
            raise StateError(f"decision chosen={self.chosen}: must equal candidate={self.candidate}")

    @property
    def empathetic(self) -> bool:
        """True when the agent drops its action to help the chosen neighbour."""
        return self.mode == "empathetic"

    @property
    def r_target(self) -> float | None:
        """r(B) of the candidate signal, or None when there was none."""
        return None if self.candidate is None else self.r_signals[self.candidate]

    def to_json(self) -> dict:
        """JSON-ready dict of every field."""
        return {
            "mode": self.mode,
            "r_own": self.r_own,
            "r_signals": list(self.r_signals),
            "candidate": self.candidate,
            "chosen": self.chosen,
            "rule": self.rule,
        }

    @classmethod
    def from_json(cls, data: Mapping) -> Decision:
        """Inverse of `to_json`.

        Raises:
            StateError: not an object, a missing field or a bad value (named).
        """
        if not isinstance(data, Mapping):
            raise StateError(f"decision: expected a JSON object, got {type(data).__name__}")
        try:
            return cls(
                mode=data["mode"],
                r_own=data["r_own"],
                r_signals=tuple(data.get("r_signals", ())),
                candidate=data.get("candidate"),
                chosen=data.get("chosen"),
                rule=data.get("rule", "first"),
            )
        except KeyError as err:
            raise StateError(f"decision: missing field {err.args[0]!r}") from None
        except TypeError as err:
            raise StateError(f"decision: malformed value ({err})") from None


def _reward(name: str, value) -> float:
    """A reward as a float: a finite real number, else `StateError` naming the field."""
    if not is_real(value):
        raise StateError(f"decision {name}={value!r}: a reward must be a finite number")
    return float(value)


def as_signals(signals: Iterable[FuzzyState | Message]) -> tuple[FuzzyState | Message, ...]:
    """The incoming signals as a tuple (a list, tuple or any other iterable of them; a tuple is returned as is).

    Raises:
        TypeError: one `FuzzyState` / `Message` instead of a collection of them, or not an iterable.
    """
    if isinstance(signals, (FuzzyState, Message)):
        raise TypeError(f"signals: expected a list of FuzzyState / Message, got one {type(signals).__name__}; "
                        "wrap it in a list")
    try:
        return tuple(signals)
    except TypeError:
        raise TypeError(f"signals: expected a list of FuzzyState / Message, got {type(signals).__name__}") from None


def signal_states(signals: Iterable[FuzzyState | Message]) -> tuple[np.ndarray, list[int]]:
    """The broadcast states of the state-carrying signals.

    Args:
        signals: `FuzzyState`s and / or `Message`s (see `as_signals`).

    Returns:
        (float64 (k, 9) states, their k indices into `signals`); argument signals are
        left out.

    Raises:
        TypeError: `signals` is not a collection of signals (see `as_signals`).
        StateError: a signal that is neither a `FuzzyState` nor a `Message`.
    """
    rows: list[np.ndarray] = []
    indices: list[int] = []
    for i, signal in enumerate(as_signals(signals)):
        if isinstance(signal, FuzzyState):
            rows.append(signal.broadcast)
        elif isinstance(signal, Message):
            if signal.state is None:
                continue
            rows.append(np.asarray(signal.state, dtype=np.float64))
        else:
            raise StateError(f"signal {i}: expected a FuzzyState or a Message, got {type(signal).__name__}")
        indices.append(i)
    states = np.stack(rows) if rows else np.empty((0, 9))
    return states, indices


def decide(
    own_state,
    signals: Iterable[FuzzyState | Message],
    knowledge,
    rewards,
    rule: str = "first",
    measure: str | Measure = "source",
    p: float = 2.0,
) -> Decision:
    """Choose between the egoistic and the empathetic controller.

    Args:
        own_state: the agent's state A: a `FuzzyState` or 9 broadcast degrees.
        signals: incoming signals (`FuzzyState` or `Message`, in a list or any iterable);
            argument signals are skipped.
        knowledge: the agent's own knowledge states (m, 9).
        rewards: their rewards (m,).
        rule: "first" (the source model: the first state signal) or "best" (the state
            signal with the highest r(B); ties go to the earliest).
        measure: similarity measure name or pairwise callable.
        p: Minkowski order (only for "minkowski").

    Returns:
        The `Decision`; egoistic when no state signal came in or r(A) ≥ r(B).

    Raises:
        TypeError: `signals` is one signal or not an iterable (see `as_signals`).
        StateError: malformed state, signal or knowledge, or a custom measure returning
            values outside [0, 1].
        ConfigError: unknown rule or measure.
    """
    check_rule(rule)
    own, single = as_queries(own_state)
    if not single:
        raise StateError(f"own state: needs one state of 9 values, got shape {own.shape}")
    signals = as_signals(signals)
    states, indices = signal_states(signals)
    values = reward(np.vstack([own, states]), knowledge, rewards, measure, p)
    r_own, r_evaluated = float(values[0]), values[1:]
    r_signals: list[float | None] = [None] * len(signals)
    for i, r in zip(indices, r_evaluated, strict=True):
        r_signals[i] = float(r)
    if not indices:
        return Decision("egoistic", r_own, tuple(r_signals), None, None, rule)
    pick = 0 if rule == "first" else int(np.argmax(r_evaluated))
    candidate = indices[pick]
    empathetic = r_own < r_evaluated[pick]
    return Decision(
        "empathetic" if empathetic else "egoistic",
        r_own,
        tuple(r_signals),
        candidate,
        candidate if empathetic else None,
        rule,
    )
