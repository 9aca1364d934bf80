import numpy as np
import pytest

from agent.knowledge import INITIAL_KNOWLEDGE
from agent.learning import (
    DEFAULT_GOAL_WEIGHTS,
    Learner,
    aggregate,
    check_goal_weights,
    decode_outcome,
    encode_outcome,
    realised_reward,
)
from agent.memory import Memory
from agent.state import FuzzyState
from ledcomm.errors import ConfigError, StateError
from ledcomm.message import EVALUATION_COMPONENTS, Message, SignalType


class TestRealisedReward:
    def test_dot_product(self):
        assert realised_reward([1, 0.5, 0.25, 0], (0.5, 0.3, -0.2, 0.2)) == pytest.approx(0.5 + 0.15 - 0.05)

    def test_default_range(self):
        assert realised_reward([1, 1, 0, 1]) == pytest.approx(1.0)
        assert realised_reward([0, 0, 1, 0]) == pytest.approx(-0.2)
        assert DEFAULT_GOAL_WEIGHTS[EVALUATION_COMPONENTS.index("energy_spent")] < 0

    @pytest.mark.parametrize(
        ("weights", "message"),
        [
            ((1, 1, 1), r"goal_weights: need 4 values \(rat_neutralised, grain_saved, energy_spent, help_given\)"),
            ((1, 1, 0.5, 1), r"goal_weights energy_spent=0.5: must be finite, <= 0 \(a cost\)"),
            ((-1, 1, -0.5, 1), "goal_weights rat_neutralised=-1.0: must be finite, >= 0"),
            ((1e308, 1, -0.5, 1), "rat_neutralised=1e\\+308: must be finite, >= 0 and at most 1e\\+06 in size"),
            ((np.inf, 1, -0.5, 1), "rat_neutralised=inf"),
            (("a", 1, 0, 1), "goal_weights: not numbers"),
        ],
    )
    def test_bad_weights(self, weights, message):
        with pytest.raises(ConfigError, match=message):
            check_goal_weights(weights)

    def test_bad_outcome(self):
        with pytest.raises(StateError, match=r"outcome grain_saved=1.5: must be in \[0, 1\]"):
            realised_reward([0, 1.5, 0, 0])
        with pytest.raises(StateError, match="outcome: last axis must have 4 values"):
            realised_reward([0, 1])


class TestOutcomeCode:
    def test_round_trip_all_codes(self):
        for arg in range(625):
            assert encode_outcome(decode_outcome(arg)) == arg

    def test_first_component_most_significant(self):
        assert encode_outcome([0.25, 0, 0, 0]) == 125
        assert encode_outcome([0, 0, 0, 1]) == 4
        np.testing.assert_array_equal(decode_outcome(Message(SignalType.EVALUATION, arg=624)), np.ones(4))

    def test_off_level(self):
        with pytest.raises(StateError, match="outcome energy_spent=0.3: an evaluation carries only multiples of 0.25"):
            encode_outcome([0, 0, 0.3, 0])

    def test_wrong_message(self):
        with pytest.raises(StateError, match="signal inactive: not an evaluation"):
            decode_outcome(Message(SignalType.INACTIVE, arg=0))
        with pytest.raises(StateError, match=r"evaluation argument 625: must be an integer in 0\.\.624"):
            decode_outcome(625)


class TestAggregate:
    def test_mean(self):
        np.testing.assert_allclose(aggregate([np.zeros(9), np.ones(9), np.full(9, 0.5)]), np.full(9, 0.5))
        states = [FuzzyState.zeros(), FuzzyState.zeros().replace(a=1.0)]
        assert aggregate(states)[0] == 0.5

    def test_empty(self):
        with pytest.raises(StateError, match="sequence: empty"):
            aggregate([])


class TestLearner:
    def test_new_sequence_is_stored(self):
        memory = Memory(threshold=0.99)
        learner = Learner(memory)
        learner.record(np.zeros(9))
        learner.record(np.full(9, 0.2))
        result = learner.evaluate([1, 1, 0, 1])
        assert result.reward == pytest.approx(1.0) and result.length == 2
        assert result.update.created and len(memory) == 7
        np.testing.assert_allclose(memory.states[6], np.full(9, 0.1))
        assert learner.sequence.shape == (0, 9)  # closed

    def test_similar_sequence_is_strengthened(self):
        memory = Memory(threshold=0.95)
        learner = Learner(memory)
        learner.record(INITIAL_KNOWLEDGE[5])  # x6, reward 0
        result = learner.evaluate([1, 1, 0, 1])
        assert not result.update.created and result.update.index == 5
        assert memory.rewards[5] == pytest.approx(0.5) and memory.counts[5] == 2

    def test_learning_changes_the_reward(self):
        # an agent rewarded over and over for one state learns to value it
        memory = Memory(threshold=0.99)
        learner = Learner(memory)
        state = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0])
        before = memory.reward(state)
        for _ in range(20):
            learner.record(state)
            learner.evaluate([1, 1, 0, 1])
        assert memory.reward(state) > before + 0.05

    def test_evaluation_message(self):
        learner = Learner(Memory())
        learner.record(np.zeros(9))
        result = learner.evaluate(Message(SignalType.EVALUATION, arg=encode_outcome([1, 0, 0, 0])))
        assert result.reward == pytest.approx(0.5)

    def test_empty_sequence_stores_nothing(self):
        memory = Memory()
        result = Learner(memory).evaluate([1, 1, 0, 1])
        assert result.length == 0 and result.update is None and len(memory) == 6

    def test_sequence_is_bounded(self):
        learner = Learner(Memory(), max_sequence=3)
        for value in (0.1, 0.2, 0.3, 0.4):
            learner.record(np.full(9, value))
        np.testing.assert_allclose(learner.sequence[:, 0], [0.2, 0.3, 0.4])

    def test_bad_settings(self):
        with pytest.raises(ConfigError, match="max_sequence=0: must be an integer >= 1"):
            Learner(Memory(), max_sequence=0)
        with pytest.raises(StateError, match="needs one state"):
            Learner(Memory()).record(np.zeros((2, 9)))
