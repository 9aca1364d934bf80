"""Tests for benchmarks/cli_checks.py, and for every script: bad arguments are refused in one line, before the work."""

import argparse
import importlib
import json
from pathlib import Path

import pytest

from detectors.shipped import CNN_WEIGHTS, DETECTOR_ONNX
from ledcomm.errors import ConfigError, DatasetError, WeightsError

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = sorted(p.stem for p in (ROOT / "benchmarks").glob("*.py") if p.stem != "cli_checks")

OUT = ["--out", "{tmp}/o.json"]
SWARM = ["--robots", "2", "--sim-s", "2"]
BLOCKED = "--out {afile}/o.json: folder {afile} is a file, not a folder"
REFUSALS = [  # script, arguments, the message on stderr, the long work that must not start ("script:" = its own)
    ("bearing_completion", ["--init", "{cnn}", "--fit", "{data}", "--train", "{data}", "--eval", "{tmp}/missing",
                            "--workdir", "{tmp}/arms", *OUT], "--eval: dataset folder {tmp}/missing not found",
     "script:fit_aspect"),
    ("reflection_filter", ["--train", "{data}", "--eval", "{tmp}/missing", *OUT],
     "--eval: dataset folder {tmp}/missing not found", "detectors.mirror_filter:training_boxes"),
    ("reflection_filter", ["--train", "{data}", "--eval", "{data}", "--save", "{tmp}/m.onnx", *OUT],
     "--save {tmp}/m.onnx must end in .safetensors", "detectors.mirror_filter:training_boxes"),
    ("bench_policies", ["--seeds", "2", "--robots", "2", "--mode", "oracle", "--duration", "5", *OUT,
                        "--plot", "{afile}/o.png"], "--plot {afile}/o.png: folder {afile} is a file, not a folder",
     "swarm.episode:run_episode"),
    ("bench_policies", ["--seeds", "2", "--robots", "0", *OUT], "argument --robots: must be >= 1, got 0",
     "swarm.episode:run_episode"),
    ("bench_modes", ["--seeds", "1", "--robots", "2", "--no-variants", *OUT, "--plot", "{afile}/o.png"],
     "--plot {afile}/o.png: folder {afile} is a file, not a folder", "swarm.episode:run_episode"),
    ("bench_modes", ["--seeds", "0", *OUT], "argument --seeds: must be >= 1, got 0", "swarm.episode:run_episode"),
    ("bench_modes", ["--seeds", "-2", *OUT], "argument --seeds: must be >= 1, got -2", "swarm.episode:run_episode"),
    ("bench_modes", ["--seeds", "1", "--modes", "oracle", "bogus", "--no-variants", *OUT],
     "episode.mode='bogus' unknown", "swarm.episode:run_episode"),
    ("bench_modes", ["--report-only", "--out", "{tmp}/earlier.json"],
     "--report-only: --out (an earlier run's results) {tmp}/earlier.json not found", "swarm.mode_gap:plot_gaps"),
    ("bench_scenarios", ["--seeds", "-3", *OUT], "argument --seeds: must be >= 1, got -3", "swarm.episode:run_episode"),
    ("bench_scenarios", ["--camera-seeds", "0", *OUT], "argument --camera-seeds: must be >= 1, got 0",
     "swarm.episode:run_episode"),
    ("detector_compare", ["--weights", "{yolo}", "--data", "{data}", "--boots", "-5", *OUT],
     "argument --boots: must be >= 1, got -5", "detectors.evaluate:detect_dataset"),
    ("detector_compare", ["--weights", "{yolo}", "--data", "{data}", "--boots", "0", *OUT],
     "argument --boots: must be >= 1, got 0", "detectors.evaluate:detect_dataset"),
    ("detector_compare", ["--weights", "{yolo}", "--data", "{data}", "{tmp}/missing", *OUT],
     "--data: dataset folder {tmp}/missing not found", "detectors.evaluate:detect_dataset"),
    ("detector_compare", ["--weights", "{yolo}", "--data", "{data}", "--out", "{afile}/o.json"],
     BLOCKED, "detectors.evaluate:detect_dataset"),
    ("detector_compare", ["--weights", "{yolo}", "{tmp}/other.onnx", "--data", "{data}", *OUT],
     "--weights {tmp}/other.onnx not found", "detectors.evaluate:detect_dataset"),
    ("detector_compare", ["--weights", "{yolo}", "--imgsz", "100", "--data", "{data}", *OUT],
     "imgsz 100: must be a multiple of 32", "detectors.evaluate:detect_dataset"),
    ("check_repair", ["--data", "{tmp}/missing", *OUT], "--data: dataset folder {tmp}/missing not found",
     "script:score_group"),
    ("check_repair", ["--data", "{afile}", *OUT], "--data: dataset folder {afile} is a file, not a folder",
     "script:score_group"),
    ("check_repair", ["--data", "{tmp}", *OUT], "{tmp}/manifest.json: missing (no finished ledcomm dataset in {tmp})",
     "script:score_group"),
    ("check_repair", ["--data", "{data}", "--out", "{afile}/o.json"], BLOCKED,
     "script:score_group"),
    ("corner_completion", ["--data", "{data}", "--out", "{afile}/o.json"], BLOCKED,
     "script:corner_crops"),
    ("corner_completion", ["--data", "{data}", "--split", "val", *OUT], "--data {data}: no crops in its val split",
     "script:corner_crops"),
    ("detector_threshold", ["--data", "{data}", "--split", "train", "--out", "{afile}/o.json"],
     BLOCKED,
     "detectors.shipped:load_default_detector"),
    ("detector_threshold", ["--data", "{data}", *OUT], "--data {data}: no images in its val split",
     "detectors.shipped:load_default_detector"),
    ("bench_detector_train", ["--data", "{data}", "--out", "{afile}/o.json"], BLOCKED,
     "script:one_run"),
    ("bench_detector_train", ["--data", "{data}", "--batch", "0", *OUT], "argument --batch: must be >= 1, got 0",
     "script:one_run"),
    ("bench_detector_train", ["--data", "{tmp}/missing", *OUT], "--data: dataset folder {tmp}/missing not found",
     "script:one_run"),
    ("bench_render", ["--out", "{afile}/o.json"], BLOCKED, "script:bench"),
    ("bench_render", ["--repeats", "0", *OUT], "argument --repeats: must be >= 1, got 0", "script:bench"),
    ("bench_render", ["--samples", "0", *OUT], "argument --samples: must be >= 1, got 0", "script:bench"),
    ("bench_render", ["--presets", "nominal", "bogus", *OUT], "unknown render preset 'bogus'", "script:bench"),
    ("bench_perception", ["--out", "{afile}/o.json"], BLOCKED,
     "sim_render.sample:render_sample"),
    ("bench_perception", ["--frames", "0", *OUT], "argument --frames: must be >= 1, got 0",
     "sim_render.sample:render_sample"),
    ("bench_perception", ["--repeats", "0", *OUT], "argument --repeats: must be >= 1, got 0",
     "sim_render.sample:render_sample"),
    ("bench_perception", ["--vgg16", "{tmp}/vgg.safetensors", *OUT], "--vgg16 {tmp}/vgg.safetensors not found",
     "sim_render.sample:render_sample"),
    ("bench_swarm", ["--modes", "oracle", *SWARM, "--out", "{afile}/o.json"], BLOCKED,
     "swarm.episode:run_episode"),
    ("bench_swarm", ["--modes", "oracle", "bogus", *SWARM, *OUT], "episode.mode='bogus' unknown",
     "swarm.episode:run_episode"),
    ("bench_swarm", ["--modes", "oracle", "camera", *SWARM, "--detector", "{tmp}/yolo.onnx", *OUT],
     "--detector {tmp}/yolo.onnx not found", "swarm.episode:run_episode"),
    ("bench_swarm", ["--modes", "oracle", "camera", *SWARM, "--detector-imgsz", "100", *OUT],
     "episode.detector_imgsz=100 must be a multiple of 32", "swarm.episode:run_episode"),
    ("bench_swarm", ["--modes", "oracle", *SWARM, "--repeats", "0", *OUT], "argument --repeats: must be >= 1, got 0",
     "swarm.episode:run_episode"),
    ("bench_swarm", ["--modes", "oracle", *SWARM, "--resolution", "320", *OUT],
     "argument --resolution: expected WIDTHxHEIGHT", "swarm.episode:run_episode"),
    ("bench_speed_sbs", ["--baseline", "{root}", "--mode", "oracle", "--robots", "2", "--out", "{afile}/o.json"],
     BLOCKED, "script:run_episode_in"),
    ("bench_speed_sbs", ["--baseline", "{root}", "--mode", "oracle", "--robots", "0", *OUT],
     "argument --robots: must be >= 1, got 0", "script:run_episode_in"),
    ("bench_speed_sbs", ["--baseline", "{root}", "--mode", "oracle", "--repeats", "0", *OUT],
     "argument --repeats: must be >= 1, got 0", "script:run_episode_in"),
    ("bench_speed_sbs", ["--baseline", "{root}", "--mode", "oracle", "--sim-s", "0", *OUT],
     "episode.duration_s=0.0", "script:run_episode_in"),
    ("bench_reward", ["--out", "{afile}/o.json"], BLOCKED,
     "script:reward"),
    ("bench_reward", ["--queries", "0", *OUT], "argument --queries: must be >= 1, got 0", "script:reward"),
    ("bench_codec", ["--out", "{afile}/o.json"], BLOCKED,
     "script:codes_to_symbols"),
    ("bench_codec", ["--n", "0", *OUT], "argument --n: must be >= 1, got 0", "script:codes_to_symbols"),
    ("bench_codec", ["--n", "-1", *OUT], "argument --n: must be >= 1, got -1", "script:codes_to_symbols"),
    ("bench_codec", ["--n-scalar", "0", *OUT], "argument --n-scalar: must be >= 1, got 0", "script:codes_to_symbols"),
    ("bench_generate", ["--out", "{afile}/o.json"], BLOCKED, "script:_render_only"),
    ("bench_generate", ["--workers", "1", "0", *OUT], "argument --workers: must be >= 1, got 0",
     "script:_render_only"),
    ("decoder_errors", ["--data", "{tmp}/missing", *OUT], "--data: dataset folder {tmp}/missing not found",
     "script:analyse"),
    ("decoder_compare", ["--weights", "{cnn}", "--data", "{tmp}/missing", *OUT],
     "--data: dataset folder {tmp}/missing not found", "script:compare"),
    ("decoder_compare", ["--weights", "{tmp}/w.safetensors", "--data", "{data}", *OUT],
     "--weights {tmp}/w.safetensors not found", "script:compare"),
    ("message_fallback", ["--data", "{data}", "{tmp}/missing", *OUT], "--data: dataset folder {tmp}/missing not found",
     "script:measure"),
]


def _exit_code(main, argv: list[str]) -> int:
    """What `main(argv)` exits with: a usage error raises SystemExit, a user error found later returns the code."""
    try:
        return main(argv)
    except SystemExit as err:
        return err.code


@pytest.mark.parametrize(("name", "argv", "message", "work"), REFUSALS,
                         ids=[f"{r[0]}:{' '.join(r[1][:6])}" for r in REFUSALS])
def test_bad_arguments_are_refused_in_one_line_before_the_work(name, argv, message, work, tmp_path, tiny_dataset,
                                                               capsys, monkeypatch, benchmark_script):
    script = benchmark_script(name)
    owner, attr = work.split(":")

    def started(*args, **kwargs):
        raise AssertionError(f"{name} started its work ({work}) before refusing its arguments")

    monkeypatch.setattr(script if owner == "script" else importlib.import_module(owner), attr, started)
    (tmp_path / "afile").write_text("a file, not a folder")
    values = {"tmp": tmp_path, "data": tiny_dataset, "afile": tmp_path / "afile", "root": ROOT, "cnn": CNN_WEIGHTS,
              "yolo": DETECTOR_ONNX}
    assert _exit_code(script.main, [a.format(**values) for a in argv]) == 2
    err = capsys.readouterr().err
    assert message.format(**values) in err and "Traceback" not in err
    if not message.startswith("argument"):  # a user error found after parsing: the script's own one-line report
        assert err.startswith(f"{name}.py: error: ") and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o.json").exists() and not (tmp_path / "arms").exists()


@pytest.mark.parametrize("name", SCRIPTS)
def test_every_script_reports_user_errors_through_the_one_wrapper(name, benchmark_script):
    main = benchmark_script(name).main
    assert main.__wrapped__.__code__.co_filename == str(ROOT / "benchmarks" / f"{name}.py")


@pytest.fixture
def cli_checks(benchmark_script):
    return benchmark_script("cli_checks")


class TestAtLeast:
    def test_takes_integers_from_the_least_value(self, cli_checks):
        assert cli_checks.at_least(1)("1") == 1 and cli_checks.at_least(0)("0") == 0
        assert cli_checks.at_least(1)("20000") == 20000

    @pytest.mark.parametrize(("low", "text", "message"), [(1, "0", "must be >= 1, got 0"), (0, "-1", "must be >= 0"),
                                                          (1, "2.5", "expected an integer, got '2.5'"),
                                                          (1, "", "expected an integer")])
    def test_refuses_smaller_values_and_non_integers(self, cli_checks, low, text, message):
        with pytest.raises(argparse.ArgumentTypeError, match=message):
            cli_checks.at_least(low)(text)

    def test_argparse_reports_the_refusal_as_a_usage_error(self, cli_checks, capsys):
        parser = argparse.ArgumentParser(prog="bench")
        parser.add_argument("--seeds", type=cli_checks.at_least(1))
        with pytest.raises(SystemExit) as exit_info:
            parser.parse_args(["--seeds", "0"])
        assert exit_info.value.code == 2
        assert "bench: error: argument --seeds: must be >= 1, got 0" in capsys.readouterr().err


class TestReportsErrors:
    def test_a_ledcomm_error_is_one_line_named_by_the_script_and_exit_2(self, cli_checks, capsys):
        @cli_checks.reports_errors
        def main(argv=None):
            raise DatasetError(f"dataset folder {argv[0]} not found")

        assert main(["/missing"]) == 2
        assert capsys.readouterr().err == "test_cli_checks.py: error: dataset folder /missing not found\n"

    def test_the_exit_code_and_other_errors_pass_unchanged(self, cli_checks):
        @cli_checks.reports_errors
        def main(argv=None):
            if argv:
                raise KeyError("a bug")
            return 0

        assert main([]) == 0
        with pytest.raises(KeyError):
            main(["x"])


class TestCheckDatasets:
    def test_the_cards_of_finished_datasets(self, cli_checks, tiny_dataset):
        (card,) = cli_checks.check_datasets([tiny_dataset], "--data")
        assert card["counts"]["images"]["train"] == 2

    def test_a_missing_folder_a_file_and_no_dataset_are_named(self, cli_checks, tmp_path):
        with pytest.raises(DatasetError, match=f"--eval: dataset folder {tmp_path / 'gone'} not found"):
            cli_checks.check_datasets([tmp_path / "gone"], "--eval")
        (tmp_path / "f").write_text("")
        with pytest.raises(DatasetError, match="--eval: dataset folder .* is a file, not a folder"):
            cli_checks.check_datasets([tmp_path / "f"], "--eval")
        with pytest.raises(DatasetError, match="no finished ledcomm dataset"):
            cli_checks.check_datasets([tmp_path], "--eval")

    def test_splits_without_images_or_crops_are_refused(self, cli_checks, tiny_dataset):
        with pytest.raises(DatasetError, match="--data .*tiny: no images in its val split"):
            cli_checks.check_datasets([tiny_dataset], "--data", ("val",))
        with pytest.raises(DatasetError, match="no crops in its val split"):
            cli_checks.check_datasets([tiny_dataset], "--data", ("val",), holding="crops")
        assert cli_checks.check_datasets([tiny_dataset], "--data", ("train", "val"), holding="crops")


def test_check_weights_passes_none_and_names_a_missing_file(cli_checks, tmp_path):
    assert cli_checks.check_weights(None, "--weights") is None
    assert cli_checks.check_weights(CNN_WEIGHTS, "--weights") == CNN_WEIGHTS
    with pytest.raises(WeightsError, match=f"--init {tmp_path / 'w.safetensors'} not found"):
        cli_checks.check_weights(tmp_path / "w.safetensors", "--init")
    with pytest.raises(WeightsError, match="is a folder"):
        cli_checks.check_weights(tmp_path, "--init")


def test_the_stored_json_of_bench_modes_is_refused_when_missing_or_not_json(tmp_path, benchmark_script):
    bench = benchmark_script("bench_modes")
    with pytest.raises(ConfigError, match="--report-only: --out .* not found"):
        bench.stored_run(tmp_path / "m.json", "--report-only")
    (tmp_path / "m.json").write_text("{not json")
    with pytest.raises(ConfigError, match="--reuse: --out .* is not valid JSON"):
        bench.stored_run(tmp_path / "m.json", "--reuse")
    (tmp_path / "m.json").write_text(json.dumps([1]))
    with pytest.raises(ConfigError, match="not a JSON object"):
        bench.stored_run(tmp_path / "m.json", "--reuse")
