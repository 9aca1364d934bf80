"""Shared fixtures for the agent tests."""

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A fixed-seed generator (tests never use global random state)."""
    return np.random.default_rng(1234)
