"""Tests of detectors/safetensors_io.py: the same tensors give the same file bytes, in any process."""

import subprocess
import sys

import torch
from safetensors import safe_open
from safetensors.torch import load

from detectors.safetensors_io import state_bytes

HASH_IN_A_NEW_PROCESS = """
import hashlib, torch
from detectors.safetensors_io import state_bytes
tensors = {"w": torch.arange(6.0).reshape(2, 3), "b": torch.zeros(3, dtype=torch.int64)}
print(hashlib.sha256(state_bytes(tensors, {"format": "f", "arch": "cnn", "seed": "1"})).hexdigest())
"""


def test_the_same_weights_give_the_same_bytes_in_every_process():
    # safetensors itself orders the header's metadata differently from process to process
    hashes = {subprocess.run([sys.executable, "-c", HASH_IN_A_NEW_PROCESS], capture_output=True, text=True,
                             check=True).stdout for _ in range(4)}
    assert len(hashes) == 1


def test_the_file_reads_back(tmp_path):
    tensors = {"w": torch.arange(6.0).reshape(2, 3), "b": torch.zeros(3, dtype=torch.int64)}
    data = state_bytes(tensors, {"format": "f", "arch": "cnn"})
    assert int.from_bytes(data[:8], "little") % 8 == 0  # the tensors stay 8-byte aligned
    back = load(data)
    assert set(back) == {"w", "b"} and torch.equal(back["w"], tensors["w"]) and torch.equal(back["b"], tensors["b"])
    (tmp_path / "x.safetensors").write_bytes(data)
    with safe_open(str(tmp_path / "x.safetensors"), "pt") as fh:
        assert fh.metadata() == {"format": "f", "arch": "cnn"}
