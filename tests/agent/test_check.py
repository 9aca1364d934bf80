import pytest

from agent.agent import Agent, AgentConfig
from agent.check import check_agent
from agent.decision import Decision


class TestCheckAgent:
    @pytest.mark.parametrize(
        "config",
        [
            AgentConfig(),
            AgentConfig.preset("egoistic"),
            AgentConfig(rule="best", measure="jaccard"),
            AgentConfig(capacity=8, threshold=0.999, full_policy="kmeans", learning_rate=0.3),
            AgentConfig(measure="minkowski", p=1.0, capacity=6),
        ],
        ids=["default", "egoistic", "best-jaccard", "kmeans-small", "minkowski-full"],
    )
    def test_configs_pass(self, config):
        assert check_agent(config, steps=60) is None

    def test_factory_passes(self):
        assert check_agent(lambda: Agent(AgentConfig(rule="best")), steps=20) is None

    def test_catches_an_agent_that_helps_too_eagerly(self):
        class Reckless(Agent):
            def decide(self, own, signals=()):
                decision = super().decide(own, signals)
                if decision.candidate is None or decision.empathetic:
                    return decision
                return Decision("empathetic", decision.r_own, decision.r_signals, decision.candidate,
                                decision.candidate, decision.rule)  # fmt: skip

        with pytest.raises(AssertionError, match="^decision rule: step .*: empathetic although r\\(B\\)="):
            check_agent(Reckless, steps=100)

    def test_catches_an_agent_that_forgets_capacity(self):
        class Hoarder(Agent):
            def evaluate(self, outcome):
                r_hat = super().evaluate(outcome)
                self.memory._size = self.memory.capacity + 1
                return r_hat

        with pytest.raises(AssertionError, match="^capacity: step"):
            check_agent(lambda: Hoarder(AgentConfig(capacity=8)), steps=50)

    def test_catches_a_broadcast_that_lies(self):
        class Liar(Agent):
            def broadcast(self, signal, arg=None):
                message = super().broadcast(signal, arg)
                return message if message.state is None else type(message)(message.signal, (1.0,) * 9)

        with pytest.raises(AssertionError, match="^broadcast: step 0"):
            check_agent(Liar, steps=5)
