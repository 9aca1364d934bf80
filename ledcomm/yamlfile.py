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
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise error(f"{what} {path}: cannot read ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise error(f"{what} {path}: not valid YAML ({err})") from None
    except yaml.YAMLError as err:
        raise error(f"{what} {path}: not valid YAML ({_one_line(err)})") from None
    if data is None and empty_ok:
        return {}
    if not isinstance(data, dict):
        raise error(f"{what} {path}: must hold a mapping, got {type(data).__name__}")
    return data


def load_json_mapping(path, what: str, *, error: type[LedcommError] = ConfigError) -> dict:
    """The mapping (JSON object) a JSON file holds.

    Args:
        path: the file.
        what: what the file is, for messages ("channel model", ...).
        error: the error class raised.

    Raises:
        `error`: the file cannot be read, is not valid JSON, or does not hold an object.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise error(f"{what} {path}: cannot read ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise error(f"{what} {path}: not JSON ({err})") from None
    except json.JSONDecodeError as err:
        raise error(f"{what} {path}: not JSON ({err.msg}, line {err.lineno})") from None
    if not isinstance(data, dict):
        raise error(f"{what} {path}: must hold a JSON object, got {type(data).__name__}")
    return data


def _one_line(err: yaml.YAMLError) -> str:
    """A YAML error as one line: the problem and where it is (yaml's own text spans several lines)."""
    problem = getattr(err, "problem", None) or getattr(err, "context", None)
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    if problem is None:
        return " ".join(str(err).split())
    return f"{problem} at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else problem
