"""The agent package's public calls refuse malformed input with an error naming it (not a crash inside)."""

import math

import numpy as np
import pytest

from agent.agent import AgentConfig
from agent.decision import Decision
from agent.fuzzify import Readings, fuzzify, fuzzify_many
from agent.knowledge import INITIAL_KNOWLEDGE
from agent.memory import Memory
from agent.similarity import similarity
from ledcomm.errors import ConfigError, StateError


@pytest.mark.parametrize("readings", [{"battery_frac": 0.5}, None])
def test_fuzzify_takes_readings(readings):
    with pytest.raises(StateError, match="fuzzify takes Readings"):
        fuzzify(readings)
    with pytest.raises(StateError, match="fuzzify takes Readings"):
        fuzzify_many([Readings(), readings])


@pytest.mark.parametrize("params", [{"long_search_s": 3}, None])
def test_fuzzify_params_must_be_fuzzify_params(params):
    with pytest.raises(ConfigError, match="must be a FuzzifyParams"):
        fuzzify(Readings(), params)


def test_fuzzify_many_takes_a_sequence():
    with pytest.raises(StateError, match="a sequence of Readings, got Readings"):
        fuzzify_many(Readings())


@pytest.mark.parametrize("args, message", [
    (("egoistic", math.nan), "r_own=nan: a reward must be a finite number"),
    (("empathetic", 0.1, (math.nan,), 0, 0), "r_signals=nan"),
    (("egoistic", 0.1, (0.2, 0.3), 1.5), "candidate=1.5: must index"),
    (("egoistic", 0.1, (0.2,), True), "candidate=True: must index"),
])
def test_decisions_refuse_non_finite_rewards_and_odd_indices(args, message):
    with pytest.raises(StateError, match=message):
        Decision(*args)


@pytest.mark.parametrize("doc, message", [({}, "missing field 'mode'"), ([1], "expected a JSON object")])
def test_decision_documents_are_checked(doc, message):
    with pytest.raises(StateError, match=message):
        Decision.from_json(doc)


@pytest.mark.parametrize("max_bytes", [math.nan, "x", 0, math.inf])
def test_max_bytes_is_checked(max_bytes):
    with pytest.raises(ConfigError, match="max_bytes"):
        similarity(np.full(9, 0.5), INITIAL_KNOWLEDGE, max_bytes=max_bytes)


def test_names_that_are_not_strings_are_unknown():
    with pytest.raises(ConfigError, match=r"measure \['source'\]: unknown"):
        similarity(np.full(9, 0.5), INITIAL_KNOWLEDGE, measure=["source"])
    with pytest.raises(ConfigError, match=r"measure \['source'\]: unknown"):
        Memory(measure=["source"])
    with pytest.raises(ConfigError, match=r"agent preset \['x'\]: unknown"):
        AgentConfig.from_dict({"preset": ["x"]})


def test_memory_documents_are_checked():
    doc = Memory().to_json()
    with pytest.raises(StateError, match="missing field 'capacity'"):
        Memory.from_json({k: v for k, v in doc.items() if k != "capacity"})
    with pytest.raises(StateError, match="expected a JSON object"):
        Memory.from_json([1, 2])
    with pytest.raises(StateError, match="finite values >= 1"):
        Memory.from_json({**doc, "counts": [math.inf] * len(doc["counts"])})
    assert Memory.from_json(doc).to_json() == doc
