"""Similarity measures of fuzzy sets, vectorised over a whole memory matrix.

A measure here is a pairwise function `fn(a, b) -> s` with `a` float64 (B, n) queries,
`b` float64 (m, n) stored states and `s` float64 (B, m) in [0, 1]. Every measure of the
registry `SIMILARITIES` satisfies the axioms of DESIGN.md (checked by
`agent.check.check_similarity` and by property tests):

* symmetry: s(A, B) = s(B, A);
* A ⊆ B ⊆ C ⊆ D ⇒ s(A, D) ≤ s(B, C);
* s(1_X, 1_Xᶜ) = 0 and s(1_X, 1_X) = 1 for every crisp set X.

No measure makes a (B, m, n) temporary: sums of |a_k − b_k|^p for p = 1, 2, ∞ run in
scipy's `cdist` C loop, the others loop over the n components on (B, m) planes.
`similarity` and `agent.reward.reward` also split the queries into chunks whose working
planes stay within a byte budget. Each pair's terms are summed in one fixed order, so
the axioms hold exactly in floating point, not just up to rounding.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from functools import partial

import numpy as np

from agent.state import as_matrix, as_queries
from ledcomm.errors import ConfigError, StateError
from ledcomm.values import is_real

Measure = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""A pairwise similarity: (B, n) queries × (m, n) states → (B, m) in [0, 1]."""

CHUNK_BYTES = 1 << 20
"""Default working-memory budget of one chunk of queries (all its (chunk, m) float64
planes together): 1 MiB, small enough to stay in cache, which is faster than big chunks."""

_PLANES = 3
"""Working (B, m) planes a measure holds at once (accumulators plus scratch planes)."""

_MAX_PRODUCT_POWER = 8
"""Integer orders up to this use repeated products instead of pow."""

_MINKOWSKI_CDIST = {1.0: "cityblock", 2.0: "sqeuclidean", math.inf: "chebyshev"}
"""Orders with a fast scipy metric: Σ|d|, Σ|d|², max |d| (the root is taken after)."""


def _columns(b: np.ndarray) -> np.ndarray:
    # Column-major storage makes b[:, k] contiguous, which the component loops read.
    return np.asfortranarray(b)


def _cdist(a: np.ndarray, b: np.ndarray, metric: str) -> np.ndarray:
    # scipy's C loop sums each pair's terms in one fixed order, so the axioms hold
    # exactly; imported here because scipy.spatial is slow to import
    from scipy.spatial.distance import cdist

    return cdist(a, b, metric)


def source(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The source model's measure `1 − Σ_k |a_k − b_k|² / n`.

    Args:
        a: float64 (B, n) in [0, 1].
        b: float64 (m, n) in [0, 1].

    Returns:
        float64 (B, m) in [0, 1].
    """
    acc = _cdist(a, b, "sqeuclidean")
    acc /= a.shape[1]
    return np.subtract(1.0, acc, out=acc)


def jaccard(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Fuzzy Jaccard index `Σ_k min(a_k, b_k) / Σ_k max(a_k, b_k)`.

    Two all-zero vectors (0 / 0) are defined as identical: similarity 1. This keeps
    s(1_∅, 1_∅) = 1 as the axioms require; any other pair has Σ max > 0.

    Args:
        a: float64 (B, n) in [0, 1].
        b: float64 (m, n) in [0, 1].

    Returns:
        float64 (B, m) in [0, 1].
    """
    b = _columns(b)
    low = np.zeros((a.shape[0], b.shape[0]))
    high = np.zeros_like(low)
    scratch = np.empty_like(low)
    for k in range(a.shape[1]):
        np.minimum.outer(a[:, k], b[:, k], out=scratch)
        low += scratch
        np.maximum.outer(a[:, k], b[:, k], out=scratch)
        high += scratch
    out = np.ones_like(low)
    return np.divide(low, high, out=out, where=high > 0.0)


def minkowski(a: np.ndarray, b: np.ndarray, p: float = 2.0) -> np.ndarray:
    """Normalised Minkowski similarity `1 − (Σ_k |a_k − b_k|^p / n)^(1/p)`.

    Args:
        a: float64 (B, n) in [0, 1].
        b: float64 (m, n) in [0, 1].
        p: order, > 0; `inf` gives `1 − max_k |a_k − b_k|`.

    Returns:
        float64 (B, m) in [0, 1].
    """
    p = check_order(p)
    if p in _MINKOWSKI_CDIST:
        acc = _cdist(a, b, _MINKOWSKI_CDIST[p])
    else:
        b = _columns(b)
        acc = np.zeros((a.shape[0], b.shape[0]))
        diff, term = np.empty_like(acc), np.empty_like(acc)
        whole = p.is_integer() and p <= _MAX_PRODUCT_POWER
        for k in range(a.shape[1]):
            np.subtract.outer(a[:, k], b[:, k], out=diff)
            np.abs(diff, out=diff)
            if whole:  # repeated products: 3x faster than pow, and just as monotone
                np.copyto(term, diff)
                for _ in range(int(p) - 1):
                    term *= diff
            else:
                np.power(diff, p, out=term)
            acc += term
    if not np.isinf(p):
        acc /= a.shape[1]
        if p != 1.0:
            np.power(acc, 1.0 / p, out=acc)
    return np.subtract(1.0, acc, out=acc)


SIMILARITIES: dict[str, Callable[..., np.ndarray]] = {
    "source": source,
    "jaccard": jaccard,
    "minkowski": minkowski,
}
"""Registry of the named measures. `minkowski` also takes its order `p`."""


def check_order(p: float) -> float:
    """Validate a Minkowski order.

    Raises:
        ConfigError: p is not a number, NaN or not > 0 ("inf" / inf allowed).
    """
    try:
        order = float(p)
    except (TypeError, ValueError):
        order = math.nan
    if isinstance(p, bool) or not order > 0.0:
        raise ConfigError(f"minkowski p={p!r}: must be > 0 (inf allowed)")
    return order


def order_json(p: float) -> float | str:
    """A Minkowski order as strict JSON holds it: "inf" for an infinite one (`check_order` reads it back)."""
    return "inf" if math.isinf(p) else p


class CheckedMeasure:
    """A custom pairwise measure whose every result is checked against the `Measure` contract.

    The shipped measures are trusted (their axioms are tested), so only custom callables
    pay for the check: one pass over each (B, m) block.

    Args:
        fn: the custom measure.
    """

    def __init__(self, fn: Measure):
        self.fn = fn
        self.name = getattr(fn, "__name__", type(fn).__name__)

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """`fn(a, b)`, checked.

        Raises:
            StateError: a result not of shape (B, m), or a value that is not finite in [0, 1];
                the message names the measure.
        """
        s = np.asarray(self.fn(a, b), dtype=np.float64)
        if s.shape != (a.shape[0], b.shape[0]):
            raise StateError(f"measure {self.name}: must return shape (B, m) = {(a.shape[0], b.shape[0])}, "
                             f"got {s.shape}")
        ok = (s >= 0.0) & (s <= 1.0)  # NaN fails both
        if not ok.all():
            raise StateError(f"measure {self.name}: similarity {s[~ok][0]} is not a finite value in [0, 1]")
        return s


def _shipped(fn: Callable) -> bool:
    """True for the measures of `SIMILARITIES`, also as the `partial` that `get_measure` makes of minkowski."""
    return any(fn is f for f in SIMILARITIES.values()) or (isinstance(fn, partial) and fn.func is minkowski)


def get_measure(measure: str | Measure = "source", p: float = 2.0) -> Measure:
    """Resolve a measure name (or a custom pairwise callable) to a pairwise function.

    Args:
        measure: a key of `SIMILARITIES`, or a callable following the `Measure`
            contract (check it once with `agent.check.check_similarity`); a custom one is
            wrapped in `CheckedMeasure`, so a value outside [0, 1] raises `StateError`.
        p: Minkowski order, used only by "minkowski".

    Raises:
        ConfigError: unknown name (the message lists the allowed ones) or bad `p`.
    """
    if callable(measure):
        return measure if _shipped(measure) or isinstance(measure, CheckedMeasure) else CheckedMeasure(measure)
    if not isinstance(measure, str) or measure not in SIMILARITIES:
        raise ConfigError(f"measure {measure!r}: unknown; allowed: {', '.join(SIMILARITIES)}")
    if measure == "minkowski":
        return partial(minkowski, p=check_order(p))
    return SIMILARITIES[measure]


def chunk_rows(m: int, max_bytes: int) -> int:
    """Queries per chunk so that the working (chunk, m) planes fit `max_bytes` (at least 1).

    The component count does not enter: the measures loop over components.
    """
    if not (is_real(max_bytes) and max_bytes > 0):
        raise ConfigError(f"max_bytes={max_bytes!r}: must be a finite number of bytes > 0")
    return max(1, int(max_bytes) // (_PLANES * 8 * max(m, 1)))


def pairwise_chunks(
    a: np.ndarray, b: np.ndarray, fn: Measure, max_bytes: int = CHUNK_BYTES
) -> Iterator[tuple[slice, np.ndarray]]:
    """Yield (row slice of `a`, its (chunk, m) similarity block), chunk by chunk.

    Args:
        a: validated float64 (B, n).
        b: validated float64 (m, n).
        fn: pairwise measure.
        max_bytes: budget of the working planes of one chunk.
    """
    step = chunk_rows(b.shape[0], max_bytes)
    for start in range(0, a.shape[0], step):
        rows = slice(start, min(start + step, a.shape[0]))
        yield rows, fn(a[rows], b)


def similarity(a, b, measure: str | Measure = "source", p: float = 2.0, max_bytes: int = CHUNK_BYTES) -> np.ndarray:
    """Similarity of one or many states to every row of a state matrix.

    Args:
        a: one state (n,) or a batch (B, n), degrees in [0, 1] (`FuzzyState`s are
            taken by their 9 broadcast degrees).
        b: states (m, n), degrees in [0, 1].
        measure: a name of `SIMILARITIES` or a custom pairwise callable.
        p: Minkowski order (only for "minkowski").
        max_bytes: working-memory budget per chunk of queries.

    Returns:
        float64 (m,) for one state, (B, m) for a batch.

    Raises:
        StateError: a malformed state or matrix (NaN, outside [0, 1], wrong shape).
        ConfigError: unknown measure or bad `p`.
    """
    fn = get_measure(measure, p)
    queries, single = as_queries(a)
    states = as_matrix(b, "states")
    out = np.empty((queries.shape[0], states.shape[0]))
    for rows, block in pairwise_chunks(queries, states, fn, max_bytes):
        out[rows] = block
    return out[0] if single else out
