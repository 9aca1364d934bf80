"""`Percept`: everything one robot perceived at one camera tick.

Robots, rats, grain and chargers come as `detectors.types.Observation`s (from the camera
pipeline or a mode's stand-in). Grain colour is read separately as `GrainReading`s: the
detector finds grain stacks, this says how anomalous their colour looks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from detectors.types import Observation
from ledcomm.errors import StateError


@dataclass(frozen=True)
class GrainReading:
    """How one grain stack's colour looks from the robot.

    Attributes:
        bearing_rad: angle from the optical axis, positive to the left, in [-π, π].
        distance_m: distance to the stack's surface, metres, finite and >= 0.
        anomaly: 0 = looks normal, 1 = certainly discoloured, 0.5 = cannot tell; in [0, 1].
    """

    bearing_rad: float
    distance_m: float
    anomaly: float

    def __post_init__(self) -> None:
        if math.isnan(self.bearing_rad) or not -math.pi <= self.bearing_rad <= math.pi:
            raise StateError(f"grain reading bearing_rad {self.bearing_rad} out of [-pi, pi]")
        if not math.isfinite(self.distance_m) or self.distance_m < 0:
            raise StateError(f"grain reading distance_m {self.distance_m} must be finite and >= 0")
        if math.isnan(self.anomaly) or not 0.0 <= self.anomaly <= 1.0:
            raise StateError(f"grain reading anomaly {self.anomaly} out of [0, 1]")


@dataclass(frozen=True)
class Percept:
    """One camera tick's perception.

    Attributes:
        observations: things in view.
        grain: colour readings of grain stacks in view.
        neutralised: True when a rat this robot held was neutralised since the last tick
            (the "inactive" event of parameter e).
    """

    observations: tuple[Observation, ...] = ()
    grain: tuple[GrainReading, ...] = ()
    neutralised: bool = False

    def of_kind(self, kind: str) -> list[Observation]:
        """Observations of one kind (robot, rat, grain, charger), nearest first."""
        return sorted((o for o in self.observations if o.kind == kind), key=lambda o: o.distance_m)
