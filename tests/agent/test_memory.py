import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agent.knowledge import INITIAL_KNOWLEDGE, INITIAL_REWARDS
from agent.memory import Memory, Update
from agent.reward import reward
from agent.similarity import similarity
from ledcomm.errors import ConfigError, StateError


class TestMemoryInit:
    def test_starts_from_table_2(self):
        memory = Memory()
        np.testing.assert_array_equal(memory.states, INITIAL_KNOWLEDGE)
        np.testing.assert_array_equal(memory.rewards, INITIAL_REWARDS)
        np.testing.assert_array_equal(memory.counts, np.ones(6))
        assert len(memory) == 6

    def test_views_are_read_only(self):
        memory = Memory()
        with pytest.raises(ValueError):
            memory.states[0, 0] = 1.0

    def test_reward_matches_pure_function(self):
        memory = Memory()
        assert memory.reward(INITIAL_KNOWLEDGE[0]) == reward(INITIAL_KNOWLEDGE[0], INITIAL_KNOWLEDGE, INITIAL_REWARDS)

    @pytest.mark.parametrize(
        ("kwargs", "error", "message"),
        [
            ({"capacity": 0}, ConfigError, r"memory capacity=0: must be an integer in 1\.\.1000000"),
            ({"capacity": 2.5}, ConfigError, "memory capacity=2.5"),
            ({"capacity": 5}, ConfigError, "memory capacity=5: smaller than the 6 initial knowledge states"),
            ({"threshold": 1.5}, ConfigError, r"memory threshold=1.5: must be a similarity in \[0, 1\]"),
            ({"learning_rate": 0.0}, ConfigError, r"learning_rate=0.0: must be None \(running mean\) or in \(0, 1\]"),
            ({"full_policy": "drop"}, ConfigError, "memory full_policy='drop': unknown; allowed: merge, kmeans"),
            ({"full_policy": "kmeans", "compact_to": 10, "capacity": 10}, ConfigError, r"compact_to=10.*1\.\.9"),
            ({"measure": "dice"}, ConfigError, "measure 'dice'"),
            ({"knowledge": np.empty((0, 9)), "rewards": np.empty(0)}, StateError, "knowledge: empty"),
        ],
    )
    def test_bad_settings(self, kwargs, error, message):
        with pytest.raises(error, match=message):
            Memory(**kwargs)

    def test_kmeans_needs_room(self):
        with pytest.raises(ConfigError, match="kmeans' needs capacity >= 2"):
            Memory(capacity=1, full_policy="kmeans", knowledge=np.zeros((1, 9)), rewards=[0.0])


class TestMemoryAdd:
    def test_similar_state_moves_its_representative(self):
        memory = Memory(threshold=0.9)
        target = INITIAL_KNOWLEDGE[4].copy()
        update = memory.add(target, 1.0)
        assert update == Update(index=4, created=False, similarity=1.0)
        # running mean of the table's reward 0 and the new 1
        assert memory.rewards[4] == pytest.approx(0.5)
        assert memory.counts[4] == 2
        assert len(memory) == 6

    def test_running_mean_of_states(self):
        base = np.full((1, 9), 0.5)
        memory = Memory(threshold=0.5, knowledge=base, rewards=[0.0])
        for value, r in [(0.8, 3.0), (0.2, 6.0)]:
            memory.add(np.full(9, value), r)
        np.testing.assert_allclose(memory.states[0], np.full(9, 0.5))  # mean of 0.5, 0.8, 0.2
        assert memory.rewards[0] == pytest.approx(3.0)  # mean of 0, 3, 6

    def test_learning_rate_is_exponential(self):
        memory = Memory(threshold=0.0, learning_rate=0.25, knowledge=np.zeros((1, 9)), rewards=[0.0])
        memory.add(np.ones(9), 1.0)
        memory.add(np.ones(9), 1.0)
        assert memory.rewards[0] == pytest.approx(1 - 0.75**2)
        np.testing.assert_allclose(memory.states[0], 1 - 0.75**2)

    def test_dissimilar_state_is_new(self):
        memory = Memory(threshold=0.99)
        update = memory.add(np.zeros(9), 0.3)
        assert update.created and update.index == 6 and len(memory) == 7
        assert memory.rewards[6] == 0.3
        assert update.similarity == pytest.approx(similarity(np.zeros(9), INITIAL_KNOWLEDGE).max())

    def test_full_merge_policy(self):
        memory = Memory(capacity=6, threshold=1.0)
        update = memory.add(np.zeros(9), 5.0)
        assert not update.created and len(memory) == 6
        nearest = int(np.argmax(similarity(np.zeros(9), INITIAL_KNOWLEDGE)))
        assert update.index == nearest == 3  # x4, reward 1
        assert memory.rewards[nearest] == pytest.approx(3.0)  # running mean of 1 and 5

    def test_full_kmeans_policy_compacts_then_stores(self):
        memory = Memory(capacity=8, threshold=1.0, full_policy="kmeans", compact_to=4)
        memory.add(np.zeros(9), 0.1)
        memory.add(np.ones(9), 0.9)
        assert len(memory) == 8
        update = memory.add(np.full(9, 0.25), 0.4)
        assert update.created and update.compacted
        assert len(memory) <= 5
        assert memory.counts.sum() == 9  # every observation is still counted
        np.testing.assert_array_equal(memory.states[-1], np.full(9, 0.25))

    @settings(max_examples=25, deadline=None)
    @given(
        capacity=st.integers(6, 12),
        policy=st.sampled_from(["merge", "kmeans"]),
        threshold=st.floats(0.5, 1.0),
        seed=st.integers(0, 2**16),
    )
    def test_never_exceeds_capacity(self, capacity, policy, threshold, seed):
        rng = np.random.default_rng(seed)
        memory = Memory(capacity=capacity, threshold=threshold, full_policy=policy)
        total = 6
        for _ in range(40):
            memory.add(rng.random(9), float(rng.normal()))
            total += 1
            assert len(memory) <= capacity
            assert ((memory.states >= 0) & (memory.states <= 1)).all()
        assert memory.counts.sum() == pytest.approx(total)

    def test_bad_observation(self):
        memory = Memory()
        with pytest.raises(StateError, match="reward=nan: must be a finite number"):
            memory.add(np.zeros(9), float("nan"))
        with pytest.raises(StateError, match=r"state f=2.0: must be in \[0, 1\]"):
            memory.add(np.r_[np.zeros(7), 2.0, 0.0], 1.0)
        with pytest.raises(StateError, match="needs one state"):
            memory.add(np.zeros((2, 9)), 1.0)


class TestCompact:
    def test_two_clear_clusters(self, rng):
        low = rng.random((10, 9)) * 0.1
        high = 0.9 + rng.random((10, 9)) * 0.1
        memory = Memory(capacity=20, knowledge=np.vstack([low, high]), rewards=np.r_[np.zeros(10), np.ones(10)])
        memory.compact(2)
        assert len(memory) == 2
        order = np.argsort(memory.rewards)
        np.testing.assert_allclose(memory.rewards[order], [0.0, 1.0])
        np.testing.assert_allclose(memory.states[order], [low.mean(0), high.mean(0)])
        np.testing.assert_array_equal(memory.counts, [10, 10])

    def test_deterministic(self, rng):
        knowledge, rewards = rng.random((30, 9)), rng.random(30)
        a, b = (Memory(capacity=30, knowledge=knowledge, rewards=rewards) for _ in range(2))
        a.compact(7)
        b.compact(7)
        np.testing.assert_array_equal(a.states, b.states)

    def test_bad_k(self):
        with pytest.raises(ConfigError, match=r"compact k=0: must be an integer in 1\.\.6"):
            Memory().compact(0)


class TestMemoryJson:
    def test_round_trip(self, rng):
        memory = Memory(capacity=10, threshold=0.9, learning_rate=0.5)
        for _ in range(8):
            memory.add(rng.random(9), float(rng.random()))
        back = Memory.from_json(json.loads(json.dumps(memory.to_json())))
        np.testing.assert_array_equal(back.states, memory.states)
        np.testing.assert_array_equal(back.counts, memory.counts)
        assert back.learning_rate == 0.5

    def test_custom_measure_cannot_be_saved(self):
        memory = Memory(measure=lambda a, b: similarity(a, b))
        with pytest.raises(ConfigError, match="custom measure callable cannot be written"):
            memory.to_json()

    def test_bad_counts(self):
        data = Memory().to_json()
        data["counts"] = [1, 1, 0, 1, 1, 1]
        with pytest.raises(StateError, match="memory counts: need 6 finite values >= 1"):
            Memory.from_json(data)


def test_an_infinite_minkowski_order_is_strict_json():
    """`p=inf` was written as `Infinity`, which strict JSON (and other languages' readers) refuse."""
    import math

    memory = Memory(measure="minkowski", p=math.inf)
    text = json.dumps(memory.to_json(), allow_nan=False)
    assert Memory.from_json(json.loads(text)).p == math.inf
