"""The agent's initial knowledge (Table 2 of the source model) and knowledge validation.

A knowledge base is a pair: states, float64 (m, 9), one broadcast state per row in
`STATE_PARAMS` order (a, n, t, c, d, p, l, f, h); and rewards, float64 (m,).
"""

from __future__ import annotations

import numpy as np

from agent.state import as_matrix
from ledcomm.errors import StateError


def _frozen(values) -> np.ndarray:
    arr = np.array(values, dtype=np.float64)
    arr.flags.writeable = False
    return arr


INITIAL_KNOWLEDGE: np.ndarray = _frozen(
    [
        # a    n    t    c    d    p    l    f    h
        [0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5, 0.5, 0.5],  # x1
        [1.0, 0.5, 0.5, 1.0, 1.0, 0.5, 0.5, 0.5, 0.5],  # x2
        [0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5, 0.5, 0.5],  # x3
        [0.5, 0.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.0],  # x4
        [0.0, 1.0, 0.5, 1.0, 0.0, 0.5, 0.5, 0.5, 0.5],  # x5
        [0.1, 1.0, 0.5, 0.5, 0.1, 0.5, 0.5, 0.5, 1.0],  # x6
    ]
)
"""Table 2 states x1..x6, float64 (6, 9), read-only. (x1 and x3 are equal in the table.)"""

INITIAL_REWARDS: np.ndarray = _frozen([1.0, 1.0, 1.0, 1.0, 0.0, 0.0])
"""Table 2 rewards r_1..r_6, float64 (6,), read-only."""


def check_knowledge(states, rewards) -> tuple[np.ndarray, np.ndarray]:
    """Validate a knowledge base.

    Args:
        states: array-like (m, 9), degrees in [0, 1], m ≥ 1.
        rewards: array-like (m,), finite reals.

    Returns:
        (states float64 (m, 9), rewards float64 (m,)).

    Raises:
        StateError: empty knowledge, a malformed state matrix, a reward vector of
            another length, or a NaN / infinite reward.
    """
    states = as_matrix(states, "knowledge")
    try:
        rewards = np.asarray(rewards, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise StateError(f"rewards: not an array of numbers ({exc})") from None
    if rewards.shape != (states.shape[0],):
        raise StateError(f"rewards: needs shape ({states.shape[0]},) to match the knowledge, got {rewards.shape}")
    if not np.isfinite(rewards).all():
        index = int(np.argmin(np.isfinite(rewards)))
        raise StateError(f"rewards[{index}]={rewards[index]}: must be a finite number")
    return states, rewards
