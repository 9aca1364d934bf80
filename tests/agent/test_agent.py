import json
import math

import numpy as np
import pytest

from agent.agent import AGENT_PRESETS, Agent, AgentConfig
from agent.fuzzify import FuzzifyParams, Readings
from agent.knowledge import INITIAL_KNOWLEDGE
from agent.state import FuzzyState
from ledcomm.errors import ConfigError, StateError
from ledcomm.message import Message, SignalType

HIGH = FuzzyState.from_broadcast(INITIAL_KNOWLEDGE[1])
LOW = FuzzyState.from_broadcast(INITIAL_KNOWLEDGE[4])


class TestAgentConfig:
    def test_defaults(self):
        config = AgentConfig()
        assert config.policy == "empathetic" and config.rule == "first" and config.measure == "source"

    def test_presets(self):
        assert set(AGENT_PRESETS) == {"empathetic", "egoistic"}
        assert AgentConfig.preset("egoistic").empathy is False
        with pytest.raises(ConfigError, match="agent preset 'altruistic': unknown; allowed: empathetic, egoistic"):
            AgentConfig.preset("altruistic")

    def test_dict_round_trip(self):
        config = AgentConfig(measure="minkowski", p=math.inf, rule="best", learning_rate=0.1)
        data = json.loads(json.dumps(config.to_dict()))
        assert data["p"] == "inf"
        assert AgentConfig.from_dict(data) == config

    def test_from_dict_with_preset_and_fuzzify(self):
        config = AgentConfig.from_dict({"preset": "egoistic", "capacity": 32, "fuzzify": {"long_search_s": 12}})
        assert not config.empathy and config.capacity == 32
        assert config.fuzzify == FuzzifyParams(long_search_s=12)

    def test_from_yaml(self, tmp_path):
        path = tmp_path / "agent.yaml"
        path.write_text("preset: empathetic\nrule: best\ngoal_weights: [1, 0, -0.5, 0]\n")
        config = AgentConfig.from_yaml(path)
        assert config.rule == "best" and config.goal_weights == (1.0, 0.0, -0.5, 0.0)
        path.write_text("- 1\n- 2\n")
        with pytest.raises(ConfigError, match="must hold a mapping"):
            AgentConfig.from_yaml(path)
        with pytest.raises(ConfigError, match="cannot read"):
            AgentConfig.from_yaml(tmp_path / "missing.yaml")

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"capacity": 0}, r"capacity=0: must be an integer in 1\.\.1000000"),
            ({"capacity": 10**11}, r"capacity=100000000000: must be an integer in 1\.\.1000000"),  # MemoryError
            ({"compact_to": "x"}, "compact_to='x': must be an integer"),  # unchecked under full_policy merge
            ({"capacity": 4}, "capacity=4: must be >= 6 to hold Table 2"),
            ({"threshold": -0.1}, r"threshold=-0.1: must be a similarity in \[0, 1\]"),
            ({"measure": "cosine"}, "measure 'cosine': unknown"),
            ({"p": 0}, "minkowski p=0"),
            ({"rule": "last"}, "rule 'last'"),
            ({"learning_rate": 2}, "learning_rate=2"),
            ({"goal_weights": (1, 1, 1, 1)}, "energy_spent=1.0: must be finite, <= 0"),
            ({"empathy": "yes"}, "empathy='yes': must be true or false"),
            ({"full_policy": "lru"}, "full_policy='lru'"),
            ({"max_sequence": 0}, "max_sequence=0"),
            ({"fuzzify": {}}, "fuzzify={}: must be FuzzifyParams"),
        ],
    )
    def test_bad_values(self, kwargs, message):
        with pytest.raises(ConfigError, match=message):
            AgentConfig(**kwargs)

    def test_unknown_key(self):
        with pytest.raises(ConfigError, match="agent config: unknown key.*speed; allowed: preset, capacity"):
            AgentConfig.from_dict({"speed": 3})

    def test_a_config_that_is_no_mapping_is_named(self):
        with pytest.raises(ConfigError, match="agent config: expected a mapping, got list"):
            AgentConfig.from_dict([1])


class TestAgent:
    def test_empathetic_agent_helps(self):
        decision = Agent().decide(LOW, [HIGH.to_message(SignalType.CALL_FOR_HELP)])
        assert decision.mode == "empathetic" and decision.chosen == 0

    def test_egoistic_agent_never_helps(self):
        agent = Agent(AgentConfig.preset("egoistic"))
        decision = agent.decide(LOW, [HIGH, HIGH.to_message("call_for_help")])
        assert decision.mode == "egoistic" and decision.r_signals == (None, None) and decision.candidate is None
        assert decision.r_own == pytest.approx(agent.reward(LOW))

    def test_egoistic_agent_still_rejects_bad_signals(self):
        with pytest.raises(StateError, match="signal 0: expected a FuzzyState or a Message"):
            Agent(AgentConfig(empathy=False)).decide(LOW, ["help"])

    @pytest.mark.parametrize("config", [AgentConfig(), AgentConfig(empathy=False)], ids=["empathetic", "egoistic"])
    def test_signals_from_any_iterable(self, config):
        call = HIGH.to_message(SignalType.CALL_FOR_HELP)
        expected = Agent(config).decide(LOW, [call])
        assert Agent(config).decide(LOW, (s for s in [call])) == expected
        with pytest.raises(TypeError, match="signals: expected a list of FuzzyState / Message, got one Message; "
                                            "wrap it in a list"):
            Agent(config).decide(LOW, call)
        with pytest.raises(TypeError, match="signals: expected a list of FuzzyState / Message, got int"):
            Agent(config).decide(LOW, 3)

    def test_observe_readings(self):
        agent = Agent(AgentConfig(fuzzify=FuzzifyParams(long_search_s=10)))
        state = agent.observe(Readings(search_time_s=5.0))
        assert state.t == 0.5 and agent.state is state
        with pytest.raises(StateError, match="observation: expected FuzzyState or Readings, got dict"):
            agent.observe({"t": 0.5})

    def test_broadcast_quantised_state(self):
        agent = Agent()
        with pytest.raises(StateError, match="patrolling: no own state yet"):
            agent.broadcast(SignalType.PATROLLING)
        agent.decide(FuzzyState.from_dict({"a": 0.3, "c": 0.8, "e": 1.0}), [])
        message = agent.broadcast("patrolling")
        assert message == Message(SignalType.PATROLLING, (0.5, 0, 0, 1.0, 0, 0, 0, 0, 0))

    @pytest.mark.parametrize("signal", [True, 3.0, 99])
    def test_broadcast_refuses_what_is_no_signal(self, signal):
        """True was CHASING and 3.0 CALL_FOR_HELP (Message refused both)."""
        agent = Agent()
        agent.observe(LOW)
        with pytest.raises(StateError, match=r"message signal .*: give a SignalType, its name"):
            agent.broadcast(signal)
        with pytest.raises(StateError, match=r"message signal .*: give a SignalType, its name"):
            agent.state.to_message(signal)

    def test_broadcast_argument_signal(self):
        agent = Agent()
        assert agent.broadcast("recharge_granted", arg=7) == Message(SignalType.RECHARGE_GRANTED, arg=7)
        assert agent.broadcast(SignalType.INACTIVE, np.int64(1)) == Message(SignalType.INACTIVE, arg=1)
        with pytest.raises(StateError, match="recharge_granted needs an integer argument in 0..63"):
            agent.broadcast("recharge_granted")
        agent.observe(LOW)
        with pytest.raises(StateError, match="helping carries a state, not an argument"):
            agent.broadcast("helping", arg=1)
        with pytest.raises(StateError, match="unknown signal 'wave'"):
            agent.broadcast("wave")

    def test_record_and_evaluate_learn(self):
        agent = Agent(AgentConfig(threshold=0.99))
        with pytest.raises(StateError, match="record: no own state yet"):
            agent.record()
        state = FuzzyState.from_dict({"t": 1.0, "d": 1.0})
        before = agent.reward(state)
        for _ in range(10):
            agent.decide(state, [])
            agent.record()
            r_hat = agent.evaluate(np.array([1.0, 1.0, 0.0, 1.0]))
        assert r_hat == pytest.approx(1.0)
        assert agent.last_evaluation.length == 1
        assert agent.reward(state) > before

    def test_learning_flips_a_decision(self):
        # taught that its own situation pays off and that the caller's one does not, the
        # agent stops answering the same call
        agent = Agent(AgentConfig(threshold=0.99))
        call = HIGH.to_message("call_for_help")
        assert agent.decide(LOW, [call]).empathetic
        for _ in range(30):
            agent.record(LOW)
            agent.evaluate([1.0, 1.0, 0.0, 1.0])
            agent.record(HIGH)
            agent.evaluate([0.0, 0.0, 1.0, 0.0])
        decision = agent.decide(LOW, [call])
        assert not decision.empathetic and decision.r_own >= decision.r_target

    def test_bad_config_type(self):
        with pytest.raises(ConfigError, match="expected AgentConfig, got dict"):
            Agent({"capacity": 3})
