"""Hardware interfaces: the only way the robot runtime touches the world.

The simulator (`swarm.backends`) and, later, the physical robot (WS2812B tower, Pi camera,
serial motor board, message bus) implement these protocols; the runtime does not know
which one it runs on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ledcomm.frame import LedFrame


@runtime_checkable
class Camera(Protocol):
    """The robot's camera."""

    def capture(self) -> np.ndarray:
        """One image: uint8 array (H, W, 3), RGB."""
        ...


@runtime_checkable
class LedTower(Protocol):
    """The 8-row LED tower."""

    def show(self, frame: LedFrame) -> None:
        """Light the tower with `frame` (replaces what it showed)."""
        ...


@runtime_checkable
class Drive(Protocol):
    """Differential drive."""

    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        """Command wheel rim speeds, metres per second (each within ± the top speed)."""
        ...


@runtime_checkable
class Battery(Protocol):
    """Battery gauge."""

    def level(self) -> float:
        """State of charge in [0, 1]."""
        ...

    def charging(self) -> bool:
        """True while the robot sits on a working charger (a full battery there stays full)."""
        ...


@runtime_checkable
class ContactSensor(Protocol):
    """Bumper / touch sensor."""

    def touching(self) -> bool:
        """True while the body touches something (wall, grain, robot, rat)."""
        ...


@runtime_checkable
class Clock(Protocol):
    """Monotonic time source (simulated time in the lab)."""

    def now(self) -> float:
        """Seconds since the robot started."""
        ...


@runtime_checkable
class Odometry(Protocol):
    """Pose estimate in the arena frame (wheel odometry plus markers on the robot)."""

    def pose(self) -> tuple[float, float, float]:
        """(x_m, y_m, yaw_rad), yaw counter-clockwise from +x, in [-π, π]."""
        ...


@dataclass(frozen=True)
class Hardware:
    """One robot's devices. `camera` may be None where perception comes from a stand-in."""

    tower: LedTower
    drive: Drive
    battery: Battery
    contact: ContactSensor
    clock: Clock
    odometry: Odometry
    camera: Camera | None = None

    def __post_init__(self) -> None:
        for name, proto in (
            ("tower", LedTower),
            ("drive", Drive),
            ("battery", Battery),
            ("contact", ContactSensor),
            ("clock", Clock),
            ("odometry", Odometry),
        ):
            if not isinstance(getattr(self, name), proto):
                raise TypeError(f"hardware.{name} does not implement {proto.__name__}")
        if self.camera is not None and not isinstance(self.camera, Camera):
            raise TypeError("hardware.camera does not implement Camera")
