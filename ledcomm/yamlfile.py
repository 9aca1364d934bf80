"""Reading a YAML or JSON file that holds a mapping, with one-line errors naming the file.

Every configuration file ledcomm reads (render presets, episode and agent configurations,
YOLO `data.yaml`) comes through `load_yaml_mapping` (`yaml.safe_load`), and every measured
model file (`channel.json`, `rat_sightings.json`) through `load_json_mapping`, so they fail
the same way.
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from ledcomm.errors import ConfigError, LedcommError


def load_yaml_mapping(path, what: str, *, error: type[LedcommError] = ConfigError, empty_ok: bool = False) -> dict:
    """The mapping a YAML file holds (`yaml.safe_load`: no objects are ever constructed).

    Args:
        path: the file.
        what: what the file is, for messages ("render config", "episode config", ...).
        error: the error class raised.
        empty_ok: an empty file reads as `{}` instead of failing.

    Raises:
        `error`: the file cannot be read, is not valid YAML, or does not hold a mapping.
    """
    def parse(text: str):
        try:
            return yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise _Malformed(_one_line(err)) from None

    return _read_mapping(path, what, error, parse, "valid YAML", "a mapping", empty_ok)


def load_json_mapping(path, what: str, *, error: type[LedcommError] = ConfigError) -> dict:
    """The mapping (JSON object) a JSON file holds.

    Args:
        path: the file.
        what: what the file is, for messages ("channel model", ...).
        error: the error class raised.

    Raises:
        `error`: the file cannot be read, is not valid JSON, or does not hold an object.
    """
    def parse(text: str):
        try:
            return json.loads(text)
        except json.JSONDecodeError as err:
            raise _Malformed(f"{err.msg}, line {err.lineno}") from None

    return _read_mapping(path, what, error, parse, "JSON", "a JSON object")


class _Malformed(Exception):
    """A parser's complaint, as one line."""


def _read_mapping(path, what: str, error: type[LedcommError], parse, language: str, mapping: str,
                  empty_ok: bool = False) -> dict:
    """Read `path` as UTF-8, `parse` it (raising `_Malformed`) and check it holds a mapping (see the callers)."""
    path = Path(path)
    try:
        data = parse(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise error(f"{what} {path}: cannot read ({err.strerror})") from None
    except (UnicodeDecodeError, _Malformed) as err:
        raise error(f"{what} {path}: not {language} ({err})") from None
    if data is None and empty_ok:
        return {}
    if not isinstance(data, dict):
        raise error(f"{what} {path}: must hold {mapping}, got {type(data).__name__}")
    return data


def _one_line(err: yaml.YAMLError) -> str:
    """A YAML error as one line: the problem and where it is (yaml's own text spans several lines)."""
    problem = getattr(err, "problem", None) or getattr(err, "context", None)
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    if problem is None:
        return " ".join(str(err).split())
    return f"{problem} at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else problem
