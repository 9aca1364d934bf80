"""The reward of a state from knowledge: `r(A) = Σ_j s(A_j, A) · r_j / m` (source model, eq. 4)."""

from __future__ import annotations

import numpy as np

from agent.knowledge import check_knowledge
from agent.similarity import CHUNK_BYTES, Measure, get_measure, pairwise_chunks
from agent.state import as_queries


def reward(
    state,
    knowledge,
    rewards,
    measure: str | Measure = "source",
    p: float = 2.0,
    max_bytes: int = CHUNK_BYTES,
) -> float | np.ndarray:
    """Expected reward of one or many states given a knowledge base.

    The batch is processed in chunks, so memory stays bounded by `max_bytes` plus the
    (B,) result whatever B and m are.

    Args:
        state: one state (9,) or a batch (B, 9) of broadcast degrees in [0, 1]
            (`FuzzyState`s are taken by their 9 broadcast degrees).
        knowledge: states (m, 9), m ≥ 1.
        rewards: their rewards (m,).
        measure: a name of `agent.similarity.SIMILARITIES` or a custom pairwise callable.
        p: Minkowski order (only for "minkowski").
        max_bytes: working-memory budget per chunk of queries.

    Returns:
        float for one state, float64 (B,) for a batch.

    Raises:
        StateError: malformed state or knowledge (NaN, outside [0, 1], wrong shape,
            empty knowledge, rewards of another length).
        ConfigError: unknown measure or bad `p`.
    """
    fn = get_measure(measure, p)
    queries, single = as_queries(state)
    states, values = check_knowledge(knowledge, rewards)
    out = np.empty(queries.shape[0])
    scale = 1.0 / states.shape[0]
    for rows, block in pairwise_chunks(queries, states, fn, max_bytes):
        np.multiply(block @ values, scale, out=out[rows])
    return float(out[0]) if single else out
