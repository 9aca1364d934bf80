"""Shared fixtures for the whole test suite."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh seeded generator: tests never touch global random state."""
    return np.random.default_rng(12345)


@pytest.fixture
def benchmark_script():
    """`load(name)`: the script `benchmarks/NAME.py` as a module (the scripts are not a package)."""

    def load(name: str):
        spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load
