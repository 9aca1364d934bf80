"""Tests for swarm/cli.py (`ledcomm run`), swarm/report.py and swarm/plots.py: the run folder and its output."""

import argparse
import json

import pytest

from firmware import cli as robot_cli
from ledcomm.errors import ConfigError, OutputError
from swarm import cli
from swarm.report import METRIC_KEYS, comparison_table


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seed", type=int, default=0)  # as the lead's parser adds them, before the command's
    parser.add_argument("--json", action="store_true")
    cli.add_arguments(parser)
    return parser.parse_args(list(argv))


class TestRun:
    def test_json_both_policies_and_run_folder(self, tmp_path, capsys):
        out = tmp_path / "run"
        args = parse("--mode", "oracle", "--robots", "3", "--rats", "2", "--duration", "20", "--out", str(out),
                     "--json", "--no-video", "--seed", "4")
        assert cli.run(args) == 0
        data = json.loads(capsys.readouterr().out)
        assert [r["policy"] for r in data["runs"]] == ["egoistic", "empathetic"]
        for r in data["runs"]:
            assert set(METRIC_KEYS) <= set(r) and r["seed"] == 4 and r["robots"] == 3
        assert json.loads((out / "metrics.json").read_text()) == data
        lines = (out / "events.jsonl").read_text().splitlines()
        assert lines and {json.loads(x)["policy"] for x in lines} == {"egoistic", "empathetic"}
        assert (out / "trajectories.png").read_bytes()[:4] == b"\x89PNG"

    def test_single_policy_scenario_with_video(self, tmp_path, capsys):
        out = tmp_path / "run"
        args = parse("--mode", "oracle", "--scenario", "solitary_pursuit", "--policy", "empathetic",
                     "--duration", "6", "--out", str(out), "--json")
        assert cli.run(args) == 0
        data = json.loads(capsys.readouterr().out)
        assert data["scenario"] == "solitary_pursuit" and data["policy"] == "empathetic"
        assert (out / "episode.mp4").stat().st_size > 1000

    def test_table(self, tmp_path, capsys):
        args = parse("--mode", "oracle", "--robots", "2", "--rats", "1", "--duration", "5", "--out",
                     str(tmp_path), "--no-video")
        assert cli.run(args) == 0
        text = capsys.readouterr().out
        assert "time to goal (s)" in text and "egoistic" in text and "empathetic" in text

    def test_bad_config_fails_before_running(self, tmp_path):
        with pytest.raises(ConfigError, match=r"world.robots=0 out of range"):
            cli.run(parse("--robots", "0", "--mode", "oracle", "--out", str(tmp_path / "x")))
        assert not (tmp_path / "x").exists()

    @pytest.mark.parametrize("argv, message", [
        (["--duration", "0"], r"^--duration: episode.duration_s=0.0 out of range"),
        (["--robots", "0"], r"^--robots: world.robots=0 out of range"),
        (["--camera-hz", "100"], r"^--camera-hz: episode.camera_hz=100.0 out of range"),
        (["--resolution", "8x8"], r"^--resolution: episode.resolution\[0\]=8 out of range"),
    ])
    def test_a_bad_value_a_flag_gave_is_named_by_the_flag(self, argv, message):
        with pytest.raises(ConfigError, match=message):
            cli.build_config(parse("--mode", "oracle", *argv), "egoistic")

    def test_a_bad_value_of_a_config_file_is_not_put_on_a_flag(self, tmp_path):
        (tmp_path / "c.yaml").write_text("duration_s: 0\n")
        with pytest.raises(ConfigError, match=r"^/.*c.yaml: episode.duration_s=0 out of range"):
            cli.build_config(parse("--mode", "oracle", "--config", str(tmp_path / "c.yaml")), "egoistic")

    def test_out_is_checked_and_an_earlier_run_kept(self, tmp_path):
        (tmp_path / "file").write_text("x")
        for out, message in ((tmp_path / "file", "is a file, not a folder"),
                             (tmp_path / "file" / "r", "is a file, not a folder")):
            with pytest.raises(OutputError, match=message):
                cli.run(parse("--mode", "oracle", "--robots", "2", "--rats", "1", "--duration", "1", "--out",
                              str(out), "--no-video"))
        first = tmp_path / "first"
        assert cli.run(parse("--mode", "oracle", "--robots", "2", "--rats", "1", "--duration", "1", "--out",
                             str(first), "--no-video", "--json")) == 0
        before = (first / "metrics.json").read_bytes()
        with pytest.raises(OutputError, match="holds an earlier run"):
            cli.run(parse("--mode", "oracle", "--robots", "2", "--rats", "1", "--duration", "1", "--seed", "9",
                          "--out", str(first), "--no-video"))
        assert (first / "metrics.json").read_bytes() == before
        theirs = tmp_path / "theirs"
        theirs.mkdir()
        (theirs / "events.jsonl").write_text("my own log")
        with pytest.raises(OutputError, match="already holds files"):
            cli.run(parse("--mode", "oracle", "--robots", "2", "--rats", "1", "--duration", "1",
                          "--out", str(theirs), "--no-video"))
        assert (theirs / "events.jsonl").read_text() == "my own log"

    def test_a_config_files_seed_policy_and_mode_are_used_unless_a_flag_is_given(self, tmp_path, capsys):
        path = tmp_path / "c.yaml"
        path.write_text("seed: 7\npolicy: egoistic\nmode: oracle\nduration_s: 2\nworld: {robots: 2, rats: 1}\n")
        assert cli.run(parse("--config", str(path), "--out", str(tmp_path / "a"), "--no-video", "--json")) == 0
        alone = json.loads(capsys.readouterr().out)
        assert (alone["seed"], alone["policy"], alone["mode"]) == (7, "egoistic", "oracle")
        assert cli.run(parse("--config", str(path), "--seed", "2", "--policy", "both", "--out", str(tmp_path / "b"),
                             "--no-video", "--json")) == 0
        runs = json.loads(capsys.readouterr().out)["runs"]
        assert [(r["seed"], r["policy"]) for r in runs] == [(2, "egoistic"), (2, "empathetic")]

    def test_what_a_config_file_leaves_out_takes_the_commands_defaults(self, tmp_path):
        from swarm.config import read_episode_config

        path = tmp_path / "c.yaml"
        path.write_text("duration_s: 2\n")
        args = parse("--config", str(path))
        base, given = read_episode_config(path)
        cli.fill_choices(args, base, given)
        assert (args.mode, args.policy) == (cli.DEFAULT_MODE, "both")  # not EpisodeConfig's oracle / empathetic
        assert cli.build_config(args, "egoistic", base).seed == 0
        path.write_text("mode: channel\npolicy: empathetic\n")
        args = parse("--config", str(path), "--mode", "oracle")
        cli.fill_choices(args, *read_episode_config(path))
        assert (args.mode, args.policy) == ("oracle", "empathetic")

    def test_runs_started_in_the_same_second_get_folders_of_their_own(self, tmp_path, monkeypatch, capsys):
        import time

        monkeypatch.chdir(tmp_path)
        monkeypatch.setattr(time, "strftime", lambda fmt: "20261220-120000")
        for seed in ("1", "2"):
            assert cli.run(parse("--mode", "oracle", "--robots", "2", "--rats", "1", "--duration", "1",
                                 "--policy", "egoistic", "--seed", seed, "--no-video", "--json")) == 0
        first, second = (json.loads((tmp_path / "runs" / name / "metrics.json").read_text())
                         for name in ("20261220-120000", "20261220-120000-2"))
        assert (first["seed"], second["seed"]) == (1, 2)

    def test_a_failed_write_keeps_the_metrics_in_the_error(self, tmp_path, file_size_limit, capsys):
        args = parse("--mode", "oracle", "--robots", "2", "--rats", "1", "--duration", "2", "--out",
                     str(tmp_path / "r"), "--no-video", "--policy", "egoistic")
        with file_size_limit(100), pytest.raises(OutputError, match=r"events.jsonl: cannot write \(File too large\); "
                                                                     r"the metrics: \{.*\"policy\": \"egoistic\""):
            cli.run(args)
        assert not (tmp_path / "r" / "metrics.json").exists()  # written last: no folder looks like a whole run

    def test_config_file_keeps_its_mode(self, tmp_path):
        path = tmp_path / "e.yaml"
        path.write_text("mode: channel\nduration_s: 12\nworld: {robots: 2, rats: 1}\n")
        cfg = cli.build_config(parse("--config", str(path), "--seed", "3"), "empathetic")
        assert (cfg.mode, cfg.duration_s, cfg.world.robots, cfg.seed) == ("channel", 12, 2, 3)
        with pytest.raises(ConfigError, match="give one of them"):
            cli.build_config(parse("--config", str(path), "--scenario", "weak_battery"), "egoistic")

    def test_bad_resolution(self):
        with pytest.raises(ConfigError, match="--resolution '320': expected WIDTHxHEIGHT"):
            cli.build_config(parse("--resolution", "320"), "egoistic")

    def test_the_mirror_filter_behind_camera_modes_detector(self, tmp_path):
        assert cli.build_config(parse(), "egoistic").mirror_filter == "shipped"
        assert cli.build_config(parse("--mode", "camera", "--no-mirror-filter"), "egoistic").mirror_filter is None
        assert cli.build_config(parse("--mode", "camera", "--mirror-filter", "m.onnx"),
                                "egoistic").mirror_filter == "m.onnx"
        path = tmp_path / "e.yaml"
        path.write_text("mode: camera\nmirror_filter: null\n")
        assert cli.build_config(parse("--config", str(path)), "egoistic").mirror_filter is None
        with pytest.raises(SystemExit):
            parse("--no-mirror-filter", "--mirror-filter", "m.onnx")

    def test_an_option_the_mode_ignores_is_refused(self, tmp_path):
        with pytest.raises(ConfigError, match=r"--detector, --decoder: only camera mode reads them, this run is in "
                                              r"channel mode"):
            cli.build_config(parse("--mode", "channel", "--detector", "y.onnx", "--decoder", "classical"), "egoistic")
        with pytest.raises(ConfigError, match=r"--no-mirror-filter: only camera mode reads it, this run is in oracle"):
            cli.build_config(parse("--mode", "oracle", "--no-mirror-filter"), "egoistic")
        with pytest.raises(ConfigError, match=r"--detector-imgsz: only camera mode reads it, this run is in oracle"):
            cli.build_config(parse("--mode", "oracle", "--detector-imgsz", "416"), "egoistic")
        with pytest.raises(ConfigError, match=r"--rat-sightings: only channel mode reads it, this run is in camera"):
            cli.build_config(parse("--mode", "camera", "--rat-sightings", "s.json"), "egoistic")
        path = tmp_path / "e.yaml"
        path.write_text("mode: channel\n")
        with pytest.raises(ConfigError, match=r"--resolution: only camera mode reads it, this run is in channel"):
            cli.build_config(parse("--config", str(path), "--resolution", "64x48"), "egoistic")
        assert cli.build_config(parse("--mode", "channel", "--channel", "c.json"), "egoistic").channel_path == "c.json"

    def test_scenario_counts_are_fixed(self):
        with pytest.raises(ConfigError, match="drop --robots / --rats"):
            cli.build_config(parse("--scenario", "weak_battery", "--robots", "4"), "egoistic")


class TestTable:
    def test_censored_goal_is_not_a_time(self):
        m = {"policy": "egoistic", "mode": "oracle", "robots": 5, "rats": 4, "goal_reached": False,
             "time_to_goal_s": None, "duration_s": 180.0, "rats_neutralised": 3, "grain_lost": 0.5,
             "battery_depletions": 0, "decisions": {"egoistic": 3, "empathetic": 0}, "messages_shown": 4,
             "messages_read": 9, "messages_misread": 0, "messages_undecoded": 1, "towers_missed": 0,
             "stalls": 2, "real_time_factor": 50.0}
        assert "not reached (> 180)" in comparison_table([m])
        assert "not reached (> 0.25)" in comparison_table([m | {"duration_s": 0.25}])  # not "(> 0)"


class TestRobotCommand:
    def test_sim_backend_json(self, capsys):
        parser = argparse.ArgumentParser()
        robot_cli.add_arguments(parser)
        parser.add_argument("--seed", type=int, default=0)
        parser.add_argument("--json", action="store_true")
        args = parser.parse_args(["--backend", "sim", "--perception", "oracle", "--duration", "15", "--json"])
        assert robot_cli.run(args) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["backend"] == "sim" and out["sim_time_s"] == pytest.approx(15.0)
        assert sum(out["ticks_per_behaviour"].values()) == 60 and out["tower"]

    @pytest.mark.parametrize("flag", [None, "--no-mirror-filter"])
    def test_sim_camera_names_its_mirror_filter(self, capsys, flag):
        from detectors.shipped import MIRROR_ONNX, MIRROR_WEIGHTS

        parser = argparse.ArgumentParser()
        robot_cli.add_arguments(parser)
        parser.add_argument("--seed", type=int, default=0)
        parser.add_argument("--json", action="store_true")
        argv = ["--perception", "camera", "--rats", "0", "--duration", "0.5", "--json"]
        assert robot_cli.run(parser.parse_args(argv + ([flag] if flag else []))) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["sim_time_s"] == pytest.approx(0.5) and out["perception"] == "camera"
        if flag:
            assert out["mirror_filter"] is None
        else:
            assert out["mirror_filter"] in (str(MIRROR_ONNX), str(MIRROR_WEIGHTS))

    def test_bad_duration(self):
        parser = argparse.ArgumentParser()
        robot_cli.add_arguments(parser)
        args = parser.parse_args(["--duration", "-1", "--perception", "oracle"])
        with pytest.raises(ConfigError, match="--duration -1.0: must be > 0"):
            robot_cli.run(args)

    def test_camera_options_outside_camera_perception_are_refused(self):
        parser = argparse.ArgumentParser()
        robot_cli.add_arguments(parser)
        args = parser.parse_args(["--perception", "oracle", "--detector", "foo.pt"])
        with pytest.raises(ConfigError, match=r"--detector: only camera mode reads it, this run is in oracle mode "
                                              r"\(give --perception camera or drop the option\)"):
            robot_cli.run(args)


def test_a_swarm_too_big_to_film_runs_without_its_video_and_says_so(tmp_path, capsys):
    from swarm.config import EpisodeConfig, WorldConfig
    from swarm.report import write_run

    out = tmp_path / "big"
    assert cli.run(parse("--mode", "oracle", "--robots", "20", "--rats", "1", "--duration", "1", "--policy",
                         "egoistic", "--out", str(out))) == 0
    assert "warning: no episode.mp4: the overhead video renders at most 15 robots, got 20" in capsys.readouterr().err
    assert (out / "metrics.json").is_file() and not (out / "episode.mp4").exists()
    big = EpisodeConfig(world=WorldConfig(robots=20, rats=1), duration_s=1.0)
    with pytest.raises(ConfigError, match="renders at most 15 robots"):  # the library call refuses before running
        write_run([big], tmp_path / "lib", video=True)
    assert not (tmp_path / "lib").exists()


def test_a_camera_run_records_the_models_it_read_with(tmp_path, capsys):
    from detectors.shipped import CNN_WEIGHTS

    out = tmp_path / "cam"
    assert cli.run(parse("--mode", "camera", "--robots", "2", "--rats", "1", "--duration", "1", "--resolution",
                         "160x120", "--decoder", str(CNN_WEIGHTS), "--render-workers", "0", "--policy", "egoistic",
                         "--no-video", "--out", str(out), "--json")) == 0
    camera = json.loads(capsys.readouterr().out)["camera"]
    assert camera == {"resolution": [160, 120], "detector": "shipped", "detector_imgsz": 320,
                      "mirror_filter": "shipped", "decoder": str(CNN_WEIGHTS)}


def test_camera_modes_detector_runs_at_the_input_size_asked_for(tmp_path, capsys):
    """In the episode's own process and in its render workers alike. At 64 px the frames shrink so far that the
    rat in view is not found, as it is at the shipped 320: the workers' episode is the one of that size."""
    def events(imgsz: str, workers: str) -> list[str]:
        out = tmp_path / f"{imgsz}_{workers}"
        assert cli.run(parse("--mode", "camera", "--robots", "2", "--rats", "1", "--duration", "1", "--resolution",
                             "160x120", "--detector-imgsz", imgsz, "--render-workers", workers, "--policy",
                             "egoistic", "--no-video", "--out", str(out), "--json")) == 0
        assert json.loads(capsys.readouterr().out)["camera"]["detector_imgsz"] == int(imgsz)
        return [json.loads(line)["event"] for line in (out / "events.jsonl").read_text().splitlines()]

    small = events("64", "0")
    assert small == events("64", "1") and "rat_spotted" not in small
    assert "rat_spotted" in events("320", "1")
    with pytest.raises(ConfigError, match=r"episode.detector_imgsz=400 must be a multiple of 32 in 32..1280"):
        cli.build_config(parse("--mode", "camera", "--detector-imgsz", "400"), "egoistic")


def test_a_missing_decoder_file_is_named_not_its_config(tmp_path):
    from ledcomm.errors import WeightsError

    with pytest.raises(WeightsError, match=r"decoder weights .*nope\.safetensors not found"):
        cli.run(parse("--mode", "camera", "--decoder", str(tmp_path / "nope.safetensors"), "--duration", "1",
                      "--no-video", "--out", str(tmp_path / "x")))
