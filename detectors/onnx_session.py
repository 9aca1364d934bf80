"""ONNX helpers shared by the detector and the decoder: one way to open a CPU session, half-size weights."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ledcomm.atomic import atomic_path
from ledcomm.errors import WeightsError, require_file


def open_session(path: Path, what: str, threads: int | None = None,
                 shapes: tuple[tuple[int, ...], tuple[int, ...]] | None = None):
    """An `onnxruntime.InferenceSession` on the CPU for the model at `path`.

    Args:
        path: the `.onnx` file.
        what: how errors name the model, e.g. "ONNX detector".
        threads: intra-op threads (None: ONNX Runtime's default); inter-op is then 1.
        shapes: (input, output) dimensions after the batch that the model's one input and first
            output must have, as its config says; None: not checked.

    Raises:
        WeightsError: the file is missing, ONNX Runtime cannot load it, or its shapes are not `shapes`
            (another model's file beside this config).
    """
    import onnxruntime as ort

    path = require_file(path, what)
    options = ort.SessionOptions()
    # idle threads sleep instead of spinning: they would take the core from the renderer (or another session)
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    if threads is not None:
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
    try:
        session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as err:  # onnxruntime raises its own untyped errors for bad files
        raise WeightsError(f"{what} {path} cannot be loaded: {str(err).splitlines()[0]}") from None
    if shapes is not None:
        ends = (("input", session.get_inputs(), shapes[0]), ("output", session.get_outputs(), shapes[1]))
        for kind, args, want in ends:
            got = list(args[0].shape) if args else []
            fixed = [d if isinstance(d, int) else None for d in got[1:]]
            if (kind == "input" and len(args) != 1) or len(fixed) != len(want) or any(
                d is not None and d != w for d, w in zip(fixed, want, strict=True)
            ):
                shown = ", ".join("N" if d is None else str(d) for d in [None, *fixed]) if got else "none"
                raise WeightsError(f"{what} {path}: its {kind} is ({shown}), its config asks for "
                                   f"(N, {', '.join(map(str, want))}): not the model of that config")
    return session


def store_weights_half(path: Path) -> None:
    """Rewrite an ONNX model in place with its float weights stored as float16 (half the file).

    Each large float32 initializer becomes a float16 initializer followed by a `Cast` back
    to float32, so the graph still computes in float32 (ONNX Runtime folds the casts when
    it loads the model); only the stored precision drops (relative error ~5e-4). The graph's
    intermediate shape annotations (`value_info`) are dropped too: ONNX Runtime infers shapes when it
    loads the model, and the exporter writes more or fewer of them from one run to the next
    (0.9 MB of the detector's file).
    """
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    model = onnx.load(str(path))
    graph = model.graph
    inits, casts = [], []
    for init in graph.initializer:
        if init.data_type == TensorProto.FLOAT and int(np.prod(init.dims)) >= 64:
            half = numpy_helper.from_array(numpy_helper.to_array(init).astype(np.float16), init.name + "__fp16")
            inits.append(half)
            casts.append(helper.make_node("Cast", [half.name], [init.name], to=TensorProto.FLOAT))
        else:
            inits.append(init)
    del graph.initializer[:]
    graph.initializer.extend(inits)
    del graph.value_info[:]
    nodes = list(graph.node)
    del graph.node[:]
    graph.node.extend(casts + nodes)
    onnx.checker.check_model(model)
    with atomic_path(path, suffix=".tmp.onnx") as tmp:
        onnx.save(model, str(tmp))
