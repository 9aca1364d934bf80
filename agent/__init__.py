"""agent: the fuzzy artificial-empathy brain (fuzzification, similarity, knowledge, memory, decision, learning).

Pure numpy / scipy; imports nothing of ours but `ledcomm`. One file per idea:
`state` (FuzzyState), `fuzzify` (readings → degrees), `similarity` (measures),
`knowledge` (Table 2), `reward` (r(A)), `decision` (egoistic vs empathetic), `memory`
(bounded clustered knowledge), `learning` (evaluated sequences), `agent` (Agent,
AgentConfig), `check` (check_similarity, check_agent).
"""

from agent.agent import AGENT_PRESETS, Agent, AgentConfig
from agent.check import check_agent, check_similarity
from agent.decision import Decision, decide
from agent.fuzzify import FuzzifyParams, Readings, fuzzify
from agent.knowledge import INITIAL_KNOWLEDGE, INITIAL_REWARDS
from agent.memory import Memory
from agent.reward import reward
from agent.similarity import SIMILARITIES, similarity
from agent.state import PARAMS, FuzzyState

__all__ = [
    "AGENT_PRESETS",
    "INITIAL_KNOWLEDGE",
    "INITIAL_REWARDS",
    "PARAMS",
    "SIMILARITIES",
    "Agent",
    "AgentConfig",
    "Decision",
    "FuzzifyParams",
    "FuzzyState",
    "Memory",
    "Readings",
    "check_agent",
    "check_similarity",
    "decide",
    "fuzzify",
    "reward",
    "similarity",
]
