"""Simulated hardware: the firmware interfaces implemented over the 2-D world (and sim_render).

Each backend is a thin view of one robot inside `World2D`: the drive stores wheel
commands for the next physics steps, the tower stores the frame it shows (the lab
renders it or reads it through the channel), the battery, contact sensor and odometry
read the world's arrays, and the clock is the world's simulated time.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from firmware.hardware import Hardware
from ledcomm.frame import LedFrame
from swarm.world import World2D


class SimClock:
    """Simulated time of the world."""

    def __init__(self, world: World2D) -> None:
        self.world = world

    def now(self) -> float:
        return float(self.world.time_s)


class SimDrive:
    """Stores the commanded wheel speeds in the world's command array."""

    def __init__(self, commands: np.ndarray, index: int) -> None:
        self.commands, self.index = commands, index

    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        self.commands[self.index, 0] = left_mps  # two scalar writes: cheaper than a row from a tuple
        self.commands[self.index, 1] = right_mps


class SimTower:
    """Remembers the frame the tower shows (rendered or read through the channel)."""

    def __init__(self, on_show: Callable[[int, LedFrame], None] | None = None, index: int = 0) -> None:
        self.frame: LedFrame | None = None
        self.on_show, self.index = on_show, index

    def show(self, frame: LedFrame) -> None:
        self.frame = frame
        if self.on_show is not None:
            self.on_show(self.index, frame)


class SimBattery:
    """The world's battery model for one robot."""

    def __init__(self, world: World2D, index: int) -> None:
        self.world, self.index = world, index

    def level(self) -> float:
        return float(self.world.battery[self.index])

    def charging(self) -> bool:
        return bool(self.world.charging[self.index])


class SimContact:
    """True while the robot's body touches a wall, grain, robot or rat."""

    def __init__(self, world: World2D, index: int) -> None:
        self.world, self.index = world, index

    def touching(self) -> bool:
        return bool(self.world.contact[self.index])


class SimOdometry:
    """Ground-truth pose (the robot's localisation is not simulated)."""

    def __init__(self, world: World2D, index: int) -> None:
        self.world, self.index = world, index

    def pose(self) -> tuple[float, float, float]:
        x, y = self.world.robot_pos[self.index].tolist()
        return (x, y, float(self.world.robot_yaw[self.index]))


class SimCamera:
    """Renders the robot's camera through a `sim_render` world synced to the 2-D world."""

    def __init__(self, capture: Callable[[int], np.ndarray], index: int) -> None:
        self._capture, self.index = capture, index

    def capture(self) -> np.ndarray:
        return self._capture(self.index)


def sim_hardware(
    world: World2D,
    index: int,
    commands: np.ndarray,
    camera: SimCamera | None = None,
    on_show: Callable[[int, LedFrame], None] | None = None,
) -> Hardware:
    """The simulated devices of robot `index`."""
    return Hardware(
        tower=SimTower(on_show, index),
        drive=SimDrive(commands, index),
        battery=SimBattery(world, index),
        contact=SimContact(world, index),
        clock=SimClock(world),
        odometry=SimOdometry(world, index),
        camera=camera,
    )
