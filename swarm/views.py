"""Where each robot's camera looks, frame by frame, and what it remembers of the other directions.

A robot's camera sees `swarm.scene.HFOV_DEG` (60°) at a time on a turret. While a robot
patrols, the turret steps through `TURRET_DEG` (4 × 60° = 240°), one direction a frame;
during the behaviours in `FORWARD` it looks straight ahead. What the other turret
directions saw stays in the robot's percept for `MEMORY_S`, so a patrolling robot's
percept covers its ~240° view; looking ahead clears that memory. `camera` mode renders
these views; `channel` mode tests the same views geometrically, so both modes see the
warehouse on the same schedule.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import chain

TURRET_DEG: tuple[float, ...] = (-90.0, -30.0, 30.0, 90.0)
"""Turret offsets a patrolling robot cycles through: 4 × 60° = 240°."""
_TURRET_RAD = tuple(math.radians(a) for a in TURRET_DEG)

MEMORY_S = 1.05
"""Observations from other turret directions are kept this long, seconds."""

FORWARD = frozenset({"chase", "encircle", "help", "verify_grain", "search", "recharge"})
"""Behaviours during which the turret looks straight ahead."""


class ViewSchedule:
    """The turret directions of every robot's camera, and each robot's memory of recent views.

    Args:
        robots: number of robots.
    """

    def __init__(self, robots: int) -> None:
        self.step = 0
        self.memory: list[dict[float, tuple[float, tuple]]] = [{} for _ in range(robots)]

    def turrets(self, behaviours: Sequence[str]) -> list[float]:
        """This frame's turret angle of each robot, radians (0: straight ahead); advances the schedule."""
        out = [0.0 if b in FORWARD else _TURRET_RAD[(self.step + i) % len(_TURRET_RAD)]
               for i, b in enumerate(behaviours)]
        self.step += 1
        return out

    def remember(self, robot: int, turret: float, now: float, observations: Sequence) -> tuple:
        """Store what `robot` saw at `turret` (bearings already in the robot's frame) at time `now`.

        Returns:
            every observation the robot still remembers, by turret direction: this view's and
            those of other directions seen within `MEMORY_S` (none after a look straight ahead).
        """
        mem = self.memory[robot]
        if turret == 0.0:
            mem.clear()
        view = mem[turret] = (now, tuple(observations))
        if len(mem) == 1:  # looking ahead, or the first view: nothing older to drop or to add
            return view[1]
        for key in [k for k, (t, _) in mem.items() if now - t > MEMORY_S]:
            del mem[key]
        return tuple(chain.from_iterable(seen for _, (_, seen) in sorted(mem.items())))
