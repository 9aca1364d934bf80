"""Tests of detectors/bench.py and detectors/bench_cli.py: validation before work, a real small run, resume.

The CNN benched here is trained in this module on bench renders (a few seconds), so the
run exercises a real network decoder without shipped weights.
"""

import argparse
import json
from dataclasses import replace

import numpy as np
import pytest

from detectors.bench import BenchConfig, PointTask, point_identity, resolve_decoders, run_bench, run_point
from detectors.bench_sweeps import NOMINAL
from ledcomm.channel import ChannelModel, Conditions
from ledcomm.errors import ConfigError, WeightsError


def _crops(n: int, seed: int):
    from datasets.crops import crop_tower
    from detectors.bench_scene import BenchScene

    rng = np.random.default_rng(seed)
    images, rows = [], []
    with BenchScene() as scene:
        for _ in range(n):
            s = scene.render(replace(NOMINAL, distance_m=float(rng.uniform(0.4, 1.2))), rng)
            images.append(crop_tower(s.rgb, s.box))
            rows.append(s.truth)
    return np.stack(images), np.stack(rows)


@pytest.fixture(scope="module")
def tiny_cnn(tmp_path_factory):
    """A width-8 cnn trained on 320 bench crops (0.4 to 1.2 m).

    Returns (weights path, held-out row accuracy before training, after).
    """
    import torch

    from detectors.cnn import build_network, crops_to_tensor
    from detectors.decoder_config import DecoderConfig
    from detectors.network_decoder import save_network

    torch.manual_seed(0)
    torch.set_num_threads(1)
    x_train, y_train = _crops(320, 1)
    x_val, y_val = _crops(60, 2)
    net = build_network(DecoderConfig(width=8))

    def val_accuracy():
        net.eval()
        with torch.no_grad():
            pred = net(crops_to_tensor(x_val)).argmax(-1).numpy()
        net.train()
        return float((pred == y_val).mean())

    before = val_accuracy()
    opt = torch.optim.AdamW(net.parameters(), lr=3e-3)
    x, y = crops_to_tensor(x_train), torch.from_numpy(y_train)
    gen = torch.Generator().manual_seed(0)
    for _ in range(24):
        perm = torch.randperm(len(x), generator=gen)
        for b in range(0, len(x), 32):
            idx = perm[b : b + 32]
            loss = torch.nn.functional.cross_entropy(net(x[idx]).reshape(-1, 7), y[idx].reshape(-1))
            opt.zero_grad()
            loss.backward()
            opt.step()
    after = val_accuracy()
    path = save_network(net.eval(), tmp_path_factory.mktemp("cnn") / "tiny.safetensors")
    return path, before, after


def test_tiny_cnn_learned(tiny_cnn):
    _, before, after = tiny_cnn
    assert after > 0.85 > before + 0.3


class TestConfig:
    @pytest.mark.parametrize(("kwargs", "error", "text"), [
        ({"decoders": ("cnn", "yolo")}, ConfigError, "unknown decoder(s) yolo; allowed: cnn, vgg16, classical"),
        ({"decoders": ()}, ConfigError, "give at least one decoder"),
        ({"factors": ("distance", "fog")}, ConfigError, "unknown factor(s) fog"),
        ({"samples": 0}, ConfigError, "samples: must be an integer >= 1, got 0"),
        ({"workers": 0}, ConfigError, "workers: must be an integer >= 1"),
        ({"fps": 0.0}, ConfigError, "fps: must be a number > 0"),
        ({"weights": {"resnet": "x"}}, ConfigError, "weights: unknown decoder 'resnet'"),
        ({"decoders": ("classical",), "weights": {"vgg16": "x"}}, ConfigError, "weights given for vgg16"),
        ({"detector_imgsz": 300}, ConfigError, "imgsz 300: must be a multiple of 32 in 32..1280"),
        ({"detector_imgsz": 416, "end_to_end": False}, ConfigError, "the bench runs no detector"),
    ])
    def test_bad_config(self, tmp_path, kwargs, error, text):
        with pytest.raises(error) as err:
            BenchConfig(out=tmp_path / "b", **kwargs)
        assert text in str(err.value)

    def test_default_decoders(self, tmp_path):
        assert BenchConfig(out=tmp_path).decoder_names == ("cnn", "classical")
        assert BenchConfig(out=tmp_path, weights={"vgg16": "v.safetensors"}).decoder_names == (
            "cnn", "classical", "vgg16")
        assert BenchConfig(out=tmp_path, quick=True).n_samples == 8
        assert BenchConfig(out=tmp_path).n_samples == 100

    @pytest.mark.parametrize(("kwargs", "text"), [
        ({"decoders": ("vgg16",)}, "vgg16 has no shipped weights: pass --weights vgg16=PATH"),
        ({"decoders": ("cnn",), "weights": {"cnn": "gone.safetensors"}}, "cnn weights gone.safetensors not found"),
        ({"decoders": ("classical",), "detector": "missing.pt"}, "detector weights missing.pt not found"),
        ({"decoders": ("classical",), "channel_decoder": "cnn", "end_to_end": False}, "channel decoder 'cnn' is not"),
    ])
    def test_missing_weights_before_any_work(self, tmp_path, kwargs, text):
        out = tmp_path / "b"
        with pytest.raises((WeightsError, ConfigError)) as err:
            run_bench(BenchConfig(out=out, quick=True, progress=False, **kwargs))
        assert text in str(err.value)
        assert not out.exists()

    def test_shipped_filter_behind_shipped_detector_only(self, tiny_detector, tmp_path):
        from datasets.io import sha256_file
        from detectors.bench import resolve_detector
        from detectors.mirror_filter import FilteredDetector
        from detectors.shipped import DETECTOR_PT, MIRROR_ONNX, MIRROR_WEIGHTS

        spec, sha = resolve_detector(BenchConfig(out=tmp_path))  # as camera mode reads towers
        assert spec.weights == DETECTOR_PT and spec.mirror == MIRROR_WEIGHTS  # the detector's runtime
        assert sha == f"{sha256_file(DETECTOR_PT)}+mirror:{sha256_file(MIRROR_WEIGHTS)}"
        assert isinstance(spec.load(), FilteredDetector)
        bare, bare_sha = resolve_detector(BenchConfig(out=tmp_path, mirror_filter=None))
        assert bare.mirror is None and bare_sha == sha256_file(DETECTOR_PT)
        own, _ = resolve_detector(BenchConfig(out=tmp_path, detector=tiny_detector[1]))
        assert own.mirror is None  # the shipped filter learned the shipped detector's boxes, not these
        named, _ = resolve_detector(BenchConfig(out=tmp_path, detector=tiny_detector[1], mirror_filter=MIRROR_ONNX))
        assert named.mirror == MIRROR_ONNX
        larger, larger_sha = resolve_detector(BenchConfig(out=tmp_path, detector_imgsz=416))
        assert larger.imgsz == 416 and larger.load().imgsz == 416  # the filter's detector runs at that size
        assert larger_sha == f"{sha256_file(DETECTOR_PT)}+imgsz:416+mirror:{sha256_file(MIRROR_WEIGHTS)}"

    def test_missing_mirror_filter_before_any_work(self, tmp_path):
        out = tmp_path / "b"
        with pytest.raises(WeightsError, match="mirror filter weights gone.onnx not found"):
            run_bench(BenchConfig(out=out, quick=True, decoders=("classical",), mirror_filter="gone.onnx",
                                  progress=False))
        assert not out.exists()

    def test_foreign_weights(self, tmp_path):
        bad = tmp_path / "cnn.safetensors"
        bad.write_bytes(b"not safetensors")
        with pytest.raises(WeightsError):
            resolve_decoders(BenchConfig(out=tmp_path, decoders=("cnn",), weights={"cnn": bad}))


@pytest.fixture(scope="module")
def small_run(tiny_cnn, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    config = BenchConfig(out=out, quick=True, decoders=("cnn", "classical"), weights={"cnn": tiny_cnn[0]},
                         end_to_end=False, factors=("distance", "occlusion"), samples=10, progress=False)
    return config, run_bench(config)


class TestRunBench:
    def test_outputs(self, small_run):
        config, result = small_run
        out = config.out
        for name in ("results.json", "summary.md", "channel.json", "plots/factor_distance.png",
                     "plots/factor_occlusion.png", "plots/temporal.png", "plots/overview.png", "plots/examples.png"):
            assert (out / name).is_file(), name
        assert len(list((out / "points").glob("*.json"))) == 5 + 3  # distance + occlusion (its own layout) points
        results = json.loads((out / "results.json").read_text())
        assert results["config"]["samples"] == 10 and results["versions"]["pybullet"]
        assert [p["coords"]["distance_m"] for p in results["sweeps"]["distance"]["points"]] == [0.2, 0.5, 1.0, 2.0, 4.0]
        assert "| distance (0.5) |" in (out / "summary.md").read_text()

    def test_a_reused_folder_keeps_no_plot_of_an_earlier_run(self, small_run, tmp_path):
        import shutil

        from detectors.bench_plots import write_plots

        config, result = small_run
        out = tmp_path / "reused"
        shutil.copytree(config.out, out)
        for stale in ("factor_ambient.png", "heatmap_distance_x_bearing.png"):  # a run of other factors
            (out / "plots" / stale).write_bytes(b"old")
        (out / "plots" / "notes.png").write_bytes(b"the user's")
        written = write_plots(result.results, out)
        assert sorted(p.name for p in (out / "plots").glob("*.png")) == sorted([*(p.name for p in written),
                                                                                "notes.png"])

    def test_cnn_reads_near_and_fails_far(self, small_run):
        points = small_run[1].results["sweeps"]["distance"]["points"]
        row_error = {p["coords"]["distance_m"]: p["metrics"]["decoders"]["cnn"]["row_error_rate"]["value"]
                     for p in points}
        assert row_error[0.5] < 0.2
        assert row_error[4.0] > row_error[0.5] + 0.3
        lo, hi = points[1]["metrics"]["decoders"]["cnn"]["row_error_rate"]["ci95"]
        assert lo <= row_error[0.5] <= hi
        heights = [p["metrics"]["tower_height_px"] for p in points]
        assert heights == sorted(heights, reverse=True)

    def test_measured_occlusion(self, small_run):
        points = small_run[1].results["sweeps"]["occlusion"]["points"]
        measured = [p["metrics"]["occlusion"] for p in points]
        assert measured[0] < 0.05 and measured == sorted(measured)
        assert measured[-1] == pytest.approx(0.6, abs=0.2)

    def test_channel_model_loads_and_checks(self, small_run):
        config, result = small_run
        model = ChannelModel.load(config.out / "channel.json")
        assert not model.placeholder and "cnn" in model.source
        assert set(model.axes) == {"distance_m", "occlusion"}
        assert model.probabilities(Conditions(distance_m=4.0))[0] <= model.probabilities(model.nominal_conditions)[0]
        assert result.results["channel"]["check"]["passed"]

    def test_temporal(self, small_run):
        t = small_run[1].results["temporal"]
        assert t["decoder"] == "cnn" and len(t["cells"]) == 4
        near = next(c for c in t["cells"] if c["distance_m"] == 1.0 and c["speed_mps"] == 0.0)
        assert near["filtered"]["trials"] == 2  # max(2, samples // 4)
        assert len(near["filtered"]["p_read_within"]) == t["max_frames"]

    def test_resume_skips_finished_points(self, tmp_path):
        # back to back: the stored identity holds source digests, which other edits would change
        config = BenchConfig(out=tmp_path, quick=True, decoders=("classical",), end_to_end=False,
                             factors=("defocus",), samples=2, progress=False)
        first = run_bench(config)
        again = run_bench(config)
        assert first.results["timing"]["points_rendered"] == 3
        assert again.results["timing"]["points_rendered"] == 0
        assert (first.results["temporal"]["cells_rendered"], again.results["temporal"]["cells_rendered"]) == (4, 0)
        assert again.results["temporal"]["cells"] == first.results["temporal"]["cells"]
        assert again.results["timing"]["points_reused"] == 3
        assert again.results["sweeps"] == first.results["sweeps"]
        # an interrupted run: one point never written, a temporary file left behind
        victim = sorted((tmp_path / "points").glob("*.json"))[0]
        victim.rename(victim.with_name(f".{victim.name}.123.tmp"))
        resumed = run_bench(replace(config, temporal=False))
        assert resumed.results["timing"]["points_rendered"] == 1
        assert resumed.results["sweeps"] == first.results["sweeps"]
        assert not list((tmp_path / "points").glob(".*"))
        changed = run_bench(replace(config, samples=3, temporal=False))
        assert changed.results["timing"]["points_rendered"] == 3


class TestRunPoint:
    def test_deterministic_and_parallel(self, tiny_cnn, tmp_path):
        config = BenchConfig(out=tmp_path / "w2", decoders=("cnn",), weights={"cnn": tiny_cnn[0]}, end_to_end=False,
                             factors=("defocus",), quick=True, samples=3, workers=2, temporal=False, progress=False)
        parallel = run_bench(config)
        decoders = resolve_decoders(config)
        point = replace(NOMINAL, defocus_px=4.0)
        identity = point_identity(point, config, decoders, "", {})
        doc = run_point(PointTask(point, identity, 3, 0, tuple(decoders), None, tmp_path / "w1"))
        stored = next(p for p in parallel.results["sweeps"]["defocus"]["points"] if p["coords"]["defocus_px"] == 4.0)
        saved = json.loads((tmp_path / "w2" / "points" / f"{stored['hash'][:24]}.json").read_text())
        assert doc["samples"] == saved["samples"]

    def test_rows_are_read_as_perception_reads_them(self, tiny_cnn, tmp_path, monkeypatch):
        """A row under MIN_ROW_CONFIDENCE reads as not visible, as in the camera loop (not its argmax)."""
        from detectors import bench

        config = BenchConfig(out=tmp_path / "w", decoders=("cnn",), weights={"cnn": tiny_cnn[0]}, end_to_end=False,
                             factors=("defocus",), quick=True, samples=2, workers=1, temporal=False, progress=False)
        decoders = resolve_decoders(config)
        bench.worker_state(decoders, None)
        unsure = bench._STATE["decoders"]["cnn"]
        monkeypatch.setattr(unsure, "predict_proba", lambda crops: np.full((len(crops), 8, 7), 1 / 7, np.float32))
        identity = point_identity(NOMINAL, config, decoders, "", {})
        doc = run_point(PointTask(NOMINAL, identity, 2, 0, tuple(decoders), None, tmp_path / "w1"))
        seen = [r for r in doc["samples"] if r["in_view"]]
        assert seen and all(r["pred"]["cnn"] == "66666666" for r in seen)  # 6: not visible


class TestCli:
    def _parse(self, argv):
        from detectors import bench_cli

        p = argparse.ArgumentParser()
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--json", action="store_true")
        bench_cli.add_arguments(p)
        return bench_cli.config_from_args(p.parse_args(argv))

    def test_parse(self, tmp_path):
        c = self._parse(["--out", str(tmp_path), "--quick", "--decoders", "cnn,vgg16", "--weights", "vgg16=v.st",
                         "--factors", "distance,ambient", "--samples", "3", "--no-detector", "--seed", "4"])
        assert c.decoders == ("cnn", "vgg16") and str(c.weights["vgg16"]) == "v.st"
        assert c.factors == ("distance", "ambient") and c.samples == 3 and not c.end_to_end and c.seed == 4

    def test_detector_flags_exclusive(self, tmp_path):
        with pytest.raises(ConfigError, match="exclude each other"):
            self._parse(["--out", str(tmp_path), "--detector", "y.pt", "--no-detector"])
        with pytest.raises(ConfigError, match="--detector-imgsz and --no-detector exclude each other"):
            self._parse(["--out", str(tmp_path), "--detector-imgsz", "416", "--no-detector"])
        assert self._parse(["--out", str(tmp_path), "--detector-imgsz", "416"]).detector_imgsz == 416

    def test_mirror_filter_flags(self, tmp_path):
        out = ["--out", str(tmp_path)]
        assert self._parse(out).mirror_filter == "shipped"
        assert self._parse([*out, "--no-mirror-filter"]).mirror_filter is None
        assert self._parse([*out, "--mirror-filter", "m.onnx"]).mirror_filter == "m.onnx"
        with pytest.raises(ConfigError, match="exclude each other"):
            self._parse([*out, "--mirror-filter", "m.onnx", "--no-detector"])
        with pytest.raises(SystemExit):
            self._parse([*out, "--mirror-filter", "m.onnx", "--no-mirror-filter"])

    @pytest.mark.parametrize(("argv", "text"), [
        (["--decoders", "nope"], "unknown decoder(s) nope"),
        (["--factors", "fog"], "unknown factor(s) fog"),
        (["--decoders", "vgg16", "--no-detector"], "vgg16 has no shipped weights"),
    ])
    def test_user_errors_exit_2(self, tmp_path, capsys, argv, text):
        from ledcomm.cli import main

        assert main(["bench", "--out", str(tmp_path / "b"), *argv]) == 2
        err = capsys.readouterr().err
        assert text in err and "Traceback" not in err
        assert not (tmp_path / "b").exists()

    def test_an_out_that_is_a_file(self, tmp_path, capsys):
        from ledcomm.cli import main

        (tmp_path / "file").write_text("x")
        for out in (tmp_path / "file", tmp_path / "file" / "b"):
            assert main(["bench", "--out", str(out), "--quick", "--decoders", "classical", "--no-detector"]) == 2
            err = capsys.readouterr().err
            assert "bench output folder" in err and "is a file, not a folder" in err and "Traceback" not in err

    def test_json_run(self, tmp_path, capsys):
        from ledcomm.cli import main

        argv = ["bench", "--out", str(tmp_path), "--quick", "--decoders", "classical", "--no-detector",
                "--no-temporal", "--factors", "jpeg", "--samples", "1", "--json"]
        assert main(argv) == 0
        data = json.loads(capsys.readouterr().out)
        assert data["timing"]["points_rendered"] == 3 and data["summary"].endswith("summary.md")
        assert isinstance(data["channel_check_passed"], bool)
        assert str(tmp_path / "channel.json") in data["files"]

    def test_bad_weights_item(self, tmp_path, capsys):
        from ledcomm.cli import main

        with pytest.raises(SystemExit) as exit_:
            main(["bench", "--out", str(tmp_path), "--weights", "vgg16"])
        assert exit_.value.code == 2
        assert "expected NAME=PATH" in capsys.readouterr().err


class TestEndToEnd:
    @pytest.mark.parametrize("mirror", [None, "shipped onnx"])
    def test_detector_path(self, tiny_detector, tmp_path, mirror):
        # the session's barely trained YOLO (tests/detectors/conftest.py): real boxes or none, never a crash
        from detectors.shipped import MIRROR_ONNX

        _, onnx = tiny_detector
        mirror = None if mirror is None else MIRROR_ONNX
        imgsz = None if mirror is None else 96  # the second run also asks for an input size
        config = BenchConfig(out=tmp_path, quick=True, decoders=("classical",), detector=onnx, mirror_filter=mirror,
                             detector_imgsz=imgsz, factors=("reflection",), samples=2, progress=False)
        result = run_bench(config)
        points = result.results["sweeps"]["reflection"]["points"]
        fp = [p["metrics"]["end_to_end"]["reflection_false_positive_rate"] for p in points]
        assert [r["n"] for r in fp] == [0, 2, 2]  # the mirror image is in view only on a glossy wall
        assert all(0.0 <= r["value"] <= 1.0 for r in fp[1:])
        point = points[0]["metrics"]
        recall = point["end_to_end"]["detection_recall"]
        assert recall["n"] == point["in_view"] == 2 and 0.0 <= recall["value"] <= 1.0
        success = point["end_to_end"]["decoders"]["classical"]["message_success"]["value"]
        assert success <= recall["value"]
        assert result.results["detector"]["sha256"] and result.results["temporal"]["end_to_end"]
        model = ChannelModel.load(tmp_path / "channel.json")
        assert "behind the detector" in model.source and 0.0 <= model.nominal_detect <= 1.0
        assert ("through the mirror-image filter" in model.source) == (mirror is not None)
        assert result.results["detector"]["mirror_filter"] == (None if mirror is None else str(MIRROR_ONNX))
        assert ("+mirror:" in result.results["detector"]["sha256"]) == (mirror is not None)
        assert result.results["detector"]["imgsz"] == imgsz and ("at imgsz 96" in model.source) == (imgsz is not None)


def test_a_folder_of_someone_elses_files_is_not_written_into(tmp_path):
    from ledcomm.errors import OutputError

    (tmp_path / "summary.md").write_text("my notes")
    with pytest.raises(OutputError, match="no earlier run of this command"):
        run_bench(BenchConfig(out=tmp_path, quick=True, decoders=("classical",), end_to_end=False))
    assert (tmp_path / "summary.md").read_text() == "my notes" and not (tmp_path / "points").exists()
