"""`check_codec()`: the codec's laws as one function users (and our tests) can run."""

from __future__ import annotations

import numpy as np

from ledcomm.codec import (
    N_CODEWORDS,
    N_USED_CODES,
    Status,
    code_to_message,
    codes_to_symbols,
    decode,
    encode,
    message_to_code,
    symbols_to_codes,
)
from ledcomm.frame import N_ROWS
from ledcomm.palette import N_DATA_SYMBOLS


def check_codec(rng: np.random.Generator | None = None, n: int = 2000) -> None:
    """Check the codec on `n` random codewords plus the edges of every block.

    Checks: encode/decode round trip (scalar and batch APIs agree); every single-row
    change of every checked frame is rejected; reserved codes are rejected.

    Raises:
        AssertionError: a law is broken, with the offending frame in the message.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    codes = np.unique(np.concatenate([rng.integers(N_USED_CODES, size=n), [0, N_USED_CODES - 1]]))
    frames = codes_to_symbols(codes)
    back, status = symbols_to_codes(frames)
    assert (status == Status.OK).all() and (back == codes).all(), "batch round trip failed"
    for code, symbols in zip(codes[:200], frames[:200], strict=True):
        message = code_to_message(int(code))
        frame = encode(message)
        assert list(frame.symbols) == symbols.tolist(), f"scalar and batch encode differ at code {code}"
        assert decode(frame) == message and message_to_code(message) == code, f"round trip failed at {frame}"
    for row in range(N_ROWS):
        for delta in range(1, N_DATA_SYMBOLS):
            bad = frames.copy()
            bad[:, row] = (bad[:, row] + delta) % N_DATA_SYMBOLS
            _, status = symbols_to_codes(bad)
            assert (status == Status.CHECK_FAILED).all(), f"single-row error in row {row} (+{delta}) not detected"
    reserved = codes_to_symbols(np.arange(N_USED_CODES, N_CODEWORDS, 997))
    _, status = symbols_to_codes(reserved)
    assert (status == Status.RESERVED).all(), "a reserved code decoded"
