"""The one door to ultralytics: offline environment first, then the import.

ultralytics reads its environment at import time (settings file, online checks, font
downloads, AMP check models), so every import of it in ledcomm goes through
`import_ultralytics()`, which sets `YOLO_OFFLINE`, `YOLO_AUTOINSTALL`, a project-local
`YOLO_CONFIG_DIR`, the font it would otherwise download, and `sync=False` before the
first import.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from types import ModuleType

_CONFIG_DIR_DEFAULT = Path(__file__).resolve().parent.parent / ".yolo"
_INTEGRATIONS = ("clearml", "comet", "dvc", "mlflow", "raytune", "tensorboard", "wandb")
"""Logging integrations ultralytics would import (and some would phone home); all off."""


def configure_offline(config_dir: Path | None = None) -> Path:
    """Set the environment that keeps ultralytics offline; safe to call many times.

    Args:
        config_dir: where ultralytics keeps its settings; default `<repo>/.yolo` (or
            `$YOLO_CONFIG_DIR` when already set).

    Returns:
        The config folder in use.
    """
    if config_dir is None:
        config_dir = Path(os.environ.get("YOLO_CONFIG_DIR", _CONFIG_DIR_DEFAULT))
    config_dir = Path(config_dir)
    os.environ["YOLO_CONFIG_DIR"] = str(config_dir)
    os.environ["YOLO_OFFLINE"] = "true"
    os.environ["YOLO_AUTOINSTALL"] = "false"
    os.environ.setdefault("YOLO_VERBOSE", "false")
    font_dir = config_dir / "Ultralytics"
    font_dir.mkdir(parents=True, exist_ok=True)
    font = font_dir / "Arial.ttf"
    if not font.exists():
        import matplotlib

        source = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
        tmp = font.with_suffix(".tmp")
        shutil.copyfile(source, tmp)
        os.replace(tmp, font)
    return config_dir


def import_ultralytics() -> ModuleType:
    """Configure the offline environment, import ultralytics, and turn settings sync off.

    Returns:
        The `ultralytics` module.
    """
    configure_offline()
    import ultralytics
    from ultralytics.utils import SETTINGS

    wanted = {
        "sync": False,
        "runs_dir": str(Path(os.environ["YOLO_CONFIG_DIR"]) / "runs"),
        "weights_dir": str(Path(os.environ["YOLO_CONFIG_DIR"]) / "weights"),
        **{name: False for name in _INTEGRATIONS},
    }
    changed = {k: v for k, v in wanted.items() if SETTINGS.get(k) != v}
    if changed:
        SETTINGS.update(changed)
    return ultralytics
