"""Checks of single values that every package makes: a number, a finite one, an integer (numpy's too, never a bool);
a seeded generator (`check_rng`); and `json_safe`, strict JSON of figures that may be NaN."""

from __future__ import annotations

import math
import numbers


def is_number(value) -> bool:
    """True for a real number (Python or numpy, NaN and inf included; not a bool, not a string)."""
    if type(value) is float or type(value) is int:  # the common cases, without the abstract-class check
        return True
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_real(value) -> bool:
    """True for a finite real number (Python or numpy, not a bool)."""
    if type(value) is float:  # the common case, without the call to is_number
        return math.isfinite(value)
    try:
        return is_number(value) and math.isfinite(value)
    except OverflowError:  # an int too large for a float (10**400): no finite real a robot can use
        return False


def is_integer(value) -> bool:
    """True for an integer (Python or numpy, not a bool)."""
    return type(value) is int or (isinstance(value, numbers.Integral) and not isinstance(value, bool))


def json_safe(value):
    """`value` with every NaN or infinite float (a figure over no crops) replaced by None: strict JSON."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def check_rng(rng) -> None:
    """Refuse a source of random draws that is not a seeded `numpy.random.Generator` (every draw comes from one).

    Raises:
        TypeError: `rng` is something else (None, a seed, a legacy `RandomState`), named.
    """
    import numpy as np

    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), got {type(rng).__name__}")
