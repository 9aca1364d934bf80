"""Tests of ledcomm/message.py: layout arithmetic, validation, JSON."""

import math

import numpy as np
import pytest

from ledcomm import Message, SignalType, StateError
from ledcomm.codec import N_CODEWORDS, N_USED_CODES
from ledcomm.message import STATE_CODES, STATE_SIGNALS, quantise, state_from_mapping

REQUIRED = ["patrolling", "rat_spotted_my_area", "rat_spotted_your_area", "chasing", "encircling", "call_for_help",
            "helping", "robot_nearby", "low_battery", "recharge_granted", "zone_exchange_request",
            "zone_exchange_accept", "grain_anomaly_certain", "grain_anomaly_uncertain", "grain_check_confirm",
            "grain_check_deny", "inactive", "evaluation"]


class TestLayout:
    def test_capacity_arithmetic(self):
        assert N_CODEWORDS == 6**7 == 279_936
        assert STATE_CODES == 3**9 == 19_683
        assert len(STATE_SIGNALS) * STATE_CODES <= N_CODEWORDS
        assert N_CODEWORDS // STATE_CODES == 14
        assert N_USED_CODES <= N_CODEWORDS

    @pytest.mark.parametrize("name", REQUIRED)
    def test_required_signals_exist(self, name):
        assert SignalType.from_name(name).cli_name == name

    def test_evaluated_signals_carry_state(self):
        for name in ["call_for_help", "low_battery", "zone_exchange_request", "grain_anomaly_uncertain"]:
            assert SignalType.from_name(name).carries_state


class TestValidation:
    def test_state_must_be_on_levels(self):
        with pytest.raises(StateError, match=r"state a=0.3: a message carries only the levels"):
            Message(SignalType.PATROLLING, (0.3,) + (0.0,) * 8)

    @pytest.mark.parametrize("value, match", [(math.nan, r"state a=nan: must be in \[0, 1\]"),
                                              (1.5, r"state a=1.5: must be in \[0, 1\]"),
                                              (-0.5, r"must be in \[0, 1\]"),
                                              (10**400, r"state a: must be in \[0, 1\], got an integer too large")])
    def test_state_range(self, value, match):
        with pytest.raises(StateError, match=match):
            Message(SignalType.PATROLLING, (value,) + (0.0,) * 8)

    def test_a_negative_zero_degree_is_zero(self):
        state = Message(SignalType.PATROLLING, (-0.0,) * 9).state
        assert all(math.copysign(1.0, v) == 1.0 for v in state) and str(Message(SignalType.PATROLLING, state))[:14] \
            == "patrolling(a=0"

    def test_state_length(self):
        with pytest.raises(StateError, match="state needs 9 values"):
            Message(SignalType.PATROLLING, (0.0,) * 10)

    @pytest.mark.parametrize("state", [5, "aaaaaaaaa"])
    def test_a_state_that_is_no_sequence_is_named(self, state):
        with pytest.raises(StateError, match="state must be 9 values .* or a mapping, got"):
            Message(SignalType.PATROLLING, state)

    def test_arg_signal_needs_arg_in_range(self):
        with pytest.raises(StateError, match=r"inactive: argument 4 out of range 0..3"):
            Message(SignalType.INACTIVE, arg=4)
        with pytest.raises(StateError, match="needs an integer argument"):
            Message(SignalType.INACTIVE)
        with pytest.raises(StateError, match="carries an argument, not a state"):
            Message(SignalType.INACTIVE, (0.0,) * 9, arg=1)

    def test_state_signal_rejects_arg(self):
        with pytest.raises(StateError, match="carries a state, not an argument"):
            Message(SignalType.CHASING, (0.0,) * 9, arg=1)

    @pytest.mark.parametrize("arg", [np.int64(1), np.uint8(1), np.int32(1)])
    def test_numpy_integer_arg(self, arg):
        msg = Message(SignalType.INACTIVE, arg=arg)
        assert msg.arg == 1 and type(msg.arg) is int
        assert msg == Message(SignalType.INACTIVE, arg=1)

    @pytest.mark.parametrize("arg", [1.0, True, "1"])
    def test_non_integer_arg(self, arg):
        with pytest.raises(StateError, match=r"inactive needs an integer argument in 0..3"):
            Message(SignalType.INACTIVE, arg=arg)

    def test_state_as_mapping(self):
        msg = Message(SignalType.CALL_FOR_HELP, {k: 0.5 for k in "antcdplfh"})
        assert msg.state == (0.5,) * 9
        with pytest.raises(StateError, match="state parameter h is missing"):
            Message(SignalType.CALL_FOR_HELP, {k: 0.5 for k in "antcdplf"})

    def test_unknown_signal(self):
        with pytest.raises(StateError, match="unknown signal 'flying'; allowed: patrolling"):
            SignalType.from_name("flying")

    def test_unknown_parameter(self):
        with pytest.raises(StateError, match="unknown state parameter"):
            state_from_mapping({"zz": 0.5}, default=0.0)

    def test_missing_parameter_without_default(self):
        with pytest.raises(StateError, match="state parameter a is missing"):
            state_from_mapping({})

    @pytest.mark.parametrize("value", ["x", None])
    def test_non_number_names_parameter(self, value):
        with pytest.raises(StateError, match=rf"state a={value!r}: must be a number in \[0, 1\]"):
            state_from_mapping({k: value for k in "antcdplfh"})

    def test_not_a_mapping(self):
        with pytest.raises(StateError, match=r"state mapping: expected \{parameter: value\}, got list"):
            state_from_mapping([0.5] * 9)

    def test_signal_name_must_be_a_string(self):
        with pytest.raises(StateError, match="signal name must be a string, got 3"):
            SignalType.from_name(3)


class TestQuantise:
    @pytest.mark.parametrize("value, level", [(0.0, 0.0), (0.1, 0.0), (0.24, 0.0), (0.25, 0.5), (0.6, 0.5),
                                              (0.75, 1.0), (1.0, 1.0)])
    def test_quantise(self, value, level):
        assert quantise(value) == level

    def test_mapping_quantised_on_request(self):
        assert state_from_mapping({"a": 0.1, "c": 0.9}, default=0.0, quantize=True)[:4] == (0.0, 0.0, 0.0, 1.0)

    def test_default_quantised_too(self):
        assert state_from_mapping({}, default=0.3, quantize=True) == (0.5,) * 9
        assert state_from_mapping({"a": 1.0}, default=0.8, quantize=True) == (1.0,) * 9

    @pytest.mark.parametrize("value, shown", [(2.0, "2.0"), (-1.0, "-1.0"), (math.nan, "nan"), (math.inf, "inf")])
    def test_out_of_range(self, value, shown):
        with pytest.raises(StateError, match=rf"quantise value={shown}: must be in \[0, 1\]"):
            quantise(value)


class TestJson:
    def test_round_trip(self):
        for msg in [Message(SignalType.CALL_FOR_HELP, (0.5,) * 9), Message(SignalType.RAT_SPOTTED_YOUR_AREA, arg=7)]:
            assert Message.from_json(msg.to_json()) == msg

    def test_missing_signal_named(self):
        with pytest.raises(StateError, match="message JSON: missing field 'signal'"):
            Message.from_json({"state": None})

    def test_an_unknown_field_is_named(self):
        """It was dropped: {"arg": 1, "ardg": 3} read as the message of arg 1, the typo unseen."""
        with pytest.raises(StateError, match=r"message JSON: unknown key\(s\) zz; allowed: signal, state, arg"):
            Message.from_json({"signal": "inactive", "arg": 1, "zz": 3})

    @pytest.mark.parametrize("data", ["call_for_help", None, [1, 2]])
    def test_not_a_mapping(self, data):
        with pytest.raises(StateError, match=f"message JSON: expected a mapping, got {type(data).__name__}"):
            Message.from_json(data)


@pytest.mark.parametrize("state", [(True,) * 9, ("0.5",) * 9])  # a string: a test of its own
def test_a_state_of_bools_or_strings_is_refused(state):
    with pytest.raises(StateError, match="state a=.*: must be a number in \\[0, 1\\]"):
        Message(SignalType.CHASING, state)


@pytest.mark.parametrize("signal", [99, None, True, 3.0])
def test_a_signal_that_is_not_one_is_refused_by_name(signal):
    with pytest.raises(StateError, match=f"message signal {signal!r}: give a SignalType"):
        Message(signal, arg=1)
