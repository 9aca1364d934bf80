"""Checkers in the spirit of Gymnasium's `check_env`: run them on a measure or an agent.

Both raise `AssertionError` with a message naming the broken law and a counterexample,
and return None when everything holds. The test suite runs them on every shipped measure
and on both agent presets.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable

import numpy as np

from agent.agent import Agent, AgentConfig
from agent.decision import Decision
from agent.similarity import Measure, get_measure
from agent.state import PARAMS, FuzzyState
from ledcomm.errors import StateError
from ledcomm.message import EVALUATION_COMPONENTS, STATE_PARAMS, Message, SignalType


def _fail(law: str, detail: str) -> None:
    raise AssertionError(f"{law}: {detail}")


def check_similarity(
    measure: str | Measure,
    p: float = 2.0,
    n: int = len(STATE_PARAMS),
    trials: int = 200,
    seed: int = 0,
    atol: float = 1e-12,
) -> None:
    """Check a pairwise measure against its contract and the similarity axioms.

    Checks, on `trials` random fuzzy sets over n elements plus every crisp set:
    output shape (B, m), finite values in [0, 1]; symmetry s(A, B) = s(B, A);
    A ⊆ B ⊆ C ⊆ D ⇒ s(A, D) ≤ s(B, C); s(1_X, 1_Xᶜ) = 0 and s(1_X, 1_X) = 1.

    Args:
        measure: a name of `SIMILARITIES` or a custom pairwise callable.
        p: Minkowski order (only for "minkowski").
        n: elements of the universe (9 for broadcast states); crisp sets are enumerated
            exhaustively for n <= 12, sampled otherwise.
        trials: random fuzzy sets per law.
        seed: seeds the random sets.
        atol: tolerance for the equalities and the inequality (floating-point rounding).

    Raises:
        AssertionError: a law does not hold (the message shows a counterexample).
        ConfigError: unknown measure name or bad `p`.
    """
    fn = measure if callable(measure) else get_measure(measure, p)  # raw: a broken law fails here, not the guard
    rng = np.random.default_rng(seed)
    a = rng.random((trials, n))
    b = rng.random((trials + 1, n))
    s = np.asarray(fn(a, b))
    if s.shape != (trials, trials + 1):
        _fail("shape", f"(B, n) x (m, n) must give (B, m) = {(trials, trials + 1)}, got {s.shape}")
    if not (np.isfinite(s).all() and (s >= -atol).all() and (s <= 1 + atol).all()):
        _fail("range", f"values must be finite and in [0, 1], got min {np.nanmin(s)}, max {np.nanmax(s)}")
    s_back = np.asarray(fn(b, a)).T
    worst = np.unravel_index(np.argmax(np.abs(s - s_back)), s.shape)
    if abs(s[worst] - s_back[worst]) > atol:
        _fail("symmetry", f"s(A, B)={s[worst]} but s(B, A)={s_back[worst]} for A={a[worst[0]]}, B={b[worst[1]]}")

    chain = np.sort(rng.random((4, trials, n)), axis=0)  # chain[0] ⊆ chain[1] ⊆ chain[2] ⊆ chain[3]
    outer = np.array([fn(chain[0, i : i + 1], chain[3, i : i + 1])[0, 0] for i in range(trials)])
    inner = np.array([fn(chain[1, i : i + 1], chain[2, i : i + 1])[0, 0] for i in range(trials)])
    if (outer > inner + atol).any():
        i = int(np.argmax(outer - inner))
        _fail("inclusion", f"A ⊆ B ⊆ C ⊆ D but s(A, D)={outer[i]} > s(B, C)={inner[i]} for A..D={chain[:, i]}")

    if n <= 12:
        crisp = np.array(list(itertools.product((0.0, 1.0), repeat=n)))
    else:
        crisp = (rng.random((4 * trials, n)) < 0.5).astype(np.float64)
    complement = 1.0 - crisp
    opposite = np.array([fn(x[None], y[None])[0, 0] for x, y in zip(crisp, complement, strict=True)])
    same = np.array([fn(x[None], x[None])[0, 0] for x in crisp])
    if (np.abs(opposite) > atol).any():
        i = int(np.argmax(np.abs(opposite)))
        _fail("complement", f"s(1_X, 1_Xc) must be 0, got {opposite[i]} for 1_X={crisp[i]}")
    if (np.abs(same - 1.0) > atol).any():
        i = int(np.argmax(np.abs(same - 1.0)))
        _fail("identity", f"s(1_X, 1_X) must be 1, got {same[i]} for 1_X={crisp[i]}")


def _random_state(rng: np.random.Generator) -> FuzzyState:
    return FuzzyState(rng.random(len(PARAMS)))


def check_agent(make: AgentConfig | Callable[[], Agent] | None = None, steps: int = 100, seed: int = 0) -> None:
    """Exercise an agent through its whole API and check its contract.

    Checks: decisions are `Decision`s, egoistic without signals, JSON-loggable and
    round-trip; argument signals are never chosen; an agent without empathy never helps;
    `r_own` agrees with `reward`; broadcasts are state messages of the quantised own
    state; learning returns finite r̂ = Â · W and never grows the memory past its
    capacity; two agents built alike and fed alike decide alike (determinism).

    Args:
        make: an `AgentConfig`, or a factory returning a fresh `Agent` on each call;
            None checks the default configuration.
        steps: decision / learning steps to run.
        seed: seeds the random states, signals and outcomes.

    Raises:
        AssertionError: a check fails (the message says which and at what step).
    """
    make = AgentConfig() if make is None else make
    factory = (lambda: Agent(make)) if isinstance(make, AgentConfig) else make
    agent, twin = factory(), factory()
    rng = np.random.default_rng(seed)

    own = _random_state(rng)
    alone = agent.decide(own, [])
    if not isinstance(alone, Decision) or alone.mode != "egoistic" or alone.chosen is not None:
        _fail("no signals", f"must give an egoistic Decision, got {alone!r}")
    try:
        agent.broadcast(SignalType.EVALUATION)
    except StateError:
        pass
    else:
        _fail("broadcast", "an argument signal without its argument must raise StateError")

    for step in range(steps):
        own = _random_state(rng)
        signals: list[FuzzyState | Message] = []
        for _ in range(int(rng.integers(0, 4))):
            kind = rng.integers(3)
            if kind == 0:
                signals.append(_random_state(rng))
            elif kind == 1:
                signals.append(_random_state(rng).to_message(SignalType.CALL_FOR_HELP))
            else:
                signals.append(Message(SignalType.RAT_SPOTTED_YOUR_AREA, arg=int(rng.integers(64))))
        decision = agent.decide(own, signals)
        echo = twin.decide(own, signals)
        if decision != echo:
            _fail("determinism", f"step {step}: two alike agents decided {decision!r} and {echo!r}")
        if Decision.from_json(json.loads(json.dumps(decision.to_json()))) != decision:
            _fail("logging", f"step {step}: Decision.to_json does not round-trip: {decision.to_json()}")
        if len(decision.r_signals) != len(signals):
            _fail("r_signals", f"step {step}: {len(signals)} signals but {len(decision.r_signals)} rewards")
        if abs(decision.r_own - agent.reward(own)) > 1e-9:
            _fail("r_own", f"step {step}: r_own={decision.r_own} but reward(own)={agent.reward(own)}")
        for i, signal in enumerate(signals):
            if isinstance(signal, Message) and signal.state is None and decision.r_signals[i] is not None:
                _fail("argument signals", f"step {step}: argument signal {i} was evaluated")
        if not agent.config.empathy and decision.mode != "egoistic":
            _fail("egoistic policy", f"step {step}: an agent without empathy decided {decision.mode}")
        if decision.empathetic and not decision.r_target > decision.r_own:
            _fail("decision rule", f"step {step}: empathetic although r(B)={decision.r_target} <= r(A)")
        evaluated = [r for r in decision.r_signals if r is not None]
        if agent.config.rule == "best" and evaluated and decision.r_target != max(evaluated):
            _fail("best rule", f"step {step}: weighed r(B)={decision.r_target}, not the highest of {evaluated}")
        message = agent.broadcast(SignalType.PATROLLING)
        expected = own.to_message(SignalType.PATROLLING)
        if message != expected:
            _fail("broadcast", f"step {step}: broadcast {message} but the quantised own state is {expected}")

        agent.record()
        twin.record()
        if rng.random() < 0.3:
            outcome = rng.random(len(EVALUATION_COMPONENTS))
            r_hat = agent.evaluate(outcome)
            twin.evaluate(outcome)
            if not np.isfinite(r_hat):
                _fail("learning", f"step {step}: realised reward {r_hat} is not finite")
        if len(agent.memory) > agent.memory.capacity:
            _fail("capacity", f"step {step}: memory holds {len(agent.memory)} > capacity {agent.memory.capacity}")
    if not np.array_equal(agent.memory.states, twin.memory.states):
        _fail("determinism", "two alike agents fed alike ended with different memories")
