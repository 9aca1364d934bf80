"""Reading a YAML file that holds a mapping: `yaml.safe_load`, with one-line errors naming the file.

Every configuration file ledcomm reads (render presets, episode and agent configurations,
YOLO `data.yaml`) comes through `load_yaml_mapping`, so they fail the same way.
"""

from __future__ import annotations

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
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise error(f"{what} {path}: not valid YAML ({err})") from None
    if data is None and empty_ok:
        return {}
    if not isinstance(data, dict):
        raise error(f"{what} {path}: must hold a mapping, got {type(data).__name__}")
    return data
