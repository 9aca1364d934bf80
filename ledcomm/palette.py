"""The LED alphabet: six data colours plus *off*.

Each colour has the value the WS2812B is driven with (RGB order here; the chain's GRB
byte order is applied by `LedFrame.to_led_buffer`) and a reference camera-space colour:
what a camera with neutral white balance records for the LED's halo, before the core
saturates to white. Symbol indices are what every decoder predicts; index 6 (`OFF`) is
also the "not visible" class, because a camera cannot tell an off LED from a hidden one.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class Symbol(IntEnum):
    """One row's symbol. The six data symbols come first; `OFF` is not a data symbol."""

    RED = 0
    GREEN = 1
    BLUE = 2
    YELLOW = 3
    CYAN = 4
    MAGENTA = 5
    OFF = 6


@dataclass(frozen=True)
class Colour:
    """One entry of the palette.

    Attributes:
        symbol: the row symbol this colour stands for.
        name: lower-case English name.
        letter: one-letter code used on the command line (`-` for off).
        drive_rgb: WS2812B drive value at full brightness, RGB, each 0..255.
        camera_rgb: reference colour in camera space (halo hue at nominal exposure), RGB.
    """

    symbol: Symbol
    name: str
    letter: str
    drive_rgb: tuple[int, int, int]
    camera_rgb: tuple[int, int, int]


PALETTE: tuple[Colour, ...] = (
    Colour(Symbol.RED, "red", "r", (255, 0, 0), (235, 40, 30)),
    Colour(Symbol.GREEN, "green", "g", (0, 255, 0), (40, 225, 60)),
    Colour(Symbol.BLUE, "blue", "b", (0, 0, 255), (40, 70, 240)),
    Colour(Symbol.YELLOW, "yellow", "y", (255, 255, 0), (240, 220, 40)),
    Colour(Symbol.CYAN, "cyan", "c", (0, 255, 255), (40, 225, 230)),
    Colour(Symbol.MAGENTA, "magenta", "m", (255, 0, 255), (230, 45, 220)),
    Colour(Symbol.OFF, "off", "-", (0, 0, 0), (20, 20, 20)),
)

N_DATA_SYMBOLS = 6
"""Colours that carry data: red, green, blue, yellow, cyan, magenta."""

N_CLASSES = 7
"""Classes a row decoder predicts: the six data colours plus not visible (= `Symbol.OFF`)."""

NOT_VISIBLE = int(Symbol.OFF)
"""Row label for a row that is off, occluded, dead or under half visible."""

_BY_LETTER = {c.letter: c.symbol for c in PALETTE}


def symbol_from_letter(letter: str) -> Symbol:
    """Return the symbol for a command-line letter (`r g b y c m`, `-` for off).

    Raises:
        ValueError: the letter is not one of the palette's letters.
    """
    if not isinstance(letter, str):
        raise ValueError(f"a colour letter must be a string, got {letter!r}")
    try:
        return _BY_LETTER[letter.strip().lower()]
    except KeyError:
        allowed = " ".join(c.letter for c in PALETTE)
        raise ValueError(f"unknown colour letter {letter!r}; allowed: {allowed}") from None
