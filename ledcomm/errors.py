"""The one error hierarchy every ledcomm package raises at its edges.

Each error names what is wrong and, where there is one, the allowed range, so that the
CLI can print it as a one-line message without a traceback.
"""

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path


class LedcommError(Exception):
    """Base of every error ledcomm raises on purpose (user errors and bad input)."""


class DecodeError(LedcommError, ValueError):
    """An LED frame is not a valid message: check failed, bad symbol or reserved code."""


class ConfigError(LedcommError, ValueError):
    """A configuration value, argument or preset is invalid."""


class StateError(LedcommError, ValueError):
    """A fuzzy state or message field is malformed (NaN, out of [0, 1], wrong length, unknown name)."""


class DatasetError(LedcommError):
    """A dataset folder is missing, corrupt, or was made with another configuration."""


class WeightsError(LedcommError):
    """A weights file is missing, truncated, foreign, or does not match its config."""


class OutputError(LedcommError):
    """An output path cannot be written: a file where a folder must be, or the reverse, or no write access."""


@contextmanager
def document_fields(what: str) -> Iterator[None]:
    """Turn a missing key or a malformed value met while reading a JSON document into a `ConfigError`.

    Args:
        what: the document, for messages ("channel model", ...).

    Raises:
        ConfigError: `{what}: missing field 'x'` or `{what}: malformed value (...)`; a
            `ConfigError` raised inside passes unchanged.
    """
    try:
        yield
    except KeyError as err:
        raise ConfigError(f"{what}: missing field {err.args[0]!r}") from None
    except ConfigError:
        raise
    except (TypeError, ValueError, AttributeError) as err:  # e.g. a list where an object belongs
        raise ConfigError(f"{what}: malformed value ({err})") from None


def require_file(path, what: str, error: type[LedcommError] | None = None) -> Path:
    """`path` when it is a file, else `error` (default `WeightsError`): `{what} {path} is a folder` or `not found`."""
    path = Path(path)
    if not path.is_file():
        raise (error or WeightsError)(f"{what} {path} " + ("is a folder" if path.is_dir() else "not found"))
    return path


def require_folder(path, what: str, error: type[LedcommError] | None = None) -> Path:
    """`path` when it is a folder, else `error` (default `DatasetError`): `{what} {path} is a file, not a folder` or
    `not found`."""
    path = Path(path)
    if not path.is_dir():
        raise (error or DatasetError)(f"{what} {path} " + ("is a file, not a folder" if path.exists() else "not found"))
    return path


@contextmanager
def in_file(path) -> Iterator[None]:
    """Name the file in front of an error met while building something from its contents (a config, a
    weights file's config): `{path}: {error}`, the error's type kept; an error that names it already passes."""
    try:
        yield
    except LedcommError as err:
        if str(path) in str(err):
            raise
        raise type(err)(f"{path}: {err}") from None


def reject_unknown(keys: Iterable, allowed: Iterable[str], what: str, error: type[LedcommError] = ConfigError) -> None:
    """Refuse a mapping's keys that are not among `allowed`: a typo in an optional key must not pass as its default.

    Args:
        keys: the keys given (a mapping works).
        allowed: the keys that may be given, in the order the message lists them.
        what: the mapping, for messages ("runtime", "channel model", ...).
        error: the error to raise (`WeightsError` for a weights file's config).

    Raises:
        error: `{what}: unknown key(s) a, b; allowed: x, y, z`.
    """
    allowed = list(allowed)
    unknown = sorted(str(k) for k in set(keys) - set(allowed))
    if unknown:
        raise error(f"{what}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(allowed)}")
