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
from ledcomm.values import is_real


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
        if not is_real(self.bearing_rad) or not -math.pi <= self.bearing_rad <= math.pi:
            raise StateError(f"grain reading bearing_rad {self.bearing_rad!r} out of [-pi, pi]")
        if not is_real(self.distance_m) or self.distance_m < 0:
            raise StateError(f"grain reading distance_m {self.distance_m!r} must be finite and >= 0")
        if not is_real(self.anomaly) or not 0.0 <= self.anomaly <= 1.0:
            raise StateError(f"grain reading anomaly {self.anomaly!r} out of [0, 1]")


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

    def __post_init__(self) -> None:
        for name, kind in (("observations", Observation), ("grain", GrainReading)):
            items = getattr(self, name)
            if type(items) is not tuple:  # a list is taken as its tuple; anything else is no percept
                if not isinstance(items, (list, tuple)):
                    raise StateError(f"percept {name} must be a tuple of {kind.__name__}, got {type(items).__name__}")
                items = tuple(items)
                object.__setattr__(self, name, items)
            if not all(type(o) is kind for o in items) and not all(isinstance(o, kind) for o in items):
                bad = next(o for o in items if not isinstance(o, kind))
                raise StateError(f"percept {name} must hold {kind.__name__}s, got a {type(bad).__name__}")
        if type(self.neutralised) is not bool:  # "no" would count as a catch every tick
            raise StateError(f"percept neutralised must be True or False, got {self.neutralised!r}")

    def of_kind(self, kind: str) -> list[Observation]:
        """Observations of one kind (robot, rat, grain, charger), nearest first."""
        return sorted((o for o in self.observations if o.kind == kind), key=lambda o: o.distance_m)
