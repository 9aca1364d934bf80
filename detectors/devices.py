"""The torch device a trainer runs on, checked before any data is loaded.

`--device` takes `cpu`, `cuda`, `cuda:N`, `N` (a GPU index, ultralytics' spelling) or `mps`; a GPU
that this machine does not have is named here instead of failing inside torch or ultralytics.
"""

from __future__ import annotations

import re

from ledcomm.errors import ConfigError


def torch_device(device: str | None) -> str:
    """`device` checked against this machine (`cpu`, `cuda:N`, `mps`); None: the first GPU when present, else `cpu`.

    Raises:
        ConfigError: an unknown device name, or a GPU this machine does not have.
    """
    import torch

    if device is None:
        return "cuda:0" if torch.cuda.is_available() else "cpu"
    text = str(device).strip().lower()
    if text.isdigit():
        text = f"cuda:{text}"
    if text == "cuda":
        text = "cuda:0"
    if text == "cpu":
        return text
    if re.fullmatch(r"cuda:\d+", text):
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            raise ConfigError(f"--device {device}: no CUDA GPU is available on this machine (use cpu)")
        if int(text.split(":")[1]) >= count:
            raise ConfigError(f"--device {device}: this machine has {count} CUDA GPU(s), numbered from 0")
        return text
    if text == "mps":
        if not torch.backends.mps.is_available():
            raise ConfigError(f"--device {device}: Apple's MPS is not available on this machine (use cpu)")
        return text
    raise ConfigError(f"--device {device!r}: expected cpu, cuda, cuda:N, N (a GPU index) or mps")


def ultralytics_device(device: str | None) -> str:
    """`torch_device` in ultralytics' spelling: `cpu`, `mps` or the GPU index."""
    text = torch_device(device)
    return text.split(":")[1] if text.startswith("cuda:") else text
