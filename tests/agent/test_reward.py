import tracemalloc

import numpy as np
import pytest

from agent.knowledge import INITIAL_KNOWLEDGE, INITIAL_REWARDS
from agent.reward import reward
from agent.state import FuzzyState
from ledcomm.errors import ConfigError, StateError


def loop_reward(state, knowledge, rewards):
    total = 0.0
    for row, r in zip(knowledge, rewards, strict=True):
        total += (1 - sum((x - y) ** 2 for x, y in zip(row, state, strict=True)) / len(state)) * r
    return total / len(knowledge)


class TestReward:
    def test_table_2_hand_value(self):
        # x1 against Table 2: similarities 1, 1-0.5/9, 1, 1-0.75/9 (rewarded), two unrewarded
        expected = (1 + (1 - 0.5 / 9) + 1 + (1 - 0.75 / 9)) / 6
        assert reward(INITIAL_KNOWLEDGE[0], INITIAL_KNOWLEDGE, INITIAL_REWARDS) == pytest.approx(expected)

    def test_single_is_float_batch_is_array(self):
        one = reward(INITIAL_KNOWLEDGE[0], INITIAL_KNOWLEDGE, INITIAL_REWARDS)
        many = reward(INITIAL_KNOWLEDGE, INITIAL_KNOWLEDGE, INITIAL_REWARDS)
        assert isinstance(one, float)
        assert many.shape == (6,) and many[0] == one

    def test_fuzzy_state_input(self):
        state = FuzzyState.from_broadcast(INITIAL_KNOWLEDGE[3], e=1.0)
        assert reward(state, INITIAL_KNOWLEDGE, INITIAL_REWARDS) == reward(
            INITIAL_KNOWLEDGE[3], INITIAL_KNOWLEDGE, INITIAL_REWARDS
        )

    def test_rewarded_states_score_higher(self):
        values = reward(INITIAL_KNOWLEDGE, INITIAL_KNOWLEDGE, INITIAL_REWARDS)
        assert values[:4].min() > values[4:].max()

    def test_matches_loop(self, rng):
        queries, knowledge, rewards = rng.random((20, 9)), rng.random((30, 9)), rng.normal(size=30)
        expected = [loop_reward(q, knowledge, rewards) for q in queries]
        np.testing.assert_allclose(reward(queries, knowledge, rewards), expected, rtol=1e-12)

    @pytest.mark.parametrize("measure", ["source", "jaccard", "minkowski"])
    def test_chunked_equals_unchunked(self, measure, rng):
        queries, knowledge, rewards = rng.random((101, 9)), rng.random((64, 9)), rng.random(64)
        whole = reward(queries, knowledge, rewards, measure, max_bytes=1 << 30)
        chunked = reward(queries, knowledge, rewards, measure, max_bytes=4096)
        np.testing.assert_allclose(whole, chunked, rtol=0, atol=1e-15)

    def test_memory_bounded_by_chunks(self, rng):
        queries, knowledge, rewards = rng.random((400, 9)), rng.random((5000, 9)), rng.random(5000)
        budget = 1 << 20
        tracemalloc.start()
        reward(queries, knowledge, rewards, max_bytes=budget)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        # the full (400, 5000, 9) temporary would be 144 MB; planes + a column copy of knowledge stay ~1.5 MB
        assert peak < budget + 2 * knowledge.nbytes

    def test_errors(self):
        with pytest.raises(StateError, match="knowledge: empty"):
            reward(np.zeros(9), np.empty((0, 9)), np.empty(0))
        with pytest.raises(StateError, match=r"state a=nan: must be in \[0, 1\]"):
            reward(np.r_[np.nan, np.zeros(8)], INITIAL_KNOWLEDGE, INITIAL_REWARDS)
        with pytest.raises(StateError, match=r"state: last axis must have 9 values"):
            reward(np.zeros(10), INITIAL_KNOWLEDGE, INITIAL_REWARDS)
        with pytest.raises(ConfigError, match="measure 'l2'"):
            reward(np.zeros(9), INITIAL_KNOWLEDGE, INITIAL_REWARDS, "l2")

    @pytest.mark.parametrize("value", [np.nan, 2.0])
    def test_custom_measure_out_of_range(self, value):
        """A measure breaking its contract gave a NaN reward or one above 1 (1.33) silently."""
        def flat(a, b):
            return np.full((a.shape[0], b.shape[0]), value)

        with pytest.raises(StateError, match=rf"measure flat: similarity {value} is not a finite value in \[0, 1\]"):
            reward(np.zeros(9), INITIAL_KNOWLEDGE, INITIAL_REWARDS, flat)
