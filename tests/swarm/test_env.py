"""Tests for swarm/env.py: the PettingZoo ParallelEnv passes PettingZoo's own checks."""

from dataclasses import replace

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from ledcomm.errors import ConfigError
from swarm.config import EpisodeConfig, WorldConfig
from swarm.env import ENV_BEHAVIOURS, OBS_SIZE, WarehouseEnv

CFG = EpisodeConfig(world=WorldConfig(robots=3, rats=2), duration_s=15.0)


class TestPettingZooChecks:
    @pytest.mark.parametrize("action_type", ["behaviour", "wheels"])
    def test_parallel_api(self, action_type):
        parallel_api_test(WarehouseEnv(CFG, action_type=action_type), num_cycles=60)

    def test_seed_oracle(self):
        parallel_seed_test(lambda: WarehouseEnv(CFG))

    def test_seed_channel_wheels(self):
        parallel_seed_test(lambda: WarehouseEnv(replace(CFG, mode="channel"), action_type="wheels"))


class TestBehaviour:
    def test_spaces(self):
        env = WarehouseEnv(CFG)
        obs, infos = env.reset(seed=1)
        assert env.agents == ["robot_0", "robot_1", "robot_2"]
        assert obs["robot_0"].shape == (OBS_SIZE,) and obs["robot_0"].dtype == np.float32
        assert env.action_space("robot_0").n == len(ENV_BEHAVIOURS)

    def test_chasing_catches_rats_and_rewards_the_team(self):
        env = WarehouseEnv(replace(CFG, duration_s=60.0))
        env.reset(seed=2)
        total, steps = 0.0, 0
        while env.agents:
            _, rewards, terms, truncs, _ = env.step({a: ENV_BEHAVIOURS.index("chase") for a in env.agents})
            total += rewards["robot_0"]
            steps += 1
        assert total >= 1.0  # at least one rat neutralised by chasing
        assert all(terms.values()) or all(truncs.values())

    def test_stop_does_nothing(self):
        env = WarehouseEnv(CFG)
        env.reset(seed=3)
        before = env.world.robot_pos.copy()
        env.step({a: ENV_BEHAVIOURS.index("stop") for a in env.agents})
        assert np.allclose(before, env.world.robot_pos, atol=0.02)

    def test_camera_mode_refused(self):
        with pytest.raises(ConfigError, match="supports mode oracle or channel"):
            WarehouseEnv(replace(CFG, mode="camera"))

    def test_bad_action_type(self):
        with pytest.raises(ConfigError, match="action_type 'legs' unknown"):
            WarehouseEnv(CFG, action_type="legs")
