"""`LedFrame`: what one LED tower shows — 8 row symbols, top row first.

A row is three WS2812B LEDs 120° apart showing the same colour, so a row reads the same
from any bearing. The chain is daisy-chained top row first: row r drives LEDs 3r..3r+2.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ledcomm.errors import DecodeError
from ledcomm.palette import N_CLASSES, PALETTE, Symbol, symbol_from_letter
from ledcomm.values import is_real

N_ROWS = 8
LEDS_PER_ROW = 3
N_LEDS = N_ROWS * LEDS_PER_ROW

CHANNEL_CURRENT_MA = 20.0
"""WS2812B current per colour channel at drive value 255 (datasheet typical)."""

IDLE_CURRENT_MA = 1.0
"""WS2812B quiescent current per LED, drawn even when dark."""

MAX_TOWER_CURRENT_MA = 1000.0
"""Budget for the whole tower: 24 LEDs may draw at most 1 A."""


@dataclass(frozen=True)
class LedFrame:
    """Eight row symbols, top row first; each 0..5 (a data colour) or 6 (off).

    Attributes:
        symbols: tuple of 8 ints in 0..6, see `ledcomm.palette.Symbol`.
    """

    symbols: tuple[int, ...]

    def __post_init__(self) -> None:
        try:
            symbols = tuple(self.symbols)
        except TypeError:  # an int, None: no sequence of rows
            raise DecodeError(f"an LED frame is {N_ROWS} row symbols, got {self.symbols!r}") from None
        if len(symbols) != N_ROWS:
            raise DecodeError(f"an LED frame has {N_ROWS} rows, got {len(symbols)}")
        if not all(type(s) is int and 0 <= s < N_CLASSES for s in symbols):  # else the common case is done
            for row, s in enumerate(symbols):
                if isinstance(s, bool) or not isinstance(s, (int, np.integer)):
                    raise DecodeError(f"row {row}: symbol must be an int in 0..{N_CLASSES - 1}, got {s!r}")
                if not 0 <= int(s) < N_CLASSES:
                    raise DecodeError(f"row {row}: symbol {int(s)} out of range 0..{N_CLASSES - 1}")
            symbols = tuple(int(s) for s in symbols)
        object.__setattr__(self, "symbols", symbols)

    @classmethod
    def from_letters(cls, text: str) -> LedFrame:
        """Parse `r,g,b,y,c,m,r,g` into a frame (commas, spaces or nothing between the letters).

        Raises:
            DecodeError: wrong number of rows, an empty row (`r,,g` or a trailing comma) or an unknown letter.
        """
        if not isinstance(text, str):
            raise DecodeError(f"frame letters must be a string such as 'r,g,b,y,c,m,r,g', got {text!r}")
        text = text.strip()
        if "," in text or any(c.isspace() for c in text):
            letters = re.split(r"\s*,\s*|\s+", text)
            if "" in letters:
                raise DecodeError(f"frame {text!r}: an empty row (two commas together, or one at an end)")
        else:
            letters = list(text)
        try:
            return cls(tuple(int(symbol_from_letter(x)) for x in letters))
        except ValueError as err:
            raise DecodeError(str(err)) from None

    @property
    def letters(self) -> str:
        """Row letters joined by commas, e.g. `r,g,b,y,c,m,r,g`."""
        return ",".join(PALETTE[s].letter for s in self.symbols)

    @property
    def colour_names(self) -> list[str]:
        """Row colour names, top row first."""
        return [PALETTE[s].name for s in self.symbols]

    def current_ma(self, brightness: float = 1.0) -> float:
        """Current the tower draws showing this frame at `brightness` (0..1), in mA.

        Raises:
            ValueError: brightness is not a number in [0, 1].
        """
        _check_brightness(brightness)
        drive = sum(sum(PALETTE[s].drive_rgb) for s in self.symbols) * LEDS_PER_ROW
        return IDLE_CURRENT_MA * N_LEDS + CHANNEL_CURRENT_MA * brightness * drive / 255.0

    def max_brightness(self) -> float:
        """Highest brightness in [0, 1] at which this frame stays within the 1 A budget."""
        full = self.current_ma(1.0) - IDLE_CURRENT_MA * N_LEDS
        if full <= 0:
            return 1.0
        return min(1.0, (MAX_TOWER_CURRENT_MA - IDLE_CURRENT_MA * N_LEDS) / full)

    def to_led_buffer(self, brightness: float = 1.0) -> bytes:
        """The 72 bytes (24 LEDs × G, R, B) a WS2812B chain takes for this frame.

        Args:
            brightness: requested brightness in [0, 1]; lowered, if needed, so the whole
                tower draws at most `MAX_TOWER_CURRENT_MA`.

        Raises:
            ValueError: brightness is not a number in [0, 1] (NaN included).
        """
        _check_brightness(brightness)
        scale = min(float(brightness), self.max_brightness())
        out = bytearray()
        for s in self.symbols:
            r, g, b = (int(v * scale) for v in PALETTE[s].drive_rgb)
            out += bytes((g, r, b)) * LEDS_PER_ROW
        return bytes(out)

    @property
    def has_off_rows(self) -> bool:
        """True when any row is off (such a frame is never a valid message)."""
        return any(s == Symbol.OFF for s in self.symbols)


def _check_brightness(brightness) -> None:
    if not (is_real(brightness) and 0.0 <= brightness <= 1.0):
        raise ValueError(f"brightness must be a number in [0, 1], got {brightness!r}")


def as_frame(frame: LedFrame | Sequence[int]) -> LedFrame:
    """Accept an `LedFrame` or a sequence of 8 ints and return an `LedFrame`."""
    return frame if isinstance(frame, LedFrame) else LedFrame(frame)
