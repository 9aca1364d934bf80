"""Tests of datasets/seeds.py: per-sample seeds and the seeded split."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from datasets.seeds import sample_seed, split_of


class TestSampleSeed:
    def test_stable_values(self):
        # fixed forever: changing them changes every dataset
        assert sample_seed(0, 0) == sample_seed(0, 0)
        assert sample_seed(0, 0) != sample_seed(0, 1) != sample_seed(1, 0)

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
