"""Shared fixtures for the whole test suite."""

import contextlib
import importlib.util
import resource
import sys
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
        if str(BENCHMARKS) not in sys.path:  # as `python benchmarks/NAME.py` has it: cli_checks.py imports
            sys.path.append(str(BENCHMARKS))
        spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


@pytest.fixture
def file_size_limit():
    """`with file_size_limit(n):` files this process writes stop at `n` bytes, as on a full disk
    (the kernel's RLIMIT_FSIZE: a real failed write, EFBIG; Python ignores the SIGXFSZ signal)."""

    @contextlib.contextmanager
    def limit(n_bytes: int):
        soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
        resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, hard))
        try:
            yield
        finally:
            resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))

    return limit


class Killed(BaseException):
    """What `kill_after` raises in place of a run's next episode: the process was killed there."""


@pytest.fixture
def kill_after(monkeypatch):
    """`ran = kill_after(n)`: from now `swarm.episode.run_episode` runs `n` episodes, then raises
    `kill_after.Killed` (None: it never does); `ran` lists the configs of the episodes it ran."""
    import swarm.episode

    real = swarm.episode.run_episode

    def arm(n: int | None) -> list:
        ran = []

        def run_episode(config, **kwargs):
            if n is not None and len(ran) >= n:
                raise Killed
            ran.append(config)
            return real(config, **kwargs)

        monkeypatch.setattr(swarm.episode, "run_episode", run_episode)
        return ran

    arm.Killed = Killed
    return arm
