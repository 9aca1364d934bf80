"""Message ↔ LED frame codec with one check symbol.

A frame is 8 base-6 digits (top row first). Rows 0..6 hold the codeword (row 0 most
significant), row 7 the check symbol `(Σ d_0..d_6 + 1) mod 6`.

* Every single-row error is detected: changing one data digit by δ ≠ 0 (mod 6) changes
  the sum by δ, and changing the check digit breaks the equality directly.
* Two-row errors: undetected exactly when the two changes cancel mod 6, i.e. 5 of the 25
  changes of a pair of rows, so **80.0 %** are detected (measured exhaustively by
  `two_row_detection_rate`, tested). With one base-6 check symbol no code can do better:
  any check that catches every single error is a Latin square on each pair of rows,
  which leaves 5 of 25 double changes with the same check value.
* The `+ 1` makes every uniform frame (all rows one colour, e.g. a saturated white blob
  read as one hue) invalid: 7c + 1 ≢ c (mod 6).
* Frames with an *off* row are never messages.

Layout of the codeword space: see `ledcomm.message`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from enum import IntEnum

import numpy as np

from ledcomm.errors import DecodeError
from ledcomm.frame import N_ROWS, LedFrame, as_frame
from ledcomm.message import (
    ARG_COUNTS,
    STATE_CODES,
    STATE_LEVELS,
    STATE_PARAMS,
    STATE_SIGNALS,
    Message,
    SignalType,
)
from ledcomm.palette import N_DATA_SYMBOLS
from ledcomm.values import check_rng, is_integer, is_real

N_DATA_ROWS = N_ROWS - 1
N_CODEWORDS = N_DATA_SYMBOLS**N_DATA_ROWS
"""Codewords the 7 data rows can hold: 6^7 = 279,936."""

_ARG_SIGNALS: tuple[SignalType, ...] = tuple(ARG_COUNTS)
_ARG_OFFSETS: dict[SignalType, int] = {}
_offset = len(STATE_SIGNALS) * STATE_CODES
for _s in _ARG_SIGNALS:
    _ARG_OFFSETS[_s] = _offset
    _offset += ARG_COUNTS[_s]
N_USED_CODES = _offset
"""Codewords that carry a message; codes from here to `N_CODEWORDS` are reserved."""
if N_USED_CODES > N_CODEWORDS:  # pragma: no cover - a layout error, caught at import
    raise AssertionError("message layout overflows the frame")

_STATE_POS = {s: i for i, s in enumerate(STATE_SIGNALS)}
_WEIGHTS = N_DATA_SYMBOLS ** np.arange(N_DATA_ROWS - 1, -1, -1, dtype=np.int64)
_LEVEL_INDEX = {v: i for i, v in enumerate(STATE_LEVELS)}


class Status(IntEnum):
    """Outcome of decoding one frame in the batch API."""

    OK = 0
    BAD_SYMBOL = 1
    CHECK_FAILED = 2
    RESERVED = 3


def check_symbol(data: np.ndarray) -> np.ndarray:
    """Check symbol(s) for data digits of shape (..., 7): `(Σ d + 1) mod 6`."""
    return (np.asarray(data, dtype=np.int64).sum(axis=-1) + 1) % N_DATA_SYMBOLS


def message_to_code(message: Message) -> int:
    """Index of `message` in the codeword space (0 .. N_USED_CODES-1)."""
    if message.signal.carries_state:
        idx = 0
        for v in message.state:
            idx = idx * len(STATE_LEVELS) + _LEVEL_INDEX[v]
        return _STATE_POS[message.signal] * STATE_CODES + idx
    return _ARG_OFFSETS[message.signal] + message.arg


def code_to_message(code: int) -> Message:
    """Inverse of `message_to_code`.

    Raises:
        DecodeError: the code is not an integer, or lies in the reserved range.
    """
    if not is_integer(code):
        raise DecodeError(f"a code must be an integer, got {code!r}")
    code = int(code)
    if not 0 <= code < N_USED_CODES:
        raise DecodeError(f"reserved code {code} (valid codes are 0..{N_USED_CODES - 1})")
    block, idx = divmod(code, STATE_CODES)
    if block < len(STATE_SIGNALS):
        levels = []
        for _ in STATE_PARAMS:
            idx, digit = divmod(idx, len(STATE_LEVELS))
            levels.append(STATE_LEVELS[digit])
        return Message(STATE_SIGNALS[block], tuple(reversed(levels)))
    for signal in reversed(_ARG_SIGNALS):
        if code >= _ARG_OFFSETS[signal]:
            return Message(signal, arg=code - _ARG_OFFSETS[signal])
    raise AssertionError("unreachable")  # pragma: no cover


def _integers(values, what: str) -> np.ndarray:
    """`values` as an array of an integer dtype (an empty array of any dtype passes).

    Raises:
        DecodeError: floats, bools or other non-integer values.
    """
    try:
        values = np.asarray(values)
    except ValueError:  # ragged nested lists
        raise DecodeError(f"{what} must be integers of one shape, got rows of different lengths") from None
    if values.dtype.kind not in "iu" and values.size:
        raise DecodeError(f"{what} must be integers, got dtype {values.dtype}")
    return values


def codes_to_symbols(codes: np.ndarray) -> np.ndarray:
    """Vectorised: codes, an int or an int array (N,) → frame symbols (8,) or (N, 8) int64, check symbol included.

    Raises:
        DecodeError: a non-integer dtype, or a code outside 0..N_CODEWORDS-1.
    """
    codes = _integers(codes, "codes")
    if codes.size:
        low, high = int(codes.min()), int(codes.max())
        if low < 0 or high >= N_CODEWORDS:
            raise DecodeError(f"code {low if low < 0 else high} out of range 0..{N_CODEWORDS - 1}")
    data = (codes.astype(np.int64)[..., None] // _WEIGHTS) % N_DATA_SYMBOLS
    return np.concatenate([data, check_symbol(data)[..., None]], axis=-1)


def symbols_to_codes(symbols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised decode of frames (N, 8) to codes and a `Status` per frame.

    Returns:
        codes: (N,) int64, -1 where status is not OK.
        status: (N,) int8 of `Status` values.

    Raises:
        DecodeError: not of shape (N, 8), or not an integer dtype.
    """
    symbols = _integers(symbols, "frame symbols")
    if symbols.ndim != 2 or symbols.shape[1] != N_ROWS:
        raise DecodeError(f"frames must have shape (N, {N_ROWS}), got {symbols.shape}")
    symbols = symbols.astype(np.int64)
    status = np.full(len(symbols), Status.OK, dtype=np.int8)
    bad = ((symbols < 0) | (symbols >= N_DATA_SYMBOLS)).any(axis=1)
    clean = np.where(bad[:, None], 0, symbols)
    codes = clean[:, :N_DATA_ROWS] @ _WEIGHTS
    failed = ~bad & (check_symbol(clean[:, :N_DATA_ROWS]) != clean[:, N_DATA_ROWS])
    reserved = ~bad & ~failed & (codes >= N_USED_CODES)
    status[bad] = Status.BAD_SYMBOL
    status[failed] = Status.CHECK_FAILED
    status[reserved] = Status.RESERVED
    return np.where(status == Status.OK, codes, -1), status


def encode(message: Message) -> LedFrame:
    """The LED frame that shows `message`."""
    if not isinstance(message, Message):
        raise TypeError(f"encode takes a Message, got {type(message).__name__}")
    return _encode(message)


@functools.lru_cache(maxsize=4096)
def _encode(message: Message) -> LedFrame:  # both immutable: a robot shows the same few messages again and again
    return LedFrame(tuple(codes_to_symbols(np.array([message_to_code(message)]))[0].tolist()))


def decode(frame: LedFrame | Sequence[int]) -> Message:
    """The message an LED frame shows.

    One frame at a time in plain integers (a robot decodes a handful of towers a tick, where
    numpy's per-call cost would dominate); the same rules as `symbols_to_codes`.

    Args:
        frame: an `LedFrame` or 8 ints (row symbols, top row first).

    Raises:
        DecodeError: wrong length, a symbol out of range, an off row, a failed check, or a
            reserved code.
    """
    frame = as_frame(frame)
    symbols = frame.symbols  # validated: ints in 0..6
    if max(symbols) >= N_DATA_SYMBOLS:
        row = next(i for i, s in enumerate(symbols) if s >= N_DATA_SYMBOLS)
        raise DecodeError(f"row {row} is off / not visible: a message uses data colours only")
    data = symbols[:N_DATA_ROWS]
    if (sum(data) + 1) % N_DATA_SYMBOLS != symbols[N_DATA_ROWS]:
        raise DecodeError(f"check symbol failed for frame {frame.letters}")
    code = 0
    for digit in data:  # row 0 most significant
        code = code * N_DATA_SYMBOLS + digit
    if code >= N_USED_CODES:
        raise DecodeError(f"reserved code {code} (valid codes are 0..{N_USED_CODES - 1})")
    return code_to_message(code)


def random_message(rng: np.random.Generator) -> Message:
    """A message drawn uniformly over all valid codewords.

    Raises:
        TypeError: `rng` is not a `numpy.random.Generator`.
    """
    check_rng(rng)
    return code_to_message(int(rng.integers(N_USED_CODES)))


def random_frame(rng: np.random.Generator, p_off: float = 0.0) -> LedFrame:
    """A raw frame: each row uniform over the 6 data colours, or off with probability `p_off`.

    Raises:
        TypeError: `rng` is not a `numpy.random.Generator`.
        ValueError: `p_off` is not a probability in [0, 1].
    """
    check_rng(rng)
    if not (is_real(p_off) and 0.0 <= p_off <= 1.0):
        raise ValueError(f"p_off={p_off!r} must be a probability in [0, 1]")
    symbols = rng.integers(N_DATA_SYMBOLS, size=N_ROWS)
    symbols[rng.random(N_ROWS) < p_off] = N_DATA_SYMBOLS
    return LedFrame(tuple(int(s) for s in symbols))


def two_row_detection_rate() -> float:
    """Exhaustive share of two-row errors the check detects, over every codeword.

    Because the check is linear mod 6, whether an error pattern is detected does not depend
    on the codeword; this still enumerates all 6^7 codewords × 28 row pairs × 25 changes
    in numpy to measure it rather than assume it.
    """
    frames = codes_to_symbols(np.arange(N_CODEWORDS))
    detected = total = 0
    deltas = np.array([(x, y) for x in range(1, 6) for y in range(1, 6)])
    for i in range(N_ROWS):
        for j in range(i + 1, N_ROWS):
            for dx, dy in deltas:
                bad = frames.copy()
                bad[:, i] = (bad[:, i] + dx) % N_DATA_SYMBOLS
                bad[:, j] = (bad[:, j] + dy) % N_DATA_SYMBOLS
                ok = check_symbol(bad[:, :N_DATA_ROWS]) == bad[:, N_DATA_ROWS]
                detected += int((~ok).sum())
                total += len(bad)
    return detected / total
