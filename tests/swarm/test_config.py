"""Tests for swarm/config.py: every invalid value fails before an episode starts, naming the field."""

import os

import pytest

from firmware.config import RuntimeConfig
from ledcomm.errors import ConfigError
from swarm.config import (
    Anomaly,
    BatteryConfig,
    EpisodeConfig,
    Placement,
    RatConfig,
    WorldConfig,
    with_overrides,
)


class TestWorldConfig:
    def test_source_model_defaults(self):
        w = WorldConfig()
        assert (w.robots, w.rats, w.width_m, w.robot_speed_mps, w.rat.speed_mps) == (5, 4, 3.0, 0.25, 0.15)
        assert (w.catch_m, w.catch_s, w.catch_pair_s) == (0.25, 2.0, 1.0)

    def test_ten_robots_get_a_bigger_arena(self):
        assert WorldConfig(robots=10).width_m == 4.0

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"robots": 0}, r"world.robots=0 out of range \[1, 64\]"),
            ({"rats": -1}, r"world.rats=-1 out of range"),
            ({"catch_pair_s": 3.0}, r"world.catch_pair_s=3.0 out of range \[0.0, 2.0\]"),
            ({"fov_deg": 400}, r"world.fov_deg=400 out of range"),
            ({"rat_near_m": 2.0}, r"world.rat_near_m=2.0 out of range \[0.0, 1.5\)"),
            ({"rat_near_m": 1.5}, r"world.rat_near_m=1.5 out of range \[0.0, 1.5\)"),  # no band for the sightings
            ({"grain_radius_m": (0.3, 0.1)}, r"world.grain_radius_m=\(0.3, 0.1\): low must be <= high"),
            ({"anomalies": (Anomaly(1.0, 7, "certain"),)}, r"anomaly.grain=7 out of range 0..2"),
            ({"chargers": 2.0}, r"world.chargers must be an integer, got 2.0"),  # the world slices by it
            ({"grain_stacks": 2.5}, r"world.grain_stacks must be an integer, got 2.5"),
            ({"battery": None}, r"world.battery must be a BatteryConfig, got NoneType"),
            ({"rat": {"speed_mps": 1}}, r"world.rat must be a RatConfig, got dict"),
            ({"placement": {}}, r"world.placement must be a Placement or None, got dict"),
            ({"anomalies": (1,)}, r"world.anomalies\[0\] must be an Anomaly, got int"),
            ({"anomalies": Anomaly(1.0, 0, "certain")}, r"world.anomalies must be a sequence of Anomaly, got Anomaly"),
        ],
    )
    def test_bad_values(self, kwargs, message):
        with pytest.raises(ConfigError, match=message):
            WorldConfig(**kwargs)

    def test_placement_counts(self):
        with pytest.raises(ConfigError, match="placement.robots has 1 poses for world.robots=2"):
            WorldConfig(robots=2, rats=0, placement=Placement(robots=((1, 1, 0),)))

    def test_placement_outside(self):
        with pytest.raises(ConfigError, match=r"placement.rats: \(9, 1\) lies outside the arena"):
            WorldConfig(robots=1, rats=1, placement=Placement(robots=((1, 1, 0),), rats=((9, 1),)))


    @pytest.mark.parametrize(("placement", "message"), [
        ({"robots": ((1, 1),)}, r"placement.robots\[0\]=\(1, 1\): expected \(x, y, yaw\)"),
        ({"robots": ((1, 1, float("nan")),)}, r"placement.robots\[0\]\[2\]=nan out of range"),
        ({"robots": ((1, 1, 0),), "grain": ((1, 2),)}, r"placement.grain\[0\]=\(1, 2\): expected \(x, y, radius\)"),
        ({"robots": ((1, 1, 0),), "grain": ((1, 2, -0.2),)}, r"placement.grain\[0\] radius=-0.2 out of range"),
        ({"robots": ((1, 1, 0),), "zones": (0.5,)}, r"placement.zones\[0\]=0.5 must be a zone id"),
        ({"robots": ((1, 1, 0),), "zones": (5,)}, r"placement.zones\[0\]=5: the arena has zones 0..0"),
        ({"robots": ((1, 1, 0),), "zones": 0}, r"placement.zones=0: expected a list, one value per robot"),
    ])
    def test_placement_entries(self, placement, message):
        with pytest.raises(ConfigError, match=message):
            WorldConfig(robots=1, rats=0, placement=Placement(**placement))

    def test_a_random_layout_needs_room(self):
        with pytest.raises(ConfigError, match=r"12 robots in a 1 x 1 m arena get patrol zones 0.25 m across"):
            WorldConfig(robots=12, width_m=1.0, height_m=1.0)
        with pytest.raises(ConfigError, match=r"grain stacks of radius up to 0.2 m need an arena wider than 1.4 m"):
            WorldConfig(robots=1, width_m=1.0, height_m=1.0)
        assert WorldConfig(robots=1, width_m=1.0, height_m=1.0, grain_stacks=0).width_m == 1.0
        assert WorldConfig(robots=64).width_m == 4.0  # the largest swarm still fits its default arena


class TestParts:
    def test_rat(self):
        with pytest.raises(ConfigError, match="rats.speed_mps=-1 out of range"):
            RatConfig(speed_mps=-1)

    def test_battery(self):
        with pytest.raises(ConfigError, match=r"battery.initial=\(0.9, 0.1\): low must be <= high"):
            BatteryConfig(initial=(0.9, 0.1))

    @pytest.mark.parametrize(("make", "message"), [
        (lambda: RatConfig(seek_grain="no"), r"rats.seek_grain='no' must be true or false"),
        (lambda: BatteryConfig(initial=0.5), r"battery.initial=0.5 must be \[low, high\]"),
        (lambda: WorldConfig(grain_radius_m=0.1), r"world.grain_radius_m=0.1 must be \[low, high\]"),
        (lambda: Anomaly(1.0, 1.5, "certain"), r"anomaly.grain=1.5 must be a stack index"),
        (lambda: Anomaly(1.0, True, "certain"), r"anomaly.grain=True must be a stack index"),
        (lambda: EpisodeConfig(channel_path=5), r"episode.channel_path=5 must be a path \(a non-empty string\)"),
        (lambda: EpisodeConfig(sightings_path=" "), r"episode.sightings_path=' ' must be a path"),  # not "shipped"
        (lambda: Placement(robots=None), r"placement.robots=None: expected a list of \(x, y, yaw\)"),
        (lambda: Placement(robots=((1, 1, 0),), rats=3), r"placement.rats=3: expected a list of \(x, y\)"),
        (lambda: Placement(robots=(), grain=None), r"placement.grain=None: expected a list of \(x, y, radius\)"),
    ])
    def test_values_of_the_wrong_type(self, make, message):
        with pytest.raises(ConfigError, match=message):
            make()

    def test_configs_keep_tuples_not_the_callers_lists(self):
        """Frozen and checked: the caller's lists are copied to tuples, so a config hashes and a list changed
        afterwards (to NaN here) changes nothing."""
        robots = [[1.0, 1.0, 0.0]]
        battery, grain_radius, resolution = [0.5, 0.9], [0.1, 0.2], [64, 48]
        world = WorldConfig(robots=1, rats=0, placement=Placement(robots=robots, battery=[0.8]),
                            battery=BatteryConfig(initial=battery), grain_radius_m=grain_radius)
        episode = EpisodeConfig(world=world, resolution=resolution)
        hash(episode)
        robots[0][0] = battery[0] = grain_radius[0] = resolution[0] = float("nan")
        assert world.placement.robots == ((1.0, 1.0, 0.0),) and world.placement.battery == (0.8,)
        assert world.battery.initial == (0.5, 0.9) and world.grain_radius_m == (0.1, 0.2)
        assert episode.resolution == (64, 48)

    def test_anomaly_kind(self):
        with pytest.raises(ConfigError, match="anomaly.kind='mouldy' unknown; allowed: certain, subtle, false_alarm"):
            Anomaly(1.0, 0, "mouldy")


class TestEpisodeConfig:
    def test_sections_of_the_wrong_kind_are_named(self):
        from swarm.episode import run_episode

        with pytest.raises(ConfigError, match=r"episode.world must be a WorldConfig, got dict"):
            EpisodeConfig(world={})
        with pytest.raises(ConfigError, match=r"episode.runtime must be a RuntimeConfig, got NoneType"):
            EpisodeConfig(runtime=None)
        with pytest.raises(TypeError, match=r"an episode runs an EpisodeConfig, got dict"):
            run_episode({})
        assert WorldConfig(anomalies=[Anomaly(1.0, 0, "certain")]).anomalies == (Anomaly(1.0, 0, "certain"),)

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"mode": "dream"}, "episode.mode='dream' unknown; allowed: camera, channel, oracle"),
            ({"policy": "lazy"}, "episode.policy='lazy' unknown; allowed: egoistic, empathetic"),
            ({"seed": -3}, "episode.seed=-3 must be an integer >= 0"),
            ({"duration_s": 0}, r"episode.duration_s=0 out of range"),
            ({"camera_hz": 3.0}, "a camera frame must span a whole number of physics steps"),
            ({"resolution": (8, 240)}, r"episode.resolution\[0\]=8 out of range"),
            ({"render_workers": -1}, r"episode.render_workers=-1 out of range"),
            ({"render_workers": 2.5}, r"episode.render_workers=2.5 must be an integer or null"),
            ({"duration_s": 0.1}, r"episode.duration_s=0.1 is shorter than one camera frame \(0.25 s at camera_hz 4\)"),
            ({"camera_hz": 0.1, "duration_s": 60.0}, r"episode.camera_hz=0.1: its control period \(10 s\) must be "
             r"shorter than runtime.clock_jump_s=10"),
            ({"physics_dt_s": 0.25, "camera_hz": 4.0}, r"episode.physics_dt_s=0.25: at top speed a body moves 0.0625 m "
             r"a step, more than half the smallest radius \(0.05 m\)"),
            ({"stop_at_goal": "maybe"}, "episode.stop_at_goal='maybe' must be a bool"),
            ({"name": 5}, "episode.name=5 must be a str"),
            ({"resolution": "320x240"}, r"episode.resolution='320x240' must be \[width, height\] in pixels"),
            ({"resolution": (320.0, 240)}, r"must be \[width, height\] in pixels"),
            ({"mode": "camera", "world": WorldConfig(robots=16)}, "camera mode renders at most 15 robots, got 16"),
            ({"mode": "camera", "world": WorldConfig(rats=9)}, "camera mode renders at most 8 rats, got 9"),
        ],
    )
    def test_bad_values(self, kwargs, message):
        with pytest.raises(ConfigError, match=message):
            EpisodeConfig(**kwargs)

    def test_frame_timing(self):
        c = EpisodeConfig(camera_hz=4.0, physics_dt_s=0.05)
        assert c.steps_per_frame == 5 and c.frame_dt_s == pytest.approx(0.25)

    def test_render_workers_resolved_for_the_machine(self, monkeypatch):
        import swarm.config

        assert 1 <= swarm.config.available_cores() <= (os.cpu_count() or 1)
        assert EpisodeConfig(render_workers=3).workers == 3
        monkeypatch.setattr(swarm.config, "available_cores", lambda: 16)
        assert EpisodeConfig(world=WorldConfig(robots=10)).workers == 8  # capped
        assert EpisodeConfig(world=WorldConfig(robots=5)).workers == 5  # no idle worker
        assert EpisodeConfig(world=WorldConfig(robots=1)).workers == 0  # one view a frame: no hand-over
        monkeypatch.setattr(swarm.config, "available_cores", lambda: 1)
        assert EpisodeConfig(world=WorldConfig(robots=10)).workers == 0

    def test_an_episode_runs_whole_frames_within_its_duration(self):
        assert EpisodeConfig(duration_s=180.0).frames == 720
        assert EpisodeConfig(duration_s=0.4).frames == 1  # at most 0.4 s: one 0.25 s frame, not two
        assert EpisodeConfig(duration_s=0.3, camera_hz=10.0).frames == 3  # 0.3 / 0.1 is 2.999... in floats
        with pytest.raises(ConfigError, match="shorter than one camera frame"):
            EpisodeConfig(duration_s=0.2)

    def test_runtime_follows_world(self):
        c = EpisodeConfig(world=WorldConfig(robot_speed_mps=0.2, catch_m=0.3), runtime=RuntimeConfig())
        assert (c.runtime.max_speed_mps, c.runtime.catch_m) == (0.2, 0.3)

    def test_runtime_values_the_world_sets_are_not_dropped(self, tmp_path):
        from swarm.config import load_episode_config

        path = tmp_path / "episode.yaml"
        path.write_text("runtime: {max_speed_mps: 3}\n")
        with pytest.raises(ConfigError, match=r"episode.yaml: runtime.max_speed_mps=3: .* from world.robot_speed_mps "
                                              r"\(0.25\); set that instead"):  # the file is named first
            load_episode_config(path)
        path.write_text("world: {catch_m: 0.3}\nruntime: {catch_m: 0.3}\n")  # the same value is no conflict
        assert load_episode_config(path).runtime.catch_m == 0.3

    def test_overrides(self):
        c = with_overrides(EpisodeConfig(), robots=10, rats=4, mode="channel", seed=None)
        assert (c.world.robots, c.world.width_m, c.mode, c.seed) == (10, 4.0, "channel", 0)

    def test_overrides_keep_an_arena_size_that_was_given(self):
        given = EpisodeConfig(world=WorldConfig(width_m=3.0, height_m=6.0))
        assert (lambda w: (w.robots, w.width_m, w.height_m))(with_overrides(given, robots=8).world) == (8, 3.0, 6.0)
        half = with_overrides(EpisodeConfig(world=WorldConfig(height_m=5.0)), robots=8).world
        assert (half.width_m, half.height_m) == (4.0, 5.0)  # the side left to the count follows it
        with pytest.raises(ConfigError, match=r"12 robots in a 1 x 1 m arena"):
            with_overrides(EpisodeConfig(world=WorldConfig(robots=1, width_m=1.0, height_m=1.0, grain_stacks=0)),
                           robots=12)

    def test_overrides_refuse_scenario_counts(self):
        fixed = EpisodeConfig(world=WorldConfig(robots=1, rats=0, placement=Placement(robots=((1, 1, 0),))))
        with pytest.raises(ConfigError, match="drop --robots / --rats"):
            with_overrides(fixed, robots=3)


class TestYaml:
    def test_load_nested(self, tmp_path):
        from swarm.config import load_episode_config

        path = tmp_path / "episode.yaml"
        path.write_text(
            "duration_s: 30\nmode: channel\nresolution: [160, 120]\n"
            "world:\n  robots: 3\n  rats: 2\n  rat: {speed_mps: 0.12}\n  battery: {initial: [0.5, 0.9]}\n"
            "  anomalies:\n    - {t_s: 3, grain: 0, kind: subtle}\nruntime:\n  call_after_s: 4\n"
        )
        c = load_episode_config(path)
        assert (c.mode, c.resolution, c.world.robots, c.world.rat.speed_mps) == ("channel", (160, 120), 3, 0.12)
        assert c.world.battery.initial == (0.5, 0.9) and c.world.anomalies[0].kind == "subtle"
        assert c.runtime.call_after_s == 4

    def test_unknown_key_named(self, tmp_path):
        from swarm.config import load_episode_config

        path = tmp_path / "episode.yaml"
        path.write_text("world:\n  robots: 3\n  rat: {sped: 1}\n")
        with pytest.raises(ConfigError, match=r"world.rat: unknown key\(s\) sped; allowed: "):
            load_episode_config(path)

    def test_bad_value_named(self, tmp_path):
        from swarm.config import load_episode_config

        path = tmp_path / "episode.yaml"
        path.write_text("world:\n  catch_m: -1\n")
        with pytest.raises(ConfigError, match=r"world.catch_m=-1 out of range"):
            load_episode_config(path)

    @pytest.mark.parametrize(("text", "message"), [
        ("world: [1, 2]\n", "world: expected a mapping, got a list"),
        ("world: abc\n", "world: expected a mapping, got str"),
        ("world: {rat: 5}\n", "world.rat: expected a mapping, got int"),
        ("world: {battery: [1]}\n", "world.battery: expected a mapping, got a list"),
        ("world: {placement: [1]}\n", "world.placement: expected a mapping, got a list"),
        ("world: {anomalies: 5}\n", "world.anomalies: expected a list, got int"),
        ("world: {anomalies: [5]}\n", r"world.anomalies\[0\]: expected a mapping, got int"),
        ("world: {robots: 1, placement: {rats: []}}\n", r"world.placement: missing key\(s\) robots"),
        ("world: {anomalies: [{t_s: 1, grain: 0}]}\n", r"world.anomalies\[0\]: missing key\(s\) kind"),
        ("world: {robots: 1, rats: 0, placement: {robots: null}}\n", r"placement.robots=None: expected a list"),
        ("runtime: 5\n", "runtime: expected a mapping, got int"),
        ("world: {rat: {speed_mps: [1, 2]}}\n", "speed_mps must be a number, got"),
    ])
    def test_sections_of_the_wrong_kind_are_named(self, tmp_path, text, message):
        from swarm.config import load_episode_config

        path = tmp_path / "episode.yaml"
        path.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_episode_config(path)

    def test_not_yaml(self, tmp_path):
        from swarm.config import load_episode_config

        path = tmp_path / "episode.yaml"
        path.write_text("world: [unclosed\n")
        with pytest.raises(ConfigError, match="not valid YAML"):
            load_episode_config(path)


def test_an_override_that_is_no_field_is_named():
    with pytest.raises(ConfigError, match=r"with_overrides: unknown key\(s\) foo; allowed: "):
        with_overrides(EpisodeConfig(), foo=1)
    assert with_overrides(EpisodeConfig(), robots=3, seed=4).world.robots == 3
