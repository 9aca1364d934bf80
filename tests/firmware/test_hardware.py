"""Tests for firmware/hardware.py: the device protocols and the Hardware bundle."""

import numpy as np
import pytest

from firmware.hardware import Battery, Camera, Clock, Hardware, LedTower


class _Tower:
    def __init__(self):
        self.frames = []

    def show(self, frame):
        self.frames.append(frame)


class _Drive:
    def set_wheel_speeds(self, left_mps, right_mps):
        self.last = (left_mps, right_mps)


class _Battery:
    def level(self):
        return 0.5

    def charging(self):
        return False


class _Contact:
    def touching(self):
        return False


class _Clock:
    def now(self):
        return 1.0


class _Odometry:
    def pose(self):
        return (0.0, 0.0, 0.0)


class _Camera:
    def capture(self):
        return np.zeros((4, 4, 3), np.uint8)


def parts(**over):
    base = dict(tower=_Tower(), drive=_Drive(), battery=_Battery(), contact=_Contact(), clock=_Clock(),
                odometry=_Odometry())
    base.update(over)
    return base


class TestProtocols:
    def test_structural_checks(self):
        assert isinstance(_Tower(), LedTower) and isinstance(_Battery(), Battery)
        assert isinstance(_Clock(), Clock) and isinstance(_Camera(), Camera)
        assert not isinstance(_Clock(), Battery)


class TestHardware:
    def test_builds(self):
        hw = Hardware(**parts(camera=_Camera()))
        assert hw.camera.capture().shape == (4, 4, 3)

    def test_wrong_device_named(self):
        with pytest.raises(TypeError, match="hardware.battery does not implement Battery"):
            Hardware(**parts(battery=_Clock()))

    def test_wrong_camera(self):
        with pytest.raises(TypeError, match="hardware.camera does not implement Camera"):
            Hardware(**parts(camera=_Clock()))
