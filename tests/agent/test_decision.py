import json

import numpy as np
import pytest

from agent.decision import Decision, decide, signal_states
from agent.knowledge import INITIAL_KNOWLEDGE, INITIAL_REWARDS
from agent.reward import reward
from agent.state import FuzzyState
from ledcomm.errors import ConfigError, StateError
from ledcomm.message import Message, SignalType

K, R = INITIAL_KNOWLEDGE, INITIAL_REWARDS
# Table 2 rewards, hand-checked in test_reward: x2 (0.625) > x5 (0.560)
HIGH = FuzzyState.from_broadcast(K[1])
LOW = FuzzyState.from_broadcast(K[4])


def run(own, signals, **kwargs) -> Decision:
    return decide(own, signals, K, R, **kwargs)


class TestDecide:
    def test_no_signals_is_egoistic(self):
        decision = run(LOW, [])
        assert decision.mode == "egoistic"
        assert decision.chosen is None and decision.candidate is None
        assert decision.r_own == pytest.approx(reward(K[4], K, R))

    def test_higher_neighbour_reward_is_empathetic(self):
        decision = run(LOW, [HIGH])
        assert decision.mode == "empathetic" and decision.empathetic
        assert decision.chosen == 0 and decision.r_target == pytest.approx(0.625)

    def test_signals_from_a_generator(self):
        assert run(LOW, (s for s in [HIGH])) == run(LOW, [HIGH])

    def test_one_signal_is_not_a_list(self):
        with pytest.raises(TypeError, match="got one FuzzyState; wrap it in a list"):
            run(LOW, HIGH)

    @pytest.mark.parametrize("value", [np.nan, 2.0])
    def test_broken_measure_is_refused_not_egoistic(self, value):
        def flat(a, b):
            return np.full((a.shape[0], b.shape[0]), value)

        with pytest.raises(StateError, match=f"measure flat: similarity {value} is not a finite value in"):
            run(LOW, [HIGH], measure=flat)

    def test_own_reward_at_least_as_high_is_egoistic(self):
        assert run(HIGH, [LOW]).mode == "egoistic"
        tie = run(HIGH, [HIGH])
        assert tie.mode == "egoistic" and tie.candidate == 0 and tie.chosen is None

    def test_first_rule_weighs_only_the_first_state_signal(self):
        decision = run(FuzzyState.from_broadcast(K[3]), [LOW, HIGH])
        assert decision.candidate == 0 and decision.mode == "egoistic"
        assert decision.r_signals[1] == pytest.approx(0.625)

    def test_best_rule_takes_the_highest(self):
        mid = FuzzyState.from_broadcast(K[3])
        decision = run(mid, [LOW, HIGH, LOW], rule="best")
        assert decision.candidate == 1 and decision.chosen == 1 and decision.mode == "empathetic"

    def test_best_rule_ties_go_to_the_earliest(self):
        assert run(LOW, [HIGH, HIGH], rule="best").chosen == 0

    def test_argument_signals_are_skipped(self):
        zone = Message(SignalType.RAT_SPOTTED_YOUR_AREA, arg=3)
        decision = run(LOW, [zone, HIGH.to_message(SignalType.CALL_FOR_HELP)])
        assert decision.r_signals[0] is None
        assert decision.chosen == 1
        only_args = run(LOW, [zone, Message(SignalType.INACTIVE, arg=0)])
        assert only_args.mode == "egoistic" and only_args.r_signals == (None, None)

    def test_messages_and_states_agree(self):
        as_state = run(LOW, [HIGH])
        as_message = run(LOW, [HIGH.to_message("helping")])
        assert as_state.r_signals == as_message.r_signals

    def test_own_knowledge_decides(self):
        # the same signal, judged by an agent who learnt that such states fail
        knowledge = np.vstack([K, K[1]])
        rewards = np.r_[R, -10.0]
        assert decide(LOW, [HIGH], knowledge, rewards).mode == "egoistic"

    @pytest.mark.parametrize("measure", ["jaccard", "minkowski"])
    def test_other_measures(self, measure):
        decision = run(LOW, [HIGH], measure=measure)
        assert decision.r_own == pytest.approx(reward(K[4], K, R, measure))

    def test_unknown_rule(self):
        with pytest.raises(ConfigError, match="rule 'last': unknown; allowed: first, best"):
            run(LOW, [HIGH], rule="last")

    def test_bad_signal(self):
        with pytest.raises(StateError, match="signal 1: expected a FuzzyState or a Message, got ndarray"):
            run(LOW, [HIGH, np.zeros(9)])

    def test_own_state_must_be_single(self):
        with pytest.raises(StateError, match="own state: needs one state"):
            run(np.zeros((2, 9)), [])

    def test_empty_knowledge(self):
        with pytest.raises(StateError, match="knowledge: empty"):
            decide(LOW, [HIGH], np.empty((0, 9)), np.empty(0))


class TestDecision:
    def test_json_round_trip(self):
        decision = run(LOW, [Message(SignalType.INACTIVE, arg=1), HIGH])
        data = json.loads(json.dumps(decision.to_json()))
        assert data["r_signals"][0] is None and data["mode"] == "empathetic"
        assert Decision.from_json(data) == decision

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"mode": "selfish"}, "decision mode 'selfish'"),
            ({"mode": "empathetic"}, "an empathetic decision needs a chosen signal"),
            ({"candidate": 3}, "decision candidate=3: must index an evaluated signal"),
            ({"candidate": 0, "chosen": 1, "mode": "empathetic"}, "chosen=1: must index an evaluated signal"),
            ({"rule": "random"}, "rule 'random'"),
        ],
    )
    def test_inconsistent(self, kwargs, message):
        fields = {"mode": "egoistic", "r_own": 0.5, "r_signals": (0.1, None), **kwargs}
        with pytest.raises((StateError, ConfigError), match=message):
            Decision(**fields)


class TestSignalStates:
    def test_shapes(self):
        states, indices = signal_states([HIGH, Message(SignalType.INACTIVE, arg=0), LOW.to_message("patrolling")])
        assert states.shape == (2, 9) and indices == [0, 2]
        empty, none = signal_states([])
        assert empty.shape == (0, 9) and none == []
