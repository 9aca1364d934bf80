"""Tests of detectors/devices.py: the trainers' --device, checked against this machine."""

import pytest
import torch

from detectors.devices import torch_device, ultralytics_device
from ledcomm.errors import ConfigError


def test_cpu_and_the_default():
    assert torch_device("cpu") == torch_device(" CPU ") == "cpu" == ultralytics_device("cpu")
    assert torch_device(None) == ("cuda:0" if torch.cuda.is_available() else "cpu")


@pytest.mark.parametrize("name", ["tpu", "cuda:x", "gpu0", ""])
def test_unknown_names(name):
    with pytest.raises(ConfigError, match="expected cpu, cuda, cuda:N, N"):
        torch_device(name)


def test_a_gpu_this_machine_lacks():
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    with pytest.raises(ConfigError, match="no CUDA GPU is available" if count == 0 else "CUDA GPU"):
        torch_device(str(count))  # one past the last GPU (the first when there is none)
    if count:
        assert torch_device("0") == "cuda:0" and ultralytics_device("cuda") == "0"
