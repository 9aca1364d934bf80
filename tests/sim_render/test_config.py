"""Tests for sim_render.config: presets, YAML loading, validation of every range."""

from pathlib import Path

import pytest

from ledcomm.errors import ConfigError
from sim_render.config import PRESETS, RenderConfig, RobotGeometry, load_config, preset_names


class TestPresets:
    def test_shipped_presets_load(self) -> None:
        assert {"nominal", "hard"} <= set(preset_names())
        assert load_config("nominal").name == "nominal"
        assert load_config("hard").name == "hard"

    def test_hard_is_harder(self) -> None:
        nominal, hard = PRESETS["nominal"], PRESETS["hard"]
        assert hard.sensor.blur_px[1] > nominal.sensor.blur_px[1]
        assert hard.reflection.reflectance[1] > nominal.reflection.reflectance[1]
        (h_lo, h_hi), (n_lo, n_hi) = hard.lighting.ambient, nominal.lighting.ambient
        assert h_lo < n_lo < n_hi < h_hi

    def test_unknown_preset_lists_allowed(self) -> None:
        with pytest.raises(ConfigError, match=r"unknown render preset 'dusk'; allowed: hard, nominal"):
            load_config("dusk")

    def test_a_missing_preset_file_is_named(self, tmp_path) -> None:
        with pytest.raises(ConfigError, match=r"render preset file .*none.yaml not found"):
            load_config(str(tmp_path / "none.yaml"))
        (tmp_path / "d.yaml").mkdir()
        with pytest.raises(ConfigError, match=r"render preset file .*d.yaml is a folder"):
            load_config(str(tmp_path / "d.yaml"))

    def test_a_mapping_starts_from_the_preset_it_names(self) -> None:
        assert RenderConfig.from_dict({"preset": "hard"}) == PRESETS["hard"]  # it was the defaults before
        assert RenderConfig.from_dict({"preset": "hard", "camera": {"width": 64}}).sensor == PRESETS["hard"].sensor
        with pytest.raises(ConfigError, match=r"preset: unknown render preset 'dusk'; allowed: hard, nominal"):
            RenderConfig.from_dict({"preset": "dusk"})
        with pytest.raises(ConfigError, match=r"preset: 'hard' and another base config given"):
            RenderConfig.from_dict({"preset": "hard"}, base=PRESETS["nominal"])
        with pytest.raises(ConfigError, match=r"base must be a RenderConfig, got dict"):
            RenderConfig.from_dict({}, base={})

    def test_a_bad_value_in_a_preset_file_is_named_with_the_file(self, tmp_path) -> None:
        (tmp_path / "p.yaml").write_text("preset: nominal\nsensor: {blurr: 1}\n")
        with pytest.raises(ConfigError, match=r"p.yaml: sensor: unknown key\(s\) blurr"):
            load_config(str(tmp_path / "p.yaml"))


class TestRoundTrip:
    @pytest.mark.parametrize("name", ["nominal", "hard"])
    def test_dict_round_trip(self, name: str) -> None:
        config = PRESETS[name]
        assert RenderConfig.from_dict(config.to_dict()) == config

    def test_yaml_overrides_preset(self, tmp_path: Path) -> None:
        path = tmp_path / "mine.yaml"
        path.write_text("preset: hard\nname: mine\nsensor:\n  blur_px: [0.0, 1.0]\n")
        config = load_config(path)
        assert config.name == "mine"
        assert config.sensor.blur_px == (0.0, 1.0)
        assert config.leds == PRESETS["hard"].leds


class TestShippedConfigs:
    """The render configs under configs/render/ (data for decoder experiments, see the model card)."""

    @pytest.mark.parametrize("base", ["nominal", "hard"])
    def test_close_configs_change_only_the_distance(self, base: str) -> None:
        path = Path(__file__).parents[2] / "configs" / "render" / f"close_{base}.yaml"
        config = load_config(path)
        assert config.scene.target_distance_m == (0.1, 0.6)
        assert config.name == f"close_{base}"
        assert config.to_dict()["scene"] | {"target_distance_m": None} == (
            PRESETS[base].to_dict()["scene"] | {"target_distance_m": None})
        assert config.sensor == PRESETS[base].sensor and config.lighting == PRESETS[base].lighting


class TestValidation:
    def test_inverted_range_names_field(self) -> None:
        with pytest.raises(ConfigError, match=r"sensor\.blur_px: range \[5\.0, 2\.0\] is inverted"):
            RenderConfig.from_dict({"sensor": {"blur_px": [5, 2]}})

    def test_negative_range_names_field(self) -> None:
        with pytest.raises(ConfigError, match=r"lighting\.ambient: range \[-1\.0, 1\.0\] must lie within"):
            RenderConfig.from_dict({"lighting": {"ambient": [-1, 1]}})

    @pytest.mark.parametrize("value", ["12", [True, True], [1.0], [0.5, 1.0, 1.5]])
    def test_a_range_is_two_numbers_not_a_string_split_into_digits(self, value) -> None:
        with pytest.raises(ConfigError, match=r"lighting\.ambient: expected a range \[low, high\] of two numbers"):
            RenderConfig.from_dict({"lighting": {"ambient": value}})

    @pytest.mark.parametrize("section", [[], 0, False])
    def test_a_section_that_is_no_mapping_is_refused_even_when_empty(self, section) -> None:
        with pytest.raises(ConfigError, match="scene: expected a mapping of fields"):
            RenderConfig.from_dict({"scene": section})
        assert RenderConfig.from_dict({"scene": None}).scene == RenderConfig().scene  # `scene:` left empty

    def test_names_that_are_not_strings_are_unknown(self, tmp_path: Path) -> None:
        with pytest.raises(ConfigError, match=r"unknown robot preset \['prototype1'\]"):
            RenderConfig.from_dict({"scene": {"geometries": [["prototype1"]]}})
        path = tmp_path / "p.yaml"
        path.write_text("preset: [nominal]\n")
        with pytest.raises(ConfigError, match=r"preset: unknown render preset \['nominal'\]"):
            load_config(path)

    def test_zero_resolution(self) -> None:
        with pytest.raises(ConfigError, match=r"camera\.width: 0 must lie within \[1, 8192\]"):
            RenderConfig.from_dict({"camera": {"width": 0}})

    def test_scene_counts_must_fit_the_arena(self) -> None:
        with pytest.raises(ConfigError, match=r"scene.n_robots=\[1, 12\] asks for up to 12, but arena.max_robots=8"):
            RenderConfig.from_dict({"scene": {"n_robots": [1, 12]}})
        with pytest.raises(ConfigError, match=r"scene.n_rats=\[0, 5\] .* raise arena.max_rats or lower scene.n_rats"):
            RenderConfig.from_dict({"scene": {"n_rats": [0, 5]}})
        with pytest.raises(ConfigError, match=r"at least 3 robots in view, but scene.n_robots=\[1, 2\]"):
            RenderConfig.from_dict({"scene": {"n_robots": [1, 2], "n_in_view": [3, 4]}})
        grown = RenderConfig.from_dict({"scene": {"n_robots": [1, 12]}, "arena": {"max_robots": 12}})
        assert grown.scene.n_robots == (1, 12)

    def test_probability_out_of_range(self) -> None:
        with pytest.raises(ConfigError, match=r"reflection\.p_glossy: 1\.5 must lie within \[0\.0, 1\.0\]"):
            RenderConfig.from_dict({"reflection": {"p_glossy": 1.5}})

    def test_unknown_field(self) -> None:
        with pytest.raises(ConfigError, match=r"sensor: unknown key\(s\) blurr; allowed: "):
            RenderConfig.from_dict({"sensor": {"blurr": [0, 1]}})

    def test_unknown_geometry(self) -> None:
        with pytest.raises(ConfigError, match=r"scene\.geometries: unknown robot preset 'proto9'"):
            RenderConfig.from_dict({"scene": {"geometries": ["proto9"]}})

    def test_tower_wider_than_body(self) -> None:
        with pytest.raises(ConfigError, match=r"robot\.tower_radius_m \(0\.1\) must be smaller"):
            RobotGeometry(body_radius_m=0.05, tower_radius_m=0.1)

    def test_jpeg_quality_integers(self) -> None:
        with pytest.raises(ConfigError, match=r"sensor\.jpeg_quality: range \[50\.5, 60\.0\] must hold integers"):
            RenderConfig.from_dict({"sensor": {"jpeg_quality": [50.5, 60]}})

    def test_bool_field(self) -> None:
        with pytest.raises(ConfigError, match=r"arena\.hall: expected true or false, got 'yes'"):
            RenderConfig.from_dict({"arena": {"hall": "yes"}})

    def test_bad_yaml_file(self, tmp_path: Path) -> None:
        path = tmp_path / "bad.yaml"
        path.write_text("- just\n- a list\n")
        with pytest.raises(ConfigError, match="must hold a mapping"):
            load_config(path)
