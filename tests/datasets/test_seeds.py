"""Tests of datasets/seeds.py: per-sample seeds and the seeded split."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from datasets.seeds import sample_seed, split_of


class TestSampleSeed:
    # Literal values, fixed forever: numpy documents SeedSequence's output as stable across
    # versions, so these change only if our derivation (its stream key, the shift) does, and
    # that would silently change every image of every dataset and void the data seeds that the
    # shipped model cards (detectors/weights/README.md) were trained from.
    @pytest.mark.parametrize(
        ("seed", "index", "value"),
        [
            (0, 0, 1317536309490288386),
            (0, 1, 7449029282396566744),
            (1, 0, 3325833263181678374),
            (8, 38, 2154432044515649621),
            (12345, 999999, 7961645011932405092),
        ],
    )
    def test_stable_values(self, seed, index, value):
        assert sample_seed(seed, index) == value

    @given(st.integers(0, 2**32), st.integers(0, 10**7))
    def test_range(self, seed, index):
        assert 0 <= sample_seed(seed, index) < 2**63

    def test_distinct_over_many(self):
        assert len({sample_seed(3, i) for i in range(5000)}) == 5000

    @pytest.mark.parametrize("seed, index", [(-1, 0), (0, -1), (True, 0), (0, 1.5)])
    def test_invalid(self, seed, index):
        with pytest.raises(ValueError, match="must be an int >= 0"):
            sample_seed(seed, index)


class TestSplitOf:
    def test_fraction_is_respected(self):
        splits = [split_of(7, i, 0.8) for i in range(4000)]
        assert set(splits) == {"train", "val"}
        assert 0.77 < splits.count("train") / 4000 < 0.83

    # fixed forever, for the reason given at TestSampleSeed.test_stable_values: the split decides
    # which folder (and so which hash in the card) each image of a dataset gets; t: train, v: val
    @pytest.mark.parametrize(
        ("seed", "fraction", "pattern"),
        [
            (0, 0.5, "vtvvtttvtvvvtvtvvvtttvvvtvttvvvv"),
            (7, 0.8, "ttttvttttttttvvtvttvtttttvtttttt"),
        ],
    )
    def test_stable_values(self, seed, fraction, pattern):
        assert "".join(split_of(seed, i, fraction)[0] for i in range(32)) == pattern

    def test_all_train(self):
        assert {split_of(1, i, 1.0) for i in range(500)} == {"train"}

    def test_depends_on_seed_not_on_anything_else(self):
        a = [split_of(1, i, 0.5) for i in range(200)]
        assert a == [split_of(1, i, 0.5) for i in range(200)]
        assert a != [split_of(2, i, 0.5) for i in range(200)]

    @given(st.integers(0, 1000), st.integers(0, 10**6), st.floats(0.01, 0.99), st.floats(0.01, 0.99))
    def test_monotone_in_fraction(self, seed, index, f1, f2):
        lo, hi = sorted((f1, f2))
        if split_of(seed, index, lo) == "train":
            assert split_of(seed, index, hi) == "train"
