"""Tests of ledcomm/frame.py and ledcomm/palette.py: LED buffer, current cap, letters."""

import pytest

from ledcomm import PALETTE, DecodeError, LedFrame, Symbol
from ledcomm.frame import IDLE_CURRENT_MA, MAX_TOWER_CURRENT_MA, N_LEDS


class TestPalette:
    def test_six_data_colours_plus_off(self):
        assert [c.name for c in PALETTE] == ["red", "green", "blue", "yellow", "cyan", "magenta", "off"]
        assert all(PALETTE[s].symbol == s for s in Symbol)
        assert len({c.letter for c in PALETTE}) == 7


class TestLedBuffer:
    def test_grb_order_and_rows(self):
        frame = LedFrame((0, 1, 2, 3, 4, 5, 6, 0))
        buf = frame.to_led_buffer(1.0)
        assert len(buf) == 72
        leds = [tuple(buf[i:i + 3]) for i in range(0, 72, 3)]
        assert leds[0] == leds[1] == leds[2] == (0, 255, 0)  # red as G, R, B
        assert leds[3] == (255, 0, 0)  # green
        assert leds[6] == (0, 0, 255)  # blue
        assert leds[18] == (0, 0, 0)  # off

    def test_brightness_scales(self):
        buf = LedFrame((0,) * 8).to_led_buffer(0.5)
        assert buf[1] == 127 and buf[0] == 0

    def test_current_capped_at_one_amp(self):
        for symbols in [(3,) * 8, (4,) * 8, (5,) * 8, (0,) * 8]:
            frame = LedFrame(symbols)
            buf = frame.to_led_buffer(1.0)
            drawn = IDLE_CURRENT_MA * N_LEDS + sum(v / 255 * 20.0 for v in buf)
            assert drawn <= MAX_TOWER_CURRENT_MA + 1e-6

    def test_cap_engages_when_budget_is_smaller(self, monkeypatch):
        import ledcomm.frame as frame_module

        monkeypatch.setattr(frame_module, "MAX_TOWER_CURRENT_MA", 500.0)
        frame = LedFrame((3,) * 8)
        assert frame.max_brightness() < 0.6
        assert frame.current_ma(frame.max_brightness()) == pytest.approx(500.0)

    @pytest.mark.parametrize("value", [-0.1, 1.1, float("nan"), True, "1"])
    def test_brightness_range(self, value):
        with pytest.raises(ValueError, match=r"brightness must be a number in \[0, 1\]"):
            LedFrame((0,) * 8).to_led_buffer(value)
        with pytest.raises(ValueError, match=r"brightness must be a number in \[0, 1\]"):  # -5 drew -3276 mA
            LedFrame((0,) * 8).current_ma(value)


class TestLetters:
    def test_parse_with_and_without_commas(self):
        assert LedFrame.from_letters("r,g,b,y,c,m,-,r") == LedFrame.from_letters("rgbycm-r")
        assert LedFrame.from_letters("r,g,b,y,c,m,-,r").symbols == (0, 1, 2, 3, 4, 5, 6, 0)
        assert LedFrame((0, 1, 2, 3, 4, 5, 6, 0)).letters == "r,g,b,y,c,m,-,r"

    def test_unknown_letter(self):
        with pytest.raises(DecodeError, match="unknown colour letter 'x'"):
            LedFrame.from_letters("r,g,b,y,c,m,x,r")

    def test_a_letter_that_is_no_string_is_named(self):
        from ledcomm.palette import symbol_from_letter

        with pytest.raises(ValueError, match="a colour letter must be a string, got 1"):
            symbol_from_letter(1)


@pytest.mark.parametrize("text", ["g y g r r r y y", "g, y, g, r, r, r, y, y", "gygrrryy", " g,y,g,r,r,r,y,y "])
def test_letters_may_be_spaced_commaed_or_packed(text):
    assert LedFrame.from_letters(text).letters == "g,y,g,r,r,r,y,y"


@pytest.mark.parametrize("text", ["g,y,g,r,r,r,y,y,", "g,,y,g,r,r,r,y"])
def test_an_empty_row_is_named(text):
    with pytest.raises(DecodeError, match="an empty row"):
        LedFrame.from_letters(text)


@pytest.mark.parametrize("rows", [5, None, 2.5])
def test_a_frame_of_no_rows_is_a_decode_error(rows):
    """An int or None used to give Python's own "object is not iterable"."""
    from ledcomm.codec import decode

    with pytest.raises(DecodeError, match=r"an LED frame is 8 row symbols, got "):
        LedFrame(rows)
    with pytest.raises(DecodeError, match=r"an LED frame is 8 row symbols, got "):
        decode(rows)


def test_letters_must_be_a_string():
    with pytest.raises(DecodeError, match=r"frame letters must be a string such as 'r,g,b,y,c,m,r,g', got 5"):
        LedFrame.from_letters(5)
