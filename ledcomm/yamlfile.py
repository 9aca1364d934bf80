"""Reading a YAML or JSON file that holds a mapping, with one-line errors naming the file.

Every configuration file ledcomm reads (render presets, episode and agent configurations,
YOLO `data.yaml`) comes through `load_yaml_mapping` (PyYAML's safe loader with two changes,
`_Loader`), and every measured model file (`channel.json`, `rat_sightings.json`) through
`load_json_mapping`, so they fail the same way.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

from ledcomm.errors import ConfigError, LedcommError


class _Loader(yaml.SafeLoader):
    """`yaml.SafeLoader` (constructs no objects) that refuses a key given twice in one mapping, where
    PyYAML keeps the last silently, and reads `1e-3` / `1e3` as numbers (YAML 1.2), where YAML 1.1 wants
    `1.0e-3` and reads the short form as a string."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # `<<: *base` merges a mapping whose keys the ones given here may override
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:
                continue  # an unhashable key: the base class names it
            if duplicate:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


_Loader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver(  # 1e3, -2E-4, 1.5e3: a mantissa without a dot or an exponent without a sign
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def load_yaml_mapping(path, what: str, *, error: type[LedcommError] = ConfigError, empty_ok: bool = False) -> dict:
    """The mapping a YAML file holds (`_Loader`: safe, a key twice is an error, `1e-3` is a number).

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
            return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
        except yaml.YAMLError as err:
            raise _Malformed(_one_line(err)) from None
        except (ValueError, RecursionError) as err:
            raise _Malformed(_hostile(err)) from None

    return _read_mapping(path, what, error, parse, "valid YAML", "a mapping", empty_ok)


def load_json_mapping(path, what: str, *, error: type[LedcommError] = ConfigError) -> dict:
    """The mapping (JSON object) a JSON file holds.

    Args:
        path: the file.
        what: what the file is, for messages ("channel model", ...).
        error: the error class raised.

    Raises:
        `error`: the file cannot be read, is not valid JSON (a key twice in one object included: a
            parser would keep the last silently), or does not hold an object.
    """
    def parse(text: str):
        try:
            return json.loads(text, object_pairs_hook=_unique_keys)
        except json.JSONDecodeError as err:
            raise _Malformed(f"{err.msg}, line {err.lineno}") from None
        except (ValueError, RecursionError) as err:  # _unique_keys, or a hostile document
            raise _Malformed(_hostile(err)) from None

    return _read_mapping(path, what, error, parse, "JSON", "a JSON object")


class _Malformed(Exception):
    """A parser's complaint, as one line."""


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    """A JSON object's pairs as a dict, refusing a key given twice (as the YAML loader does)."""
    data: dict = {}
    for key, value in pairs:
        if key in data:
            raise ValueError(f"duplicate key {key!r}")
        data[key] = value
    return data


def _hostile(err: ValueError | RecursionError) -> str:
    """What a parser's ValueError or RecursionError means: nesting too deep, an integer too long (Python's
    4,300-digit limit), or a duplicate key."""
    if isinstance(err, RecursionError):
        return "nested too deeply"
    text = " ".join(str(err).split())
    return "an integer with too many digits" if "digits" in text else text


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
