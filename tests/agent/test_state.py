import numpy as np
import pytest

from agent.state import BROADCAST_INDEX, PARAMS, FuzzyState, as_matrix, as_queries, check_unit_array
from ledcomm.errors import StateError
from ledcomm.message import STATE_PARAMS, Message, SignalType, quantise


class TestFuzzyState:
    def test_named_access_follows_table_1_order(self):
        state = FuzzyState(np.linspace(0.0, 0.9, 10))
        assert [getattr(state, name) for name in PARAMS] == pytest.approx(np.linspace(0.0, 0.9, 10))
        assert state.e == pytest.approx(0.4)
        assert state.h == pytest.approx(0.9)

    def test_values_are_read_only_copies(self):
        raw = np.full(10, 0.5)
        state = FuzzyState(raw)
        raw[0] = 1.0
        assert state.a == 0.5
        with pytest.raises(ValueError):
            state.values[0] = 0.0

    def test_many_checks_the_block_once_and_gives_read_only_states(self):
        block = np.linspace(0.0, 1.0, 30).reshape(3, 10)
        states = FuzzyState.many(block)
        assert states == [FuzzyState(row) for row in block]
        block[0, 0] = 0.5  # a copy: the caller's array may change
        assert states[0].a == 0.0
        with pytest.raises(ValueError):
            states[1].values[0] = 0.0
        assert FuzzyState.many(np.zeros((0, 10))) == []
        with pytest.raises(StateError, match=r"states\[2\] h=nan: must be in \[0, 1\]"):
            FuzzyState.many(np.vstack([block[:2], [[0.5] * 9 + [np.nan]]]))
        with pytest.raises(StateError, match=r"states: needs shape \(N, 10\), got \(10,\)"):
            FuzzyState.many(np.zeros(10))

    def test_to_message_is_the_quantised_broadcast(self, rng):
        for values in rng.random((200, 10)):
            state = FuzzyState(values)
            message = state.to_message(SignalType.CHASING)
            levels = tuple(float(np.floor(v * 2 + 0.5) / 2) for v in state.broadcast)
            assert message == Message(SignalType.CHASING, levels)
            assert str(message) == str(Message(message.signal, message.state))

    def test_many_quantises_the_block_as_quantise_does(self, rng):
        ties = [0.0, 0.25, 0.75, 1.0, np.nextafter(0.25, 0), np.nextafter(0.25, 1), np.nextafter(0.75, 0),
                np.nextafter(0.75, 1), 5e-324, np.nextafter(1.0, 0)]
        block = rng.random((300, 10))
        block.flat[rng.integers(0, block.size, 600)] = rng.choice(ties, 600)
        for state, values in zip(FuzzyState.many(block), block, strict=True):
            assert state.levels == FuzzyState(values).levels == tuple(quantise(v) for v in state.broadcast)
            assert all(type(v) is float for v in state.levels)

    def test_broadcast_drops_e_and_keeps_message_order(self):
        state = FuzzyState.from_dict({"a": 0.1, "e": 1.0, "h": 0.9})
        assert state.broadcast.shape == (9,)
        assert state.broadcast.tolist() == [0.1, 0, 0, 0, 0, 0, 0, 0, 0.9]
        assert [PARAMS[i] for i in BROADCAST_INDEX] == list(STATE_PARAMS)

    def test_message_round_trip_quantises(self):
        state = FuzzyState.from_dict({"a": 0.3, "c": 0.74, "d": 0.76, "f": 0.2, "e": 1.0})
        message = state.to_message("call_for_help")
        assert message.signal is SignalType.CALL_FOR_HELP
        assert message.state_dict == {"a": 0.5, "n": 0, "t": 0, "c": 0.5, "d": 1.0, "p": 0, "l": 0, "f": 0, "h": 0}
        back = FuzzyState.from_message(message, e=1.0)
        assert back.e == 1.0
        assert back.broadcast.tolist() == list(message.state)

    def test_from_message_rejects_argument_signal(self):
        with pytest.raises(StateError, match="inactive carries an argument, not a state"):
            FuzzyState.from_message(Message(SignalType.INACTIVE, arg=0))

    def test_to_message_rejects_argument_signal(self):
        with pytest.raises(StateError, match="carries an argument"):
            FuzzyState.zeros().to_message(SignalType.EVALUATION)

    def test_to_message_unknown_signal(self):
        with pytest.raises(StateError, match="unknown signal 'dance'"):
            FuzzyState.zeros().to_message("dance")

    def test_equality_hash_and_json(self):
        a = FuzzyState.from_dict({"t": 0.25})
        b = FuzzyState.from_json(a.to_json())
        assert a == b and hash(a) == hash(b)
        assert a != a.replace(t=0.5)
        assert a.replace(t=0.5).t == 0.5

    def test_states_equal_with_a_negative_zero_hash_alike(self):
        a, b = FuzzyState(np.zeros(10)), FuzzyState(-np.zeros(10))
        assert a == b and hash(a) == hash(b) and len({a, b}) == 1

    def test_from_dict_clip_only_when_asked(self):
        with pytest.raises(StateError, match=r"state f=1.5: must be in \[0, 1\]"):
            FuzzyState.from_dict({"f": 1.5})
        clipped = FuzzyState.from_dict({"f": 1.5, "a": -0.2}, clip=True)
        assert (clipped.f, clipped.a) == (1.0, 0.0)

    @pytest.mark.parametrize("value", ["high", "0.5", True])
    def test_non_number(self, value):
        """A string or bool is no degree here either (check_unit_array refuses them; float() took "0.5" and True)."""
        with pytest.raises(StateError, match=rf"state c={value!r}: must be a number in \[0, 1\]"):
            FuzzyState.from_dict({"c": value})

    def test_a_local_flag_that_is_no_number_is_named(self):
        with pytest.raises(StateError, match=r"state e='x': must be a number in \[0, 1\]"):
            FuzzyState.from_broadcast(np.zeros(9), e="x")

    def test_clip_does_not_hide_nan(self):
        with pytest.raises(StateError, match="state n=nan"):
            FuzzyState.from_dict({"n": float("nan")}, clip=True)

    @pytest.mark.parametrize(
        ("values", "message"),
        [
            (np.full(9, 0.5), r"last axis must have 10 values \(a,n,t,c,e,d,p,l,f,h\), got shape \(9,\)"),
            (np.full((2, 10), 0.5), r"needs shape \(10,\), got \(2, 10\)"),
            (np.r_[np.full(9, 0.5), np.nan], r"state h=nan: must be in \[0, 1\]"),
            (np.r_[np.full(5, 0.5), -0.1, np.full(4, 0.5)], r"state d=-0.1: must be in \[0, 1\]"),
            (["x"] * 10, "not an array of numbers"),
            (["0.5"] * 10, r"not an array of numbers \(got str"),  # numpy would have read 0.5
            ([True] * 10, r"not an array of numbers \(got bool values\)"),
        ],
    )
    def test_bad_values(self, values, message):
        with pytest.raises(StateError, match=message):
            FuzzyState(values)

    def test_unknown_and_missing_names(self):
        with pytest.raises(StateError, match="unknown state parameter.*q, z; allowed: a,n,t,c,e,d,p,l,f,h"):
            FuzzyState.from_dict({"z": 0.1, "q": 0.2})
        with pytest.raises(StateError, match="state parameter n is missing"):
            FuzzyState.from_dict({"a": 0.1}, default=None)
        with pytest.raises(StateError, match="unknown state parameter.*1, zz; allowed"):  # keys of mixed types
            FuzzyState.from_dict({1: 0.0, "zz": 0.0})
        with pytest.raises(StateError, match="state default='x': must be a number in"):
            FuzzyState.from_dict({}, default="x")

    def test_from_broadcast_sets_e(self):
        state = FuzzyState.from_broadcast(np.full(9, 1.0), e=0.25)
        assert state.e == 0.25 and state.a == 1.0
        with pytest.raises(StateError, match="broadcast state"):
            FuzzyState.from_broadcast(np.full(10, 1.0))


class TestQueries:
    def test_single_and_batch(self):
        one, single = as_queries(np.zeros(9))
        assert one.shape == (1, 9) and single
        many, single = as_queries(np.zeros((4, 9)))
        assert many.shape == (4, 9) and not single
        states, single = as_queries([FuzzyState.zeros(), FuzzyState.zeros().replace(a=1.0)])
        assert states.shape == (2, 9) and states[1, 0] == 1.0 and not single

    def test_batch_error_names_row(self):
        bad = np.zeros((3, 9))
        bad[2, 4] = 2.0
        with pytest.raises(StateError, match=r"state\[2\] d=2.0: must be in \[0, 1\]"):
            as_queries(bad)

    def test_matrix_must_be_two_d_and_non_empty(self):
        with pytest.raises(StateError, match="knowledge: empty; needs at least 1 state"):
            as_matrix(np.empty((0, 9)), "knowledge")
        with pytest.raises(StateError, match=r"knowledge: needs shape \(m, 9\)"):
            as_matrix(np.zeros(9), "knowledge")

    def test_check_unit_array_keeps_values(self):
        arr = check_unit_array([[0.0] * 9, [1.0] * 9], "x")
        assert arr.dtype == np.float64 and arr.shape == (2, 9)
