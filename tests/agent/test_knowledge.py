import numpy as np
import pytest

from agent.knowledge import INITIAL_KNOWLEDGE, INITIAL_REWARDS, check_knowledge
from ledcomm.errors import StateError
from ledcomm.message import STATE_PARAMS


class TestInitialKnowledge:
    def test_table_2_exactly(self):
        # Table 2 as printed: one row per parameter, one column per state x1..x6
        table = {
            "a": [0.5, 1.0, 0.5, 0.5, 0.0, 0.1],
            "n": [0.5, 0.5, 0.5, 0.0, 1.0, 1.0],
            "t": [0.5] * 6,
            "c": [1.0, 1.0, 1.0, 0.5, 1.0, 0.5],
            "d": [0.5, 1.0, 0.5, 0.5, 0.0, 0.1],
            "p": [0.5] * 6,
            "l": [0.5] * 6,
            "f": [0.5] * 6,
            "h": [0.5, 0.5, 0.5, 1.0, 0.5, 1.0],
        }
        expected = np.array([table[name] for name in STATE_PARAMS]).T
        assert INITIAL_KNOWLEDGE.shape == (6, 9)
        np.testing.assert_array_equal(INITIAL_KNOWLEDGE, expected)
        np.testing.assert_array_equal(INITIAL_REWARDS, [1, 1, 1, 1, 0, 0])

    def test_read_only(self):
        with pytest.raises(ValueError):
            INITIAL_KNOWLEDGE[0, 0] = 0.0
        with pytest.raises(ValueError):
            INITIAL_REWARDS[0] = 0.0


class TestCheckKnowledge:
    def test_passes_valid(self):
        states, rewards = check_knowledge(INITIAL_KNOWLEDGE, INITIAL_REWARDS)
        assert states.shape == (6, 9) and rewards.shape == (6,)

    def test_empty(self):
        with pytest.raises(StateError, match="knowledge: empty; needs at least 1 state"):
            check_knowledge(np.empty((0, 9)), np.empty(0))

    def test_length_mismatch(self):
        with pytest.raises(StateError, match=r"rewards: needs shape \(6,\) to match the knowledge, got \(5,\)"):
            check_knowledge(INITIAL_KNOWLEDGE, INITIAL_REWARDS[:5])

    def test_nan_reward(self):
        with pytest.raises(StateError, match=r"rewards\[2\]=nan: must be a finite number"):
            check_knowledge(INITIAL_KNOWLEDGE, [1, 1, np.nan, 1, 0, 0])

    def test_bad_state(self):
        bad = INITIAL_KNOWLEDGE.copy()
        bad[3, 8] = 1.5
        with pytest.raises(StateError, match=r"knowledge\[3\] h=1.5: must be in \[0, 1\]"):
            check_knowledge(bad, INITIAL_REWARDS)
