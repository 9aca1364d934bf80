"""Tests for swarm/env.py: the PettingZoo ParallelEnv passes PettingZoo's own checks."""

import re
from dataclasses import replace

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from ledcomm.errors import ConfigError, StateError
from swarm.config import BatteryConfig, EpisodeConfig, Placement, WorldConfig
from swarm.env import ENV_BEHAVIOURS, OBS_SIZE, WarehouseEnv

CFG = EpisodeConfig(world=WorldConfig(robots=3, rats=2), duration_s=15.0)
# robot_1 runs empty in the first frame, robot_0 about 3 s later
DEPLETING = EpisodeConfig(world=WorldConfig(
    robots=2, rats=1, battery=BatteryConfig(runtime_s=1.0),
    placement=Placement(robots=((0.5, 0.5, 0.0), (2.5, 2.5, 0.0)), rats=((1.5, 1.5),), battery=(1.0, 0.01))),
    duration_s=15.0)
BEHAVIOUR_SPACE = r"out of Discrete\(5\) \(0\.\.4: patrol, chase, approach, recharge, stop\)"
WHEELS_SPACE = (r"is not a Box\(-1\.0, 1\.0, \(2,\), float32\) action \(two finite wheel speeds, left and right; "
                r"beyond \[-1, 1\] they are clipped\)")


def first_obs(env, **reset):
    return env.reset(**reset)[0]["robot_0"]


class TestPettingZooChecks:
    @pytest.mark.parametrize("action_type", ["behaviour", "wheels"])
    def test_parallel_api(self, action_type):
        parallel_api_test(WarehouseEnv(CFG, action_type=action_type), num_cycles=60)

    def test_seed_oracle(self):
        parallel_seed_test(lambda: WarehouseEnv(CFG))

    def test_seed_channel_wheels(self):
        parallel_seed_test(lambda: WarehouseEnv(replace(CFG, mode="channel"), action_type="wheels"))

    def test_parallel_api_with_robots_running_empty(self):
        parallel_api_test(WarehouseEnv(DEPLETING, action_type="wheels"), num_cycles=60)


class TestSeeding:
    def test_unseeded_resets_play_fresh_episodes(self):
        env = WarehouseEnv(CFG)
        obs = [first_obs(env) for _ in range(3)]
        assert not np.array_equal(obs[0], obs[1]) and not np.array_equal(obs[1], obs[2])

    def test_first_unseeded_reset_plays_the_config_seed(self):
        assert np.array_equal(first_obs(WarehouseEnv(replace(CFG, seed=5))), first_obs(WarehouseEnv(CFG), seed=5))

    def test_a_seed_is_kept_for_later_unseeded_resets(self):
        a, b, c = WarehouseEnv(CFG), WarehouseEnv(CFG), WarehouseEnv(CFG)
        first_obs(a, seed=7)
        first_obs(b, seed=7)
        first_obs(c, seed=8)
        after_a, after_b, after_c = first_obs(a), first_obs(b), first_obs(c)
        assert np.array_equal(after_a, after_b) and not np.array_equal(after_a, after_c)
        assert not np.array_equal(after_a, first_obs(WarehouseEnv(CFG), seed=7))

    def test_numpy_integer_seed(self):
        assert np.array_equal(first_obs(WarehouseEnv(CFG), seed=np.int64(5)), first_obs(WarehouseEnv(CFG), seed=5))

    @pytest.mark.parametrize("seed", [1.5, "3", True, -1, [1]])
    def test_bad_seed_refused(self, seed):
        with pytest.raises(ConfigError, match=re.escape(f"reset: seed={seed!r} must be an integer >= 0 or None")):
            WarehouseEnv(CFG).reset(seed=seed)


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

    def test_channel_mode_sees_rats_as_an_episode_does(self):
        """The env took the geometric rule while an episode of the same config took the shipped measured table."""
        from swarm.episode import Episode

        cfg = replace(CFG, mode="channel")
        env = WarehouseEnv(cfg)
        env.reset(seed=0)
        assert env.perception.sightings.source == Episode(cfg).perception.sightings.source
        assert not env.perception.sightings.source.startswith("geometric")

    @pytest.mark.parametrize("field", ["sightings_path", "channel_path"])
    def test_channel_mode_refuses_a_missing_table_when_built(self, field, tmp_path):
        with pytest.raises(ConfigError, match="missing.json"):
            WarehouseEnv(replace(CFG, mode="channel", **{field: str(tmp_path / "missing.json")}))

    def test_bad_action_type(self):
        with pytest.raises(ConfigError, match="action_type 'legs' unknown"):
            WarehouseEnv(CFG, action_type="legs")

    def test_render_mode_refused(self):
        with pytest.raises(ConfigError, match="render_mode 'human' unsupported: WarehouseEnv renders nothing"):
            WarehouseEnv(CFG, render_mode="human")

    def test_config_from_a_mapping(self):
        env = WarehouseEnv({"duration_s": 2, "world": {"robots": 2, "rats": 1}})
        assert env.possible_agents == ["robot_0", "robot_1"] and env.max_steps == 8

    def test_config_of_another_type_refused(self):
        with pytest.raises(ConfigError, match="expected an EpisodeConfig, a mapping or None, got str"):
            WarehouseEnv("episode.yaml")


class TestActions:
    @pytest.mark.parametrize("action", [-1, 2.7, 5, "chase", None, [1], True, np.array([1])])
    def test_bad_behaviour_refused_before_anything_moves(self, action):
        env = WarehouseEnv(CFG)
        env.reset(seed=1)
        before = env.world.robot_pos.copy()
        with pytest.raises(ConfigError, match=rf"^robot_1 action .* {BEHAVIOUR_SPACE}$"):
            env.step({"robot_0": 0, "robot_1": action})
        assert env.steps == 0 and np.array_equal(before, env.world.robot_pos) and not env.commands.any()

    @pytest.mark.parametrize("action", [np.int64(4), np.array(4), np.uint8(4)])
    def test_numpy_behaviour(self, action):
        env = WarehouseEnv(CFG)
        env.reset(seed=3)
        env.step({"robot_0": action})
        assert not env.commands[0].any()  # 4: stop

    @pytest.mark.parametrize("action", [[np.nan, 0.0], [np.inf, -np.inf], [1, 2, 3], [1], 5.0, [[0.1, 0.1]],
                                        "ab", None, [True, False], [[0.1], [0.1, 0.2]]])
    def test_bad_wheels_refused(self, action):
        env = WarehouseEnv(CFG, action_type="wheels")
        env.reset(seed=1)
        with pytest.raises(ConfigError, match=rf"^robot_0 action .* {WHEELS_SPACE}$"):
            env.step({"robot_0": action})
        assert env.steps == 0

    @pytest.mark.parametrize("action", [[0.5, -0.25], (0.5, -0.25), np.array([0.5, -0.25]),
                                        np.array([0.5, -0.25], dtype=np.float32)])
    def test_wheels_as_any_sequence(self, action):
        env = WarehouseEnv(CFG, action_type="wheels")
        env.reset(seed=1)
        env.step({"robot_0": action})
        assert env.commands[0] == pytest.approx([0.5 * CFG.world.robot_speed_mps, -0.25 * CFG.world.robot_speed_mps])

    def test_wheels_beyond_the_box_are_clipped(self):
        env = WarehouseEnv(CFG, action_type="wheels")
        env.reset(seed=1)
        env.step({"robot_0": [1.5, -3.0]})
        assert env.commands[0] == pytest.approx([CFG.world.robot_speed_mps, -CFG.world.robot_speed_mps])

    def test_unknown_agents_named(self):
        env = WarehouseEnv(CFG)
        env.reset(seed=1)
        with pytest.raises(ConfigError, match=r"step: actions for robot_9, bogus, not among the agents in play "
                                              r"\(robot_0, robot_1, robot_2\)"):
            env.step({"robot_0": 1, "robot_9": 1, "bogus": 3})

    @pytest.mark.parametrize("actions", [[1, 2], None])
    def test_actions_must_be_a_mapping(self, actions):
        env = WarehouseEnv(CFG)
        env.reset(seed=1)
        with pytest.raises(ConfigError, match=rf"step: actions must be a mapping agent -> action, got "
                                              rf"{type(actions).__name__}"):
            env.step(actions)


class TestEpisodeEnd:
    def test_step_before_reset(self):
        with pytest.raises(StateError, match=r"step: no episode yet; call reset\(\) first"):
            WarehouseEnv(CFG).step({"robot_0": 1})

    def test_step_after_the_end_refused(self):
        env = WarehouseEnv(replace(CFG, duration_s=1.0))
        env.reset(seed=1)
        while env.agents:
            env.step({a: 0 for a in env.agents})
        with pytest.raises(StateError, match=r"step: episode over; call reset\(\)"):
            env.step({})
        assert env.steps == env.max_steps

    def test_robots_that_run_empty_are_terminated_once(self):
        env = WarehouseEnv(DEPLETING, action_type="wheels")
        env.reset(seed=0)
        _, rewards, terms, truncs, _ = env.step({a: [0.0, 0.0] for a in env.agents})
        assert terms == {"robot_0": False, "robot_1": True} and not any(truncs.values())
        assert rewards["robot_1"] == -1.0 and env.agents == ["robot_0"]
        with pytest.raises(ConfigError, match="step: actions for robot_1, not among the agents in play"):
            env.step({"robot_1": [0.0, 0.0]})
        while env.agents:
            _, _, terms, truncs, _ = env.step({"robot_0": [0.0, 0.0]})
            assert set(terms) == {"robot_0"}
        assert terms == {"robot_0": True} and truncs == {"robot_0": False} and env.steps < env.max_steps
        with pytest.raises(StateError, match="episode over"):
            env.step({})
