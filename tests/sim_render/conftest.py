"""Shared fixtures for sim_render tests: a small world with hand-placed robots."""

from collections.abc import Iterator

import numpy as np
import pytest

from sim_render.config import GEOMETRIES, RenderConfig
from sim_render.world import World


@pytest.fixture(scope="module")
def small_config() -> RenderConfig:
    """A 160x120 config with effects that keep pixels readable."""
    return RenderConfig.from_dict(
        {
            "name": "test",
            "camera": {"width": 160, "height": 120},
            "sensor": {"p_jpeg": 0.0, "p_motion_blur": 0.0, "read_noise": [0.0, 0.0], "shot_noise": [0.0, 0.0]},
        }
    )


@pytest.fixture(scope="module")
def world(small_config: RenderConfig) -> Iterator[World]:
    """Empty arena (no grain), camera robot `robots[0]` at (-1, 0) facing +x, three more robots hidden."""
    w = World(small_config.arena, small_config, np.random.default_rng(0))
    w.place_static(np.random.default_rng(0), n_grain=0)
    for name in ("prototype1", "prototype1", "prototype1", "prototype2"):
        w.add_robot(GEOMETRIES[name])
    w.add_rat()
    yield w
    w.close()


@pytest.fixture()
def scene(world: World) -> World:
    """Reset the shared world: only the camera robot shown, level camera, matte walls."""
    from sim_render.effects import Lighting

    for body in (*world.robots, *world.rats):
        world.hide(body)
    cam = world.robots[0]
    world.set_pose(cam, -1.0, 0.0, 0.0)
    world.set_camera(cam, pitch=0.0, hfov_deg=60.0)
    world.set_lighting(Lighting())
    for r in world.robots:
        world.set_dead_leds(r, np.zeros((8, 3), bool))
    return world
