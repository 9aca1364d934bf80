"""Tests of ledcomm/codec.py: round trip, error detection, reserved codes, batch API."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ledcomm import DecodeError, LedFrame, Message, SignalType, decode, encode
from ledcomm.check import check_codec
from ledcomm.codec import (
    N_CODEWORDS,
    N_USED_CODES,
    Status,
    code_to_message,
    codes_to_symbols,
    message_to_code,
    random_frame,
    random_message,
    symbols_to_codes,
    two_row_detection_rate,
)
from ledcomm.message import ARG_COUNTS, STATE_LEVELS, STATE_PARAMS, STATE_SIGNALS

levels = st.sampled_from(STATE_LEVELS)
state_messages = st.builds(
    lambda s, v: Message(s, tuple(v)),
    st.sampled_from(STATE_SIGNALS),
    st.lists(levels, min_size=len(STATE_PARAMS), max_size=len(STATE_PARAMS)),
)
arg_messages = st.sampled_from(list(ARG_COUNTS)).flatmap(
    lambda s: st.integers(0, s.arg_count - 1).map(lambda a: Message(s, arg=a))
)


class TestRoundTrip:
    @given(st.one_of(state_messages, arg_messages))
    @settings(max_examples=400, deadline=None)
    def test_every_message_round_trips(self, message):
        frame = encode(message)
        assert decode(frame) == message
        assert decode(list(frame.symbols)) == message

    @given(st.integers(0, N_USED_CODES - 1))
    @settings(max_examples=400, deadline=None)
    def test_codes_round_trip(self, code):
        assert message_to_code(code_to_message(code)) == code

    def test_every_signal_type_encodes(self):
        for signal in SignalType:
            msg = Message(signal, (0.5,) * 9) if signal.carries_state else Message(signal, arg=signal.arg_count - 1)
            assert decode(encode(msg)) == msg

    def test_check_codec_passes(self, rng):
        check_codec(rng, n=500)

    def test_frames_use_only_data_colours(self, rng):
        for _ in range(50):
            assert not encode(random_message(rng)).has_off_rows


class TestErrorDetection:
    def test_every_single_row_error_is_detected_exhaustively(self):
        frames = codes_to_symbols(np.arange(N_USED_CODES))
        for row in range(8):
            for delta in range(1, 6):
                bad = frames.copy()
                bad[:, row] = (bad[:, row] + delta) % 6
                _, status = symbols_to_codes(bad)
                assert (status == Status.CHECK_FAILED).all(), (row, delta)

    def test_two_row_detection_rate_is_80_percent(self):
        assert two_row_detection_rate() == pytest.approx(0.8, abs=1e-12)

    def test_uniform_frames_are_never_messages(self):
        for c in range(6):
            with pytest.raises(DecodeError, match="check symbol failed"):
                decode([c] * 8)


class TestOneFrameAgreesWithTheBatch:
    """`decode` reads one frame in plain integers; `symbols_to_codes` is the batch rule it must follow."""

    @given(st.lists(st.integers(0, 6), min_size=8, max_size=8))
    @settings(max_examples=3000, deadline=None)
    def test_any_frame(self, symbols):
        codes, status = symbols_to_codes(np.array([symbols]))
        try:
            got = message_to_code(decode(LedFrame(tuple(symbols))))
        except DecodeError:
            got = None
        assert got == (int(codes[0]) if status[0] == Status.OK else None)

    def test_frames_near_messages(self, rng):  # random frames almost never pass the check: change real ones
        frames = codes_to_symbols(rng.integers(0, N_CODEWORDS, size=2000))
        rows, values = rng.integers(0, 8, size=2000), rng.integers(0, 7, size=2000)
        frames[np.arange(1000), rows[:1000]] = values[:1000]  # one row changed (or kept) in the first half
        codes, status = symbols_to_codes(frames)
        counts = {s: int((status == s).sum()) for s in (Status.OK, Status.RESERVED, Status.CHECK_FAILED,
                                                        Status.BAD_SYMBOL)}
        assert min(counts.values()) >= 50, counts  # every outcome well represented
        for frame, code, st_ in zip(frames.tolist(), codes.tolist(), status.tolist(), strict=True):
            try:
                got = message_to_code(decode(LedFrame(tuple(frame))))
            except DecodeError:
                got = None
            assert got == (code if st_ == Status.OK else None)


class TestMalformed:
    def test_off_row_rejected(self):
        symbols = list(encode(Message(SignalType.PATROLLING, (0.0,) * 9)).symbols)
        symbols[3] = 6
        with pytest.raises(DecodeError, match="row 3 is off"):
            decode(symbols)

    @pytest.mark.parametrize("symbols, match", [
        ([0] * 7, "has 8 rows, got 7"),
        ([0] * 9, "has 8 rows, got 9"),
        ([0, 0, 0, 0, 0, 0, 0, 7], "row 7: symbol 7 out of range 0..6"),
        ([0, 0, -1, 0, 0, 0, 0, 1], "row 2: symbol -1 out of range"),
        ([0.5] + [0] * 7, "row 0: symbol must be an int"),
    ])
    def test_bad_frames(self, symbols, match):
        with pytest.raises(DecodeError, match=match):
            decode(symbols)

    def test_reserved_code_rejected(self):
        symbols = codes_to_symbols(np.array([N_USED_CODES]))[0].tolist()
        with pytest.raises(DecodeError, match=f"reserved code {N_USED_CODES}"):
            decode(symbols)
        with pytest.raises(DecodeError, match="reserved code"):
            code_to_message(N_CODEWORDS - 1)

    def test_batch_shape_checked(self):
        with pytest.raises(DecodeError, match=r"shape \(N, 8\)"):
            symbols_to_codes(np.zeros((3, 7), dtype=int))

    @pytest.mark.parametrize("codes, match", [
        (np.array([N_CODEWORDS + 5]), f"code {N_CODEWORDS + 5} out of range 0..{N_CODEWORDS - 1}"),
        (np.array([3, -1]), f"code -1 out of range 0..{N_CODEWORDS - 1}"),
        (np.array([5.0]), "codes must be integers, got dtype float64"),
        (np.array([True]), "codes must be integers, got dtype bool"),
    ])
    def test_bad_codes_to_symbols(self, codes, match):
        with pytest.raises(DecodeError, match=match):
            codes_to_symbols(codes)

    def test_codes_to_symbols_scalar_and_1d(self):
        one = codes_to_symbols(5)
        assert one.shape == (8,)
        np.testing.assert_array_equal(codes_to_symbols(np.array([5], dtype=np.uint32)), one[None])
        assert codes_to_symbols(np.array([], dtype=np.int64)).shape == (0, 8)

    @pytest.mark.parametrize("symbols", [np.full((1, 8), 0.9), np.full((1, 8), np.nan)])
    def test_float_symbols_rejected(self, symbols):
        with pytest.raises(DecodeError, match="frame symbols must be integers, got dtype float64"):
            symbols_to_codes(symbols)

    def test_ragged_symbols_rejected(self):
        with pytest.raises(DecodeError, match="frame symbols must be integers of one shape"):
            symbols_to_codes([[1] * 8, [1] * 7])

    def test_empty_batch(self):
        codes, status = symbols_to_codes(np.zeros((0, 8)))
        assert codes.shape == status.shape == (0,)

    @pytest.mark.parametrize("code", [5.9, "5", True, None])
    def test_code_to_message_needs_an_integer(self, code):
        with pytest.raises(DecodeError, match=f"a code must be an integer, got {code!r}"):
            code_to_message(code)
        assert code_to_message(np.int64(5)) == code_to_message(5)

    def test_encode_takes_messages_only(self):
        with pytest.raises(TypeError, match="takes a Message"):
            encode("patrolling")


class TestRandom:
    def test_random_is_seeded(self):
        a = [random_message(np.random.default_rng(3)) for _ in range(3)]
        b = [random_message(np.random.default_rng(3)) for _ in range(3)]
        assert a == b

    @pytest.mark.parametrize("rng", [0, None, np.random.RandomState(0)])
    def test_random_draws_need_a_generator(self, rng):
        with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
            random_message(rng)
        with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
            random_frame(rng)

    @pytest.mark.parametrize("p_off", [float("nan"), -0.1, 2, "0.5"])
    def test_p_off_is_a_probability(self, rng, p_off):
        with pytest.raises(ValueError, match=r"p_off=.* must be a probability in \[0, 1\]"):
            random_frame(rng, p_off=p_off)

    def test_random_frame_off_rows(self, rng):
        frames = [random_frame(rng, p_off=0.5) for _ in range(200)]
        share = np.mean([s == 6 for f in frames for s in f.symbols])
        assert 0.4 < share < 0.6
        assert all(isinstance(f, LedFrame) for f in frames)
