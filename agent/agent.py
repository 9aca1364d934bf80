"""`Agent`: one robot's empathy brain — memory, decision and learning behind one object.

`AgentConfig` holds every setting (frozen, validated when built, loadable from YAML);
`AGENT_PRESETS` names the two policies compared in the experiments: "empathetic" (the
full model) and "egoistic" (no empathy module: signals are never evaluated, the agent
always keeps its own action).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from agent.decision import Decision, as_signals, check_rule, decide, signal_states
from agent.fuzzify import FuzzifyParams, Readings, fuzzify
from agent.knowledge import INITIAL_KNOWLEDGE, INITIAL_REWARDS
from agent.learning import DEFAULT_GOAL_WEIGHTS, Evaluation, Learner, check_goal_weights
from agent.memory import Memory, check_capacity, check_full_policy, check_learning_rate, check_threshold
from agent.similarity import check_order, get_measure, order_json
from agent.state import FuzzyState
from ledcomm.errors import ConfigError, StateError, reject_unknown
from ledcomm.message import Message, SignalType
from ledcomm.yamlfile import load_yaml_mapping


@dataclass(frozen=True)
class AgentConfig:
    """Settings of one agent.

    Attributes:
        capacity: most memory representatives, integer >= 6 (Table 2 must fit).
        threshold: similarity at or above which an observation strengthens its nearest
            representative, in [0, 1]. The default 0.97 separates states (source
            measure) that differ by one level (0.5) in two or more parameters.
        measure: similarity measure: "source", "jaccard" or "minkowski".
        p: Minkowski order, > 0 (only for "minkowski").
        rule: which signal is weighed against r(A): "first" (source model) or "best".
        learning_rate: None for running-mean updates, or a fixed step in (0, 1].
        goal_weights: W over the evaluation components (rat_neutralised, grain_saved,
            energy_spent, help_given); energy <= 0, the others >= 0.
        empathy: False gives the egoistic policy (no empathy module).
        full_policy: "merge" or "kmeans", what a full memory does with a new state.
        compact_to: k-means target size when `full_policy="kmeans"` (default 3/4 capacity).
        max_sequence: most states kept of one action sequence, >= 1.
        fuzzify: break points of the fuzzification terms.

    Raises:
        ConfigError: any value out of its range (the message names the field).
    """

    capacity: int = 256
    threshold: float = 0.97
    measure: str = "source"
    p: float = 2.0
    rule: str = "first"
    learning_rate: float | None = None
    goal_weights: tuple[float, ...] = DEFAULT_GOAL_WEIGHTS
    empathy: bool = True
    full_policy: str = "merge"
    compact_to: int | None = None
    max_sequence: int = 256
    fuzzify: FuzzifyParams = field(default_factory=FuzzifyParams)

    def __post_init__(self) -> None:
        check_capacity(self.capacity)
        if self.capacity < len(INITIAL_KNOWLEDGE):
            raise ConfigError(f"capacity={self.capacity}: must be >= {len(INITIAL_KNOWLEDGE)} to hold Table 2")
        check_threshold(self.threshold)
        if not isinstance(self.measure, str):
            raise ConfigError(f"measure={self.measure!r}: must be a measure name")
        object.__setattr__(self, "p", check_order(self.p))
        get_measure(self.measure, self.p)
        check_rule(self.rule)
        check_learning_rate(self.learning_rate)
        object.__setattr__(self, "goal_weights", tuple(float(w) for w in check_goal_weights(self.goal_weights)))
        if not isinstance(self.empathy, bool):
            raise ConfigError(f"empathy={self.empathy!r}: must be true or false")
        check_full_policy(self.full_policy, self.capacity, self.compact_to)
        count = self.max_sequence
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ConfigError(f"max_sequence={count!r}: must be an integer >= 1")
        if not isinstance(self.fuzzify, FuzzifyParams):
            raise ConfigError(f"fuzzify={self.fuzzify!r}: must be FuzzifyParams")

    @property
    def policy(self) -> str:
        """The policy name: "empathetic" or "egoistic"."""
        return "empathetic" if self.empathy else "egoistic"

    @classmethod
    def from_dict(cls, mapping: Mapping) -> AgentConfig:
        """Build from a (YAML) mapping, with an optional `preset` key as the base.

        Raises:
            ConfigError: unknown key or preset, or a bad value.
        """
        if not isinstance(mapping, Mapping):
            raise ConfigError(f"agent config: expected a mapping, got {type(mapping).__name__}")
        data = dict(mapping)
        base = cls.preset(data.pop("preset")) if "preset" in data else cls()
        reject_unknown(data, ["preset", *(f.name for f in fields(cls))], "agent config")
        if isinstance(data.get("fuzzify"), Mapping):
            data["fuzzify"] = FuzzifyParams.from_dict(data["fuzzify"])
        return cls(**{**{f.name: getattr(base, f.name) for f in fields(cls)}, **data})

    @classmethod
    def from_yaml(cls, path: Path | str) -> AgentConfig:
        """Load from a YAML file (a mapping, see `from_dict`).

        Raises:
            ConfigError: unreadable file, not a mapping, or bad values.
        """
        return cls.from_dict(load_yaml_mapping(path, "agent config"))

    def to_dict(self) -> dict:
        """JSON / YAML-ready dict (inverse of `from_dict`)."""
        data = asdict(self)
        data["goal_weights"] = list(self.goal_weights)
        data["p"] = order_json(self.p)
        return data

    @classmethod
    def preset(cls, name: str) -> AgentConfig:
        """A named preset of `AGENT_PRESETS`.

        Raises:
            ConfigError: unknown name (the message lists them).
        """
        if not isinstance(name, str) or name not in AGENT_PRESETS:
            raise ConfigError(f"agent preset {name!r}: unknown; allowed: {', '.join(AGENT_PRESETS)}")
        return AGENT_PRESETS[name]


AGENT_PRESETS: dict[str, AgentConfig] = {
    "empathetic": AgentConfig(),
    "egoistic": AgentConfig(empathy=False),
}
"""Named policies: the full model, and the control group without an empathy module."""


class Agent:
    """One robot's brain.

    Typical tick: `state = agent.observe(readings)`, `decision = agent.decide(state,
    signals)`, `agent.record()` when an action is taken, `agent.broadcast(signal)` for the
    LED tower, and `agent.evaluate(outcome)` when an evaluation signal arrives.

    Args:
        config: the settings.
        knowledge: initial knowledge states (m, 9), Table 2 by default.
        rewards: their rewards (m,).

    Attributes:
        config: the settings.
        memory: the knowledge base (`Memory`).
        learner: the sequence learner (`Learner`).
        state: the latest own state (`observe` / `decide`), None before the first.
        last_decision: the latest `Decision`, None before the first.
        last_evaluation: the latest `Evaluation`, None before the first.
    """

    def __init__(self, config: AgentConfig = AgentConfig(), knowledge=INITIAL_KNOWLEDGE, rewards=INITIAL_REWARDS):
        if not isinstance(config, AgentConfig):
            raise ConfigError(f"agent config: expected AgentConfig, got {type(config).__name__}")
        self.config = config
        self.memory = Memory(
            capacity=config.capacity,
            threshold=config.threshold,
            measure=config.measure,
            p=config.p,
            learning_rate=config.learning_rate,
            full_policy=config.full_policy,
            compact_to=config.compact_to,
            knowledge=knowledge,
            rewards=rewards,
        )
        self.learner = Learner(self.memory, config.goal_weights, config.max_sequence)
        self.state: FuzzyState | None = None
        self.last_decision: Decision | None = None
        self.last_evaluation: Evaluation | None = None

    def observe(self, observation: FuzzyState | Readings) -> FuzzyState:
        """Set the own state from a `FuzzyState` or from raw `Readings` (fuzzified)."""
        if isinstance(observation, Readings):
            observation = fuzzify(observation, self.config.fuzzify)
        if not isinstance(observation, FuzzyState):
            raise StateError(f"observation: expected FuzzyState or Readings, got {type(observation).__name__}")
        self.state = observation
        return observation

    def reward(self, state) -> float | np.ndarray:
        """r(·) of one state or a batch under this agent's knowledge."""
        return self.memory.reward(state)

    def decide(self, own: FuzzyState, signals: Iterable[Message | FuzzyState] = ()) -> Decision:
        """Egoistic or empathetic, given the own state and the incoming signals.

        Signals are evaluated with this agent's own knowledge; argument signals are
        skipped (see `agent.decision`). With `empathy=False` no signal is evaluated and
        the decision is always egoistic.

        Raises:
            TypeError: `signals` is one signal or not an iterable (see `agent.decision.as_signals`).
            StateError: a malformed state or signal.
        """
        self.observe(own)
        signals = as_signals(signals)
        if self.config.empathy:
            decision = decide(
                own, signals, self.memory.states, self.memory.rewards, self.config.rule, self.memory.measure_fn
            )
        else:
            signal_states(signals)  # still reject malformed input
            decision = Decision("egoistic", self.reward(own), (None,) * len(signals), None, None, self.config.rule)
        self.last_decision = decision
        return decision

    def broadcast(self, signal: SignalType | str, arg: int | None = None) -> Message:
        """The message to show on the LED tower.

        A state signal carries the own state quantised to {0, 0.5, 1}; an argument signal
        carries `arg`.

        Raises:
            StateError: unknown signal, a state signal before any own state is known, or
                a bad / missing argument.
        """
        signal = SignalType.of(signal)
        if not signal.carries_state:
            return Message(signal, arg=arg)
        if arg is not None:
            raise StateError(f"{signal.cli_name} carries a state, not an argument")
        if self.state is None:
            raise StateError(f"{signal.cli_name}: no own state yet; call observe() or decide() first")
        return self.state.to_message(signal)

    def record(self, state: FuzzyState | None = None) -> None:
        """Append a state (default: the own state) to the open action sequence.

        Raises:
            StateError: no state given and none known yet.
        """
        state = self.state if state is None else state
        if state is None:
            raise StateError("record: no own state yet; call observe() or decide() first, or pass a state")
        self.learner.record(state)

    def evaluate(self, outcome) -> float:
        """Close the open sequence with an outcome and learn from it.

        Args:
            outcome: Â as 4 degrees in [0, 1] (rat_neutralised, grain_saved,
                energy_spent, help_given), or an EVALUATION `Message`.

        Returns:
            The realised reward r̂ = Â · W (details in `last_evaluation`).
        """
        self.last_evaluation = self.learner.evaluate(outcome)
        return self.last_evaluation.reward
