"""Learning from evaluated action sequences.

A sequence is the run of states an agent records from its first action without a
realised reward up to the last one before an evaluation signal arrives. The evaluation
carries the outcome vector Â, one degree in [0, 1] per `EVALUATION_COMPONENTS`:

| component | 1 means |
|---|---|
| rat_neutralised | the target rat was neutralised |
| grain_saved | no grain was lost during the sequence |
| energy_spent | the sequence drained a full battery's worth of energy |
| help_given | the agent's help made the difference to a neighbour |

The realised reward is `r̂ = Â · W` with goal weights W. Energy is a cost, so its weight
is <= 0 and the others >= 0. The default `DEFAULT_GOAL_WEIGHTS` = (0.5, 0.3, −0.2, 0.2)
keeps r̂ in [−0.2, 1], on the scale of the Table 2 rewards (chance of success 0..1).

The sequence is aggregated into one representative state, the mean of its states, and
stored with r̂ in the memory: if the nearest stored representative is at least
`threshold`-similar it is strengthened (moved toward the sequence, its count grows),
otherwise a new one is stored, within the memory's capacity (see `agent.memory`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from agent.memory import Memory, Update
from agent.state import as_queries, check_unit_array
from ledcomm.errors import ConfigError, StateError
from ledcomm.message import EVALUATION_COMPONENTS, EVALUATION_LEVELS, Message, SignalType

DEFAULT_GOAL_WEIGHTS: tuple[float, ...] = (0.5, 0.3, -0.2, 0.2)
"""W over `EVALUATION_COMPONENTS`: rat 0.5, grain 0.3, energy −0.2, help 0.2."""

ENERGY_INDEX = EVALUATION_COMPONENTS.index("energy_spent")


MAX_GOAL_WEIGHT = 1e6
"""Largest size of a goal weight: weights of 1e308 passed, then an evaluation's sum overflowed to inf."""


def check_goal_weights(weights) -> np.ndarray:
    """Validate goal weights W.

    Args:
        weights: 4 finite numbers over `EVALUATION_COMPONENTS`; energy_spent <= 0,
            the others >= 0.

    Returns:
        float64 (4,), read-only.

    Raises:
        ConfigError: wrong length, non-finite, or a weight of the wrong sign.
    """
    try:
        w = np.array(weights, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"goal_weights: not numbers ({exc})") from None
    if w.shape != (len(EVALUATION_COMPONENTS),):
        raise ConfigError(
            f"goal_weights: need {len(EVALUATION_COMPONENTS)} values ({', '.join(EVALUATION_COMPONENTS)}), "
            f"got shape {w.shape}"
        )
    for i, name in enumerate(EVALUATION_COMPONENTS):
        ok = w[i] <= 0 if i == ENERGY_INDEX else w[i] >= 0
        if not (math.isfinite(w[i]) and ok and abs(w[i]) <= MAX_GOAL_WEIGHT):
            allowed = "<= 0 (a cost)" if i == ENERGY_INDEX else ">= 0"
            raise ConfigError(f"goal_weights {name}={w[i]}: must be finite, {allowed} and at most {MAX_GOAL_WEIGHT:g} "
                              "in size")
    w.flags.writeable = False
    return w


def check_outcome(outcome) -> np.ndarray:
    """Validate an outcome vector Â: 4 degrees in [0, 1] over `EVALUATION_COMPONENTS`.

    Raises:
        StateError: wrong length, NaN or a value outside [0, 1].
    """
    arr = check_unit_array(outcome, "outcome", EVALUATION_COMPONENTS)
    if arr.ndim != 1:
        raise StateError(f"outcome: needs shape ({len(EVALUATION_COMPONENTS)},), got {arr.shape}")
    return arr


def realised_reward(outcome, weights=DEFAULT_GOAL_WEIGHTS) -> float:
    """r̂ = Â · W.

    Args:
        outcome: Â, 4 degrees in [0, 1].
        weights: W, see `check_goal_weights`.
    """
    return float(check_outcome(outcome) @ check_goal_weights(weights))


def encode_outcome(outcome) -> int:
    """The EVALUATION signal argument for an outcome already on the 5 levels 0, .25, ..., 1.

    Components are base-5 digits, the first component (`rat_neutralised`) the most
    significant: arg = Σ_i level_i · 5^(3 − i).

    Raises:
        StateError: malformed outcome, or a value off the levels.
    """
    arr = check_outcome(outcome)
    steps = arr * (EVALUATION_LEVELS - 1)
    digits = np.rint(steps)
    if not np.array_equal(digits, steps):
        i = int(np.argmax(digits != steps))
        raise StateError(
            f"outcome {EVALUATION_COMPONENTS[i]}={arr[i]}: an evaluation carries only multiples of "
            f"{1 / (EVALUATION_LEVELS - 1):g}; quantise first"
        )
    arg = 0
    for digit in digits.astype(int):
        arg = arg * EVALUATION_LEVELS + int(digit)
    return arg


def decode_outcome(message: Message | int) -> np.ndarray:
    """The outcome vector Â of an EVALUATION message (or its argument); inverse of `encode_outcome`.

    Raises:
        StateError: a message of another signal type, or an argument out of range.
    """
    if isinstance(message, Message):
        if message.signal is not SignalType.EVALUATION:
            raise StateError(f"signal {message.signal.cli_name}: not an evaluation")
        arg = message.arg
    else:
        arg = message
    count = EVALUATION_LEVELS ** len(EVALUATION_COMPONENTS)
    if isinstance(arg, bool) or not isinstance(arg, (int, np.integer)) or not 0 <= arg < count:
        raise StateError(f"evaluation argument {arg!r}: must be an integer in 0..{count - 1}")
    digits = []
    for _ in EVALUATION_COMPONENTS:
        arg, digit = divmod(int(arg), EVALUATION_LEVELS)
        digits.append(digit)
    return np.array(digits[::-1], dtype=np.float64) / (EVALUATION_LEVELS - 1)


def aggregate(sequence) -> np.ndarray:
    """The representative of a sequence of states: their component-wise mean.

    Args:
        sequence: k >= 1 states (k, 9) or `FuzzyState`s.

    Returns:
        float64 (9,) in [0, 1].

    Raises:
        StateError: empty or malformed sequence.
    """
    items = sequence if isinstance(sequence, np.ndarray) else list(sequence)
    if len(items) == 0:
        raise StateError("sequence: empty; record at least one state before aggregating")
    states, _ = as_queries(items)
    return np.clip(states.mean(axis=0), 0.0, 1.0)  # clip guards rounding only


@dataclass(frozen=True)
class Evaluation:
    """What closing one sequence did.

    Attributes:
        reward: the realised reward r̂.
        length: states in the closed sequence (0: nothing was recorded, nothing stored).
        update: the memory update, None when the sequence was empty.
    """

    reward: float
    length: int
    update: Update | None


class Learner:
    """Records a sequence of states and, on evaluation, stores it in a memory.

    Args:
        memory: the knowledge base to learn into.
        goal_weights: W over `EVALUATION_COMPONENTS`.
        max_sequence: most states kept of one sequence (the oldest are dropped), >= 1.

    Raises:
        ConfigError: bad weights or `max_sequence`.
    """

    def __init__(self, memory: Memory, goal_weights=DEFAULT_GOAL_WEIGHTS, max_sequence: int = 256) -> None:
        self.memory = memory
        self.goal_weights = check_goal_weights(goal_weights)
        if isinstance(max_sequence, bool) or not isinstance(max_sequence, int) or max_sequence < 1:
            raise ConfigError(f"max_sequence={max_sequence!r}: must be an integer >= 1")
        self._sequence: deque[np.ndarray] = deque(maxlen=max_sequence)

    @property
    def sequence(self) -> np.ndarray:
        """States recorded since the last evaluation, float64 (k, 9)."""
        return np.array(self._sequence).reshape(len(self._sequence), -1) if self._sequence else np.empty((0, 9))

    def record(self, state) -> None:
        """Append one state (a `FuzzyState` or 9 degrees) to the open sequence."""
        query, single = as_queries(state)
        if not single:
            raise StateError(f"state: needs one state of 9 values, got shape {query.shape}")
        self._sequence.append(query[0].copy())

    def evaluate(self, outcome) -> Evaluation:
        """Close the open sequence with an outcome Â (4 degrees, or an EVALUATION `Message`).

        An evaluation with no recorded state still yields r̂ but stores nothing: there is
        no behaviour to attach it to.

        Raises:
            StateError: malformed outcome.
        """
        vector = decode_outcome(outcome) if isinstance(outcome, Message) else outcome
        r_hat = realised_reward(vector, self.goal_weights)
        length = len(self._sequence)
        update = self.memory.add(aggregate(self._sequence), r_hat) if length else None
        self._sequence.clear()
        return Evaluation(r_hat, length, update)
