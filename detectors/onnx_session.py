"""One way to open an ONNX Runtime session on the CPU, for every network we run without torch."""

from __future__ import annotations

from pathlib import Path

from ledcomm.errors import WeightsError


def open_session(path: Path, what: str, threads: int | None = None):
    """An `onnxruntime.InferenceSession` on the CPU for the model at `path`.

    Args:
        path: the `.onnx` file.
        what: how errors name the model, e.g. "ONNX detector".
        threads: intra-op threads (None: ONNX Runtime's default); inter-op is then 1.

    Raises:
        WeightsError: the file is missing or ONNX Runtime cannot load it.
    """
    import onnxruntime as ort

    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{what} {path} not found")
    options = ort.SessionOptions()
    if threads is not None:
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as err:  # onnxruntime raises its own untyped errors for bad files
        raise WeightsError(f"{what} {path} cannot be loaded: {str(err).splitlines()[0]}") from None
