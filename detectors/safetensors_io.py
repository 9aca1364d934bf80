"""A torch network's weights as safetensors, one way for every network we ship (decoder, mirror filter):
`state_bytes` writes them (the same bytes for the same tensors, the network's config in the metadata,
so weights and config are replaced together), `load_state` reads them back, `config_inside` their config."""

from __future__ import annotations

import json
from pathlib import Path

from ledcomm.errors import WeightsError


def state_bytes(tensors: dict, metadata: dict[str, str] | None = None) -> bytes:
    """`tensors` (and string `metadata`) as the bytes of a safetensors file, the same bytes for the same input.

    safetensors writes its header's keys in an order that changes from process to process, so
    the same weights would hash differently; the header is written again with sorted keys
    (still 8-byte aligned, as the format pads it).
    """
    from safetensors.torch import save

    raw = save({k: v.detach().cpu().contiguous() for k, v in tensors.items()}, metadata=metadata)
    n = int.from_bytes(raw[:8], "little")
    header = json.dumps(json.loads(raw[8:8 + n]), sort_keys=True, separators=(",", ":")).encode("utf-8")
    header += b" " * (-len(header) % 8)
    return len(header).to_bytes(8, "little") + header + raw[8 + n:]


def load_state(net, path: Path, what: str):
    """Load the tensors of the safetensors file at `path` into `net`; returns `net` in eval mode.

    Args:
        net: a torch module built from the file's config.
        path: the weights file (checked to exist by the caller, which names its config).
        what: how errors name the file, e.g. "decoder weights".

    Raises:
        WeightsError: a truncated or foreign file, missing or unexpected tensors, a tensor
            whose shape is not the one `net` has, integers where `net` has floats (or floats where
            it has integers), or a tensor holding NaN or infinite values.
    """
    from safetensors import SafetensorError
    from safetensors.torch import load

    try:
        state = load(Path(path).read_bytes())
    except (SafetensorError, ValueError, OSError) as err:
        raise WeightsError(f"{what} {path} are truncated or not safetensors: {err}") from None
    expected = net.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise WeightsError(
            f"{what} {path} do not match the network their config describes: {len(missing)} missing tensors "
            f"(e.g. {missing[:2]}), {len(unexpected)} unexpected (e.g. {unexpected[:2]})"
        )
    for name, tensor in state.items():
        if tuple(tensor.shape) != tuple(expected[name].shape):
            raise WeightsError(f"{what} {path}: tensor {name} has shape {tuple(tensor.shape)}, "
                               f"the config needs {tuple(expected[name].shape)}")
        if tensor.is_floating_point() != expected[name].is_floating_point():
            stored, needed = (str(t.dtype).removeprefix("torch.") for t in (tensor, expected[name]))
            raise WeightsError(f"{what} {path}: tensor {name} is stored as {stored}, the network needs {needed} "
                               "(a foreign file?)")
        if tensor.is_floating_point() and not bool(tensor.isfinite().all()):
            raise WeightsError(f"{what} {path}: tensor {name} holds NaN or infinite values (a diverged training?)")
    net.load_state_dict(state)
    return net.eval()


def config_inside(weights: Path, what: str) -> dict | None:
    """The config a `.safetensors` file carries in its metadata (key "config"), or None (none there, or
    not a `.safetensors` file: `.onnx` files and older weights keep theirs in the JSON beside them).

    Args:
        weights: the weights file.
        what: how errors name the file, e.g. "decoder weights".

    Raises:
        WeightsError: a `.safetensors` file that is truncated or not safetensors, or whose config is not a
            JSON object.
    """
    weights = Path(weights)
    if weights.suffix != ".safetensors" or not weights.is_file():
        return None
    from safetensors import SafetensorError, safe_open

    try:
        with safe_open(str(weights), framework="pt") as fh:
            text = (fh.metadata() or {}).get("config")
    except (SafetensorError, OSError, ValueError) as err:
        raise WeightsError(f"{what} {weights} are truncated or not safetensors: {err}") from None
    if text is None:
        return None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise WeightsError(f"{what} {weights}: the config inside is not valid JSON: {err}") from None
    if not isinstance(data, dict):
        raise WeightsError(f"{what} {weights}: the config inside is not a JSON object")
    return data
