"""Tests of `ledcomm encode --quantize`: values off the levels are rounded to the nearest one, or refused without it."""

import json

import pytest

from ledcomm.cli import main


def encode(capsys, *argv):
    code = main(["encode", "--signal", "patrolling", "--json", *argv])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code == 0 else None), err


class TestEncodeQuantize:
    def test_rounds_each_value_to_the_nearest_level_ties_up(self, capsys):
        code, data, _ = encode(capsys, "--state", "a=0.3,n=0.8,t=0.25,c=0.75,d=0.1,p=0.74,l=0.24,f=1,h=0",
                               "--quantize")
        assert code == 0
        assert data["message"]["state"] == {"a": 0.5, "n": 1.0, "t": 0.5, "c": 1.0, "d": 0.0, "p": 0.5, "l": 0.0,
                                            "f": 1.0, "h": 0.0}

    def test_the_frame_is_that_of_the_rounded_state(self, capsys):
        _, rounded, _ = encode(capsys, "--state", "a=0.3,n=0.8,c=0.75", "--quantize")
        _, exact, _ = encode(capsys, "--state", "a=0.5,n=1,c=1")
        assert rounded["letters"] == exact["letters"] and rounded["message"] == exact["message"]

    def test_values_on_the_levels_are_unchanged(self, capsys):
        _, with_flag, _ = encode(capsys, "--state", "a=0.5,n=1,t=0", "--quantize")
        _, without, _ = encode(capsys, "--state", "a=0.5,n=1,t=0")
        assert with_flag == without

    def test_without_it_a_value_off_the_levels_is_refused(self, capsys):
        code, _, err = encode(capsys, "--state", "a=0.3")
        assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert "state a=0.3: a message carries only the levels (0.0, 0.5, 1.0); quantise first" in err

    @pytest.mark.parametrize("state, message", [
        ("a=1.2", "state a=1.2: must be in [0, 1]"),
        ("a=-0.1", "state a=-0.1: must be in [0, 1]"),
        ("a=nan", "state a=nan: must be in [0, 1]"),
    ])
    def test_it_rounds_only_values_in_the_unit_interval(self, capsys, state, message):
        code, _, err = encode(capsys, "--state", state, "--quantize")
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_quantize_with_an_argument_signal_is_refused(capsys):
    assert main(["encode", "--signal", "inactive", "--arg", "1", "--quantize"]) == 2
    assert "inactive carries an argument: use --arg, not --quantize" in capsys.readouterr().err
