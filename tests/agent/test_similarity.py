import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from agent.check import check_similarity
from agent.similarity import (
    SIMILARITIES,
    CheckedMeasure,
    chunk_rows,
    get_measure,
    jaccard,
    minkowski,
    similarity,
    source,
)
from agent.state import FuzzyState
from ledcomm.errors import ConfigError, StateError

MEASURES = [
    ("source", 2.0),
    ("jaccard", 2.0),
    ("minkowski", 1.0),
    ("minkowski", 2.0),
    ("minkowski", 3.0),
    ("minkowski", 0.5),
    ("minkowski", math.inf),
]
IDS = [f"{m}-p{p}" for m, p in MEASURES]

unit = st.floats(min_value=0.0, max_value=1.0, allow_nan=False, width=64)
fuzzy_sets = hnp.arrays(np.float64, 9, elements=unit)
crisp_sets = hnp.arrays(np.float64, 9, elements=st.sampled_from([0.0, 1.0]))


def pair(measure: str, p: float, a: np.ndarray, b: np.ndarray) -> float:
    return float(get_measure(measure, p)(a[None], b[None])[0, 0])


def loop_similarity(measure: str, p: float, a, b) -> float:
    """DESIGN.md's formula of `measure` for one pair, in plain Python (independent of agent.similarity)."""
    n = len(a)
    diffs = [abs(x - y) for x, y in zip(a, b, strict=True)]
    if measure == "source":
        return 1 - sum(d**2 for d in diffs) / n
    if measure == "jaccard":
        low = sum(min(x, y) for x, y in zip(a, b, strict=True))
        high = sum(max(x, y) for x, y in zip(a, b, strict=True))
        return 1.0 if high == 0 else low / high  # 0/0: two empty sets are identical
    if p == math.inf:
        return 1 - max(diffs)
    return 1 - (sum(d**p for d in diffs) / n) ** (1 / p)


class TestAxioms:
    @pytest.mark.parametrize(("measure", "p"), MEASURES, ids=IDS)
    @given(a=fuzzy_sets, b=fuzzy_sets)
    @settings(deadline=None)  # the first call imports scipy.spatial
    def test_symmetry(self, measure, p, a, b):
        assert pair(measure, p, a, b) == pair(measure, p, b, a)

    @pytest.mark.parametrize(("measure", "p"), MEASURES, ids=IDS)
    @given(sets=st.lists(fuzzy_sets, min_size=4, max_size=4))
    @settings(max_examples=200, deadline=None)
    def test_inclusion_chain(self, measure, p, sets):
        a, b, c, d = np.sort(np.stack(sets), axis=0)  # a ⊆ b ⊆ c ⊆ d component-wise
        assert pair(measure, p, a, d) <= pair(measure, p, b, c)

    @pytest.mark.parametrize(("measure", "p"), MEASURES, ids=IDS)
    @given(x=crisp_sets)
    @settings(deadline=None)
    def test_crisp_complement_and_identity(self, measure, p, x):
        assert pair(measure, p, x, 1.0 - x) == 0.0
        assert pair(measure, p, x, x) == 1.0

    @pytest.mark.parametrize(("measure", "p"), MEASURES, ids=IDS)
    @given(a=fuzzy_sets, b=fuzzy_sets)
    @settings(deadline=None)
    def test_range(self, measure, p, a, b):
        assert 0.0 <= pair(measure, p, a, b) <= 1.0


class TestCheckSimilarity:
    @pytest.mark.parametrize(("measure", "p"), MEASURES, ids=IDS)
    def test_shipped_measures_pass(self, measure, p):
        assert check_similarity(measure, p) is None

    def test_custom_good_measure_passes(self):
        def half_and_half(a, b):
            return 0.5 * source(a, b) + 0.5 * jaccard(a, b)

        assert check_similarity(half_and_half) is None

    @pytest.mark.parametrize(
        ("fn", "law"),
        [
            (lambda a, b: np.ones((a.shape[0], b.shape[0])), "complement"),
            (lambda a, b: source(a, b) ** 0.5 * 2, "range"),
            (lambda a, b: 1 - np.abs(a[:, None, 0] - 2 * b[None, :, 0]).clip(0, 1), "symmetry"),
            (lambda a, b: np.ones((a.shape[0], 1)), "shape"),
            (lambda a, b: 1 - (a[:, None, :] * (1 - b[None])).max(-1), "symmetry"),
        ],
    )
    def test_broken_measures_are_caught(self, fn, law):
        with pytest.raises(AssertionError, match=f"^{law}: "):
            check_similarity(fn)

    def test_broken_inclusion_is_caught(self):
        # symmetric, exact on crisp sets, but not monotone in the difference
        def wavy(a, b):
            diff = np.abs(a[:, None, :] - b[None, :, :])
            return 1.0 - np.round(np.sin(1.5 * np.pi * diff) ** 2, 12).mean(-1)

        with pytest.raises(AssertionError, match="^inclusion: "):
            check_similarity(wavy)


class TestSimilarity:
    def test_hand_values_source(self):
        a = np.array([0.5, 0.5, 0.5, 1.0, 0.5, 0.5, 0.5, 0.5, 0.5])
        b = np.array([1.0, 0.5, 0.5, 1.0, 1.0, 0.5, 0.5, 0.5, 0.5])
        # two components differ by 0.5: 1 - 2 * 0.25 / 9
        assert similarity(a, b[None]) == pytest.approx([1 - 0.5 / 9])

    def test_hand_values_jaccard(self):
        a = np.array([1.0, 0.5, 0.0, 0, 0, 0, 0, 0, 0])
        b = np.array([0.5, 0.5, 1.0, 0, 0, 0, 0, 0, 0])
        assert similarity(a, b[None], "jaccard") == pytest.approx([(0.5 + 0.5) / (1 + 0.5 + 1)])

    def test_jaccard_zero_over_zero_is_one(self):
        zero = np.zeros(9)
        assert similarity(zero, zero[None], "jaccard") == pytest.approx([1.0])
        assert similarity(zero, np.full((1, 9), 0.1), "jaccard") == pytest.approx([0.0])

    def test_hand_values_minkowski(self):
        a = np.zeros(9)
        b = np.array([[0.9, 0, 0, 0, 0, 0, 0, 0, 0.3]])
        assert similarity(a, b, "minkowski", p=1) == pytest.approx([1 - 1.2 / 9])
        assert similarity(a, b, "minkowski", p=2) == pytest.approx([1 - math.sqrt(0.9 / 9)])
        assert similarity(a, b, "minkowski", p=math.inf) == pytest.approx([1 - 0.9])
        assert similarity(a, b, "minkowski", p="inf") == pytest.approx([1 - 0.9])

    def test_source_is_not_minkowski_two(self):
        a, b = np.zeros(9), np.full((1, 9), 0.5)
        assert similarity(a, b)[0] == pytest.approx(0.75)
        assert similarity(a, b, "minkowski", p=2)[0] == pytest.approx(0.5)

    def test_shapes(self, rng):
        states = rng.random((7, 9))
        assert similarity(rng.random(9), states).shape == (7,)
        assert similarity(rng.random((3, 9)), states).shape == (3, 7)
        assert similarity(FuzzyState(rng.random(10)), states).shape == (7,)

    @pytest.mark.parametrize(("measure", "p"), MEASURES, ids=IDS)
    def test_matches_plain_loop(self, measure, p, rng):
        crisp = (rng.random((2, 9)) < 0.5).astype(float)
        a = np.vstack([rng.random((5, 9)), np.zeros(9), crisp[0]])  # the empty set: Jaccard's 0/0
        b = np.vstack([rng.random((6, 9)), np.zeros(9), 1.0 - crisp[0], crisp[1]])
        expected = [[loop_similarity(measure, p, x.tolist(), y.tolist()) for y in b] for x in a]
        np.testing.assert_allclose(similarity(a, b, measure, p), expected, rtol=0, atol=1e-12)

    @pytest.mark.parametrize("name", list(SIMILARITIES))
    def test_chunking_does_not_change_results(self, name, rng):
        a, b = rng.random((37, 9)), rng.random((50, 9))
        whole = similarity(a, b, name, max_bytes=1 << 30)
        tiny = similarity(a, b, name, max_bytes=1)
        np.testing.assert_array_equal(whole, tiny)

    def test_chunk_rows(self):
        assert chunk_rows(10_000, 1 << 20) == (1 << 20) // (3 * 8 * 10_000)
        assert chunk_rows(10_000, 1) == 1

    def test_registry(self):
        assert set(SIMILARITIES) == {"source", "jaccard", "minkowski"}
        assert get_measure("source") is source
        assert get_measure("minkowski", 3).keywords == {"p": 3.0}
        assert get_measure(minkowski) is minkowski

    @pytest.mark.parametrize(("fn", "match"), [
        (lambda a, b: np.full((a.shape[0], b.shape[0]), np.nan), r"similarity nan is not a finite value in \[0, 1\]"),
        (lambda a, b: np.full((a.shape[0], b.shape[0]), 2.0), r"similarity 2.0 is not a finite value in \[0, 1\]"),
        (lambda a, b: np.full((a.shape[0], b.shape[0]), -np.inf), r"similarity -inf is not"),
        (lambda a, b: np.zeros(3), r"must return shape \(B, m\) = \(1, 6\), got \(3,\)"),
    ])
    def test_custom_measure_results_checked(self, fn, match):
        with pytest.raises(StateError, match=r"^measure <lambda>: " + match):
            similarity(np.zeros(9), np.zeros((6, 9)), fn)

    def test_custom_measure_wrapped_once(self):
        def half(a, b):
            return np.full((a.shape[0], b.shape[0]), 0.5)

        fn = get_measure(half)
        assert isinstance(fn, CheckedMeasure) and fn.fn is half and get_measure(fn) is fn
        np.testing.assert_array_equal(similarity(np.zeros(9), np.zeros((2, 9)), half), [0.5, 0.5])

    def test_unknown_measure(self):
        with pytest.raises(ConfigError, match="measure 'cosine': unknown; allowed: source, jaccard, minkowski"):
            similarity(np.zeros(9), np.zeros((1, 9)), "cosine")

    @pytest.mark.parametrize("p", [0, -1, float("nan"), "x", True])
    def test_bad_order(self, p):
        with pytest.raises(ConfigError, match=r"minkowski p=.*: must be > 0 \(inf allowed\)"):
            similarity(np.zeros(9), np.zeros((1, 9)), "minkowski", p=p)

    def test_bad_states(self):
        with pytest.raises(StateError, match=r"states\[0\] c=nan"):
            similarity(np.zeros(9), np.array([[0, 0, 0, np.nan, 0, 0, 0, 0, 0]]))
        with pytest.raises(StateError, match=r"states: empty"):
            similarity(np.zeros(9), np.empty((0, 9)))
        with pytest.raises(StateError, match=r"state: last axis must have 9 values"):
            similarity(np.zeros(8), np.zeros((1, 9)))
