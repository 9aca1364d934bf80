"""`Memory`: the agent's bounded knowledge base of clustered state–reward representatives.

Every stored row is a representative: a state (9,), its reward, and a count of how many
observations it stands for. Adding an observation (state, reward):

1. find the most similar representative (the memory's own similarity measure);
2. if its similarity is at least `threshold`, the representative moves toward the
   observation: state and reward both step by `1 / count` (a running mean, the default)
   or by a fixed `learning_rate` (an exponential average that tracks a changing world);
3. otherwise the observation becomes a new representative, if there is room;
4. when full: `full_policy="merge"` merges it into the nearest representative anyway,
   `full_policy="kmeans"` first compacts the memory by count-weighted k-means into
   `compact_to` representatives, then stores it.

So the memory never holds more than `capacity` rows. It starts from a knowledge base
(Table 2 by default), stored as given, one representative per row.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from agent.knowledge import INITIAL_KNOWLEDGE, INITIAL_REWARDS, check_knowledge
from agent.reward import reward as reward_of
from agent.similarity import Measure, check_order, get_measure, order_json
from agent.state import as_queries
from ledcomm.errors import ConfigError, StateError
from ledcomm.message import STATE_PARAMS
from ledcomm.values import is_integer

FULL_POLICIES: tuple[str, ...] = ("merge", "kmeans")
"""What `Memory.add` does with a new representative when the memory is full."""

KMEANS_MAX_ITER = 100


MAX_CAPACITY = 1_000_000
"""Most representatives a memory may hold (its arrays are allocated up front: 10**11 asked for terabytes)."""


def check_capacity(capacity) -> int:
    """Raises ConfigError unless `capacity` is an integer in 1..`MAX_CAPACITY`."""
    if not is_integer(capacity) or not 1 <= capacity <= MAX_CAPACITY:
        raise ConfigError(f"memory capacity={capacity!r}: must be an integer in 1..{MAX_CAPACITY}")
    return int(capacity)


def check_threshold(threshold) -> float:
    """Raises ConfigError unless `threshold` is a similarity in [0, 1]."""
    if isinstance(threshold, bool) or not isinstance(threshold, numbers.Real) or not 0.0 <= threshold <= 1.0:
        raise ConfigError(f"memory threshold={threshold!r}: must be a similarity in [0, 1]")
    return float(threshold)


def check_learning_rate(rate) -> float | None:
    """Raises ConfigError unless `rate` is None (running mean) or in (0, 1]."""
    if rate is None:
        return None
    if isinstance(rate, bool) or not isinstance(rate, numbers.Real) or not 0.0 < rate <= 1.0:
        raise ConfigError(f"learning_rate={rate!r}: must be None (running mean) or in (0, 1]")
    return float(rate)


def check_full_policy(policy: str, capacity: int, compact_to: int | None) -> int | None:
    """Validate the full-memory policy; returns the k-means target size (None for "merge").

    Raises:
        ConfigError: unknown policy, or a k-means target outside 1..capacity-1.
    """
    if not isinstance(policy, str) or policy not in FULL_POLICIES:
        raise ConfigError(f"memory full_policy={policy!r}: unknown; allowed: {', '.join(FULL_POLICIES)}")
    if policy == "merge":
        if compact_to is not None and not is_integer(compact_to):
            raise ConfigError(f"memory compact_to={compact_to!r}: must be an integer (or None)")
        return None
    if capacity < 2:
        raise ConfigError(f"memory full_policy='kmeans' needs capacity >= 2, got {capacity}")
    target = max(1, capacity * 3 // 4) if compact_to is None else compact_to
    if not is_integer(target) or not 1 <= target < capacity:
        raise ConfigError(f"memory compact_to={target!r}: must be an integer in 1..{capacity - 1}")
    return int(target)


@dataclass(frozen=True)
class Update:
    """What one `Memory.add` did.

    Attributes:
        index: row of the representative that now holds the observation.
        created: True for a new representative, False when an existing one moved.
        similarity: similarity of the observation to its nearest representative before
            the update (in [0, 1]).
        compacted: True when the memory was compacted by k-means first.
    """

    index: int
    created: bool
    similarity: float
    compacted: bool = False


class Memory:
    """Bounded, clustered knowledge base.

    Args:
        capacity: most representatives held, >= the rows of `knowledge`.
        threshold: similarity at or above which an observation updates its nearest
            representative instead of becoming a new one, in [0, 1].
        measure: similarity measure name or pairwise callable.
        p: Minkowski order (only for "minkowski").
        learning_rate: None for a running mean (step 1 / count), or a fixed step in (0, 1].
        full_policy: "merge" or "kmeans" (see the module docstring).
        compact_to: k-means target size, 1..capacity-1 (default 3/4 of capacity).
        knowledge: initial states (m, 9); Table 2 by default.
        rewards: their rewards (m,).

    Raises:
        ConfigError: a bad setting (zero capacity, threshold outside [0, 1], ...), or
            more initial states than `capacity`.
        StateError: malformed or empty initial knowledge.
    """

    def __init__(
        self,
        capacity: int = 256,
        threshold: float = 0.97,
        measure: str | Measure = "source",
        p: float = 2.0,
        learning_rate: float | None = None,
        full_policy: str = "merge",
        compact_to: int | None = None,
        knowledge=INITIAL_KNOWLEDGE,
        rewards=INITIAL_REWARDS,
    ) -> None:
        self.capacity = check_capacity(capacity)
        self.threshold = check_threshold(threshold)
        self.measure = measure
        self.p = check_order(p)
        self._fn = get_measure(measure, p)
        self.learning_rate = check_learning_rate(learning_rate)
        self.full_policy = full_policy
        self.compact_to = check_full_policy(full_policy, self.capacity, compact_to)
        states, values = check_knowledge(knowledge, rewards)
        if states.shape[0] > self.capacity:
            raise ConfigError(
                f"memory capacity={self.capacity}: smaller than the {states.shape[0]} initial knowledge states"
            )
        self._states = np.zeros((self.capacity, len(STATE_PARAMS)))
        self._rewards = np.zeros(self.capacity)
        self._counts = np.zeros(self.capacity)
        self._size = 0
        self._write(states, values, np.ones(states.shape[0]))

    def _write(self, states: np.ndarray, rewards: np.ndarray, counts: np.ndarray) -> None:
        size = states.shape[0]
        self._states[:size], self._rewards[:size], self._counts[:size] = states, rewards, counts
        self._size = size

    @staticmethod
    def _view(arr: np.ndarray) -> np.ndarray:
        view = arr.view()
        view.flags.writeable = False
        return view

    def __len__(self) -> int:
        return self._size

    @property
    def states(self) -> np.ndarray:
        """Representative states, float64 (len, 9), read-only view."""
        return self._view(self._states[: self._size])

    @property
    def rewards(self) -> np.ndarray:
        """Representative rewards, float64 (len,), read-only view."""
        return self._view(self._rewards[: self._size])

    @property
    def counts(self) -> np.ndarray:
        """Observations each representative stands for, float64 (len,), read-only view."""
        return self._view(self._counts[: self._size])

    @property
    def measure_fn(self) -> Measure:
        """The resolved pairwise similarity function this memory uses."""
        return self._fn

    def reward(self, state) -> float | np.ndarray:
        """r(A) of one state (→ float) or a batch (B, 9) (→ (B,)) from this memory."""
        return reward_of(state, self.states, self.rewards, self._fn)

    def nearest(self, state) -> tuple[int, float]:
        """Row and similarity of the representative most similar to one state (first on ties)."""
        query, single = as_queries(state)
        if not single:
            raise StateError(f"state: needs one state of 9 values, got shape {query.shape}")
        sims = self._fn(query, self.states)[0]
        index = int(np.argmax(sims))
        return index, float(sims[index])

    def add(self, state, reward: float) -> Update:
        """Store one observation (see the module docstring for the rule).

        Args:
            state: a `FuzzyState` or 9 broadcast degrees in [0, 1].
            reward: its realised reward, a finite number.

        Returns:
            What happened, as an `Update`.

        Raises:
            StateError: malformed state or non-finite reward.
        """
        if isinstance(reward, bool) or not isinstance(reward, numbers.Real) or not math.isfinite(reward):
            raise StateError(f"reward={reward!r}: must be a finite number")
        query, single = as_queries(state)
        if not single:
            raise StateError(f"state: needs one state of 9 values, got shape {query.shape}")
        x = query[0]
        index, sim = self.nearest(x)
        if sim >= self.threshold or (self._size == self.capacity and self.compact_to is None):
            self._merge(index, x, float(reward))
            return Update(index, False, sim)
        compacted = self._size == self.capacity
        if compacted:
            self.compact(self.compact_to)
        index = self._size
        self._write_row(index, x, float(reward))
        return Update(index, True, sim, compacted)

    def _write_row(self, index: int, state: np.ndarray, reward: float) -> None:
        self._states[index], self._rewards[index], self._counts[index] = state, reward, 1.0
        self._size = index + 1

    def _merge(self, index: int, state: np.ndarray, reward: float) -> None:
        self._counts[index] += 1.0
        step = self.learning_rate if self.learning_rate is not None else 1.0 / self._counts[index]
        row = self._states[index]
        row += step * (state - row)
        np.clip(row, 0.0, 1.0, out=row)  # guards rounding only: a convex step stays in [0, 1]
        self._rewards[index] += step * (reward - self._rewards[index])

    def compact(self, k: int) -> None:
        """Cluster the representatives into at most `k` by count-weighted k-means.

        Deterministic: centres start from the most-observed representative, then the
        least similar one to those chosen (farthest-point seeding); points join their most
        similar centre; a centre is the count-weighted mean of its points, and so are the
        merged rewards; counts add up. Empty clusters are dropped.

        Raises:
            ConfigError: k not in 1..len(self).
        """
        if not is_integer(k) or not 1 <= k <= self._size:
            raise ConfigError(f"compact k={k!r}: must be an integer in 1..{self._size}")
        points, weights, values = self.states.copy(), self.counts.copy(), self.rewards.copy()
        chosen = [int(np.argmax(weights))]
        closest = self._fn(points, points[chosen])[:, 0]
        while len(chosen) < k:
            pick = int(np.argmin(closest))
            chosen.append(pick)
            closest = np.maximum(closest, self._fn(points, points[[pick]])[:, 0])
        centres = points[chosen]
        assign = None
        for _ in range(KMEANS_MAX_ITER):
            new_assign = np.argmax(self._fn(points, centres), axis=1)
            if assign is not None and np.array_equal(new_assign, assign):
                break
            assign = new_assign
            centres, _, _ = _weighted_means(points, weights, values, assign, centres)
        centres, merged_rewards, merged_counts = _weighted_means(points, weights, values, assign, centres)
        keep = merged_counts > 0
        self._write(np.clip(centres[keep], 0.0, 1.0), merged_rewards[keep], merged_counts[keep])

    def to_json(self) -> dict:
        """JSON-ready dict: settings plus the representatives.

        Raises:
            ConfigError: the memory uses a custom (unnamed) measure.
        """
        if callable(self.measure):
            raise ConfigError("memory: a custom measure callable cannot be written to JSON; use a named measure")
        return {
            "capacity": self.capacity,
            "threshold": self.threshold,
            "measure": self.measure,
            "p": order_json(self.p),
            "learning_rate": self.learning_rate,
            "full_policy": self.full_policy,
            "compact_to": self.compact_to,
            "states": self.states.tolist(),
            "rewards": self.rewards.tolist(),
            "counts": self.counts.tolist(),
        }

    @classmethod
    def from_json(cls, data: Mapping) -> Memory:
        """Inverse of `to_json`.

        Raises:
            ConfigError / StateError: bad settings or representatives.
        """
        if not isinstance(data, Mapping):
            raise StateError(f"memory: expected a JSON object, got {type(data).__name__}")
        try:
            memory = cls(
                capacity=data["capacity"],
                threshold=data["threshold"],
                measure=data["measure"],
                p=data["p"],
                learning_rate=data["learning_rate"],
                full_policy=data["full_policy"],
                compact_to=data["compact_to"],
                knowledge=data["states"],
                rewards=data["rewards"],
            )
            counts = np.asarray(data["counts"], dtype=np.float64)
        except (ConfigError, StateError):  # the settings' and states' own checks name the field
            raise
        except KeyError as err:
            raise StateError(f"memory: missing field {err.args[0]!r}") from None
        except (TypeError, ValueError) as err:
            raise StateError(f"memory: malformed value ({err})") from None
        if counts.shape != (len(memory),) or not (np.isfinite(counts) & (counts >= 1.0)).all():
            raise StateError(f"memory counts: need {len(memory)} finite values >= 1, got {data['counts']!r}")
        memory._counts[: len(memory)] = counts
        return memory


def _weighted_means(
    points: np.ndarray, weights: np.ndarray, values: np.ndarray, assign: np.ndarray, centres: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Count-weighted mean state and reward per cluster (an empty cluster keeps its centre)."""
    k = centres.shape[0]
    totals = np.bincount(assign, weights=weights, minlength=k)
    sums = np.zeros_like(centres)
    np.add.at(sums, assign, weights[:, None] * points)
    reward_sums = np.bincount(assign, weights=weights * values, minlength=k)
    filled = totals > 0
    means = centres.copy()
    means[filled] = sums[filled] / totals[filled, None]
    rewards = np.zeros(k)
    rewards[filled] = reward_sums[filled] / totals[filled]
    return means, rewards, totals
