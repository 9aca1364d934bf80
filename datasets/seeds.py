"""Seeds and the train/val split of sample `i` of a dataset with seed `S`.

Both depend only on (S, i), never on how the work is sharded or how many workers run,
so every file of a dataset is the same for any `--workers`. They go through
`numpy.random.SeedSequence`, whose output numpy documents as stable across versions.
"""

from __future__ import annotations

import numpy as np

_SEED_STREAM = 0
_SPLIT_STREAM = 1


def _check(seed: int, index: int) -> None:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"dataset seed must be an int >= 0, got {seed!r}")
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0:
        raise ValueError(f"sample index must be an int >= 0, got {index!r}")


def sample_seed(seed: int, index: int) -> int:
    """The render seed of sample `index` of the dataset with seed `seed`: an int in [0, 2^63)."""
    _check(seed, index)
    state = np.random.SeedSequence(int(seed), spawn_key=(_SEED_STREAM, int(index))).generate_state(1, np.uint64)
    return int(state[0] >> np.uint64(1))


def split_of(seed: int, index: int, train_fraction: float) -> str:
    """`"train"` or `"val"` for sample `index`: a seeded hash of the index against `train_fraction`.

    Each sample is independently `"train"` with probability `train_fraction`, so the val
    share of a small dataset varies around `1 - train_fraction` (it may even be empty).
    """
    _check(seed, index)
    state = np.random.SeedSequence(int(seed), spawn_key=(_SPLIT_STREAM, int(index))).generate_state(1, np.uint64)
    u = float(state[0] >> np.uint64(11)) / float(1 << 53)
    return "train" if u < train_fraction else "val"
