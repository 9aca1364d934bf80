"""ledcomm: the LED signal protocol — palette, frames, messages, codec, channel model.

The protocol modules import nothing else of ours; only `ledcomm.cli` reaches into the
other packages, lazily, inside each command.
"""

from ledcomm.codec import decode, encode, random_frame, random_message
from ledcomm.errors import ConfigError, DatasetError, DecodeError, LedcommError, StateError, WeightsError
from ledcomm.frame import LedFrame
from ledcomm.message import STATE_LEVELS, STATE_PARAMS, Message, SignalType
from ledcomm.palette import N_CLASSES, NOT_VISIBLE, PALETTE, Colour, Symbol

__version__ = "0.1.0"

__all__ = [
    "PALETTE",
    "N_CLASSES",
    "NOT_VISIBLE",
    "STATE_LEVELS",
    "STATE_PARAMS",
    "Colour",
    "ConfigError",
    "DatasetError",
    "DecodeError",
    "LedFrame",
    "LedcommError",
    "Message",
    "SignalType",
    "StateError",
    "Symbol",
    "WeightsError",
    "decode",
    "encode",
    "random_frame",
    "random_message",
]
