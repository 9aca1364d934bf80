"""Tests of datasets/cli.py through the real `ledcomm` entry point (`ledcomm render`)."""

import json

import numpy as np
import pytest
import yaml

from datasets.io import read_png
from datasets.manifest import load_manifest, verify_dataset
from datasets.yolo import check_yolo_folder
from ledcomm.cli import main


def render(capsys, *argv):
    code = main(["render", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def small_yaml(tmp_path_factory):
    """A config file: the nominal preset at 160x120 (the size of the session dataset)."""
    path = tmp_path_factory.mktemp("cfg") / "small.yaml"
    path.write_text(yaml.safe_dump({"preset": "nominal", "name": "nominal", "camera": {"width": 160, "height": 120}}))
    return path


class TestRender:
    def test_json_summary_and_dataset(self, capsys, tmp_path, small_yaml):
        out = tmp_path / "ds"
        code, text, _ = render(capsys, "--out", out, "--images", 5, "--seed", 2, "--preset", small_yaml,
                               "--split", 0.6, "--json")
        assert code == 0
        summary = json.loads(text)
        assert summary["out"] == str(out) and summary["rendered"] == 5 and summary["seconds"] > 0
        assert sum(summary["counts"]["images"].values()) == 5
        verify_dataset(out)
        assert check_yolo_folder(out).images == summary["counts"]["images"]
        assert load_manifest(out)["spec"]["train_fraction"] == 0.6

        code, text, _ = render(capsys, "--out", out, "--images", 5, "--seed", 2, "--preset", small_yaml,
                               "--split", 0.6)
        assert code == 0 and "already complete" in text

        code, _, err = render(capsys, "--out", out, "--images", 5, "--seed", 3, "--preset", small_yaml,
                              "--split", 0.6)
        assert code == 2 and "differs in: seed" in err and "--overwrite" in err and "Traceback" not in err
        verify_dataset(out)

    def test_same_files_as_the_library(self, capsys, tmp_path, dataset, small_yaml):
        out = tmp_path / "ds"
        code, _, _ = render(capsys, "--out", out, "--images", 12, "--seed", 5, "--preset", small_yaml,
                            "--split", 0.75, "--workers", 2)
        assert code == 0
        for path in sorted(p for p in dataset.rglob("*") if p.is_file() and p.name not in ("manifest.json",
                                                                                            "data.yaml")):
            assert path.read_bytes() == (out / path.relative_to(dataset)).read_bytes(), path
        a, b = load_manifest(dataset), load_manifest(out)
        assert a["spec"] == b["spec"] and a["files"] == b["files"]

    def test_warns_about_an_empty_split(self, capsys, tmp_path, small_yaml):
        code, text, err = render(capsys, "--out", tmp_path / "ds", "--images", 2, "--split", 1.0,
                                 "--preset", small_yaml)
        assert code == 0 and "images train 2, val 0" in text
        assert "warning: no val images: YOLO training needs both splits" in err

    def test_preview_alone(self, capsys, tmp_path, small_yaml):
        sheet = tmp_path / "sheet.png"
        code, text, _ = render(capsys, "--preview", sheet, "--preset", small_yaml, "--images", 4, "--json")
        assert code == 0 and json.loads(text)["preview_samples"] == 4
        image = read_png(sheet)
        assert image.ndim == 3 and image.shape[0] >= 120 and image.shape[1] >= 160 and np.ptp(image) > 0
        assert [p.name for p in tmp_path.iterdir()] == ["sheet.png"]

    @pytest.mark.parametrize("argv, message", [
        ([], "give --out DIR to write a dataset and/or --preview FILE.png"),
        (["--out", "{tmp}/ds"], "--images: required with --out"),
        (["--out", "{tmp}/ds", "--images", "0"], "--images: must be >= 1, got 0"),
        (["--out", "{tmp}/ds", "--images", "2", "--workers", "0"], "--workers: must be >= 1"),
        (["--out", "{tmp}/ds", "--images", "2", "--split", "0"], r"--split: the train fraction must be in (0, 1]"),
        (["--out", "{tmp}/ds", "--images", "2", "--preset", "nope"], "unknown render preset 'nope'"),
        (["--out", "{tmp}/ds", "--images", "2", "--preset", "{tmp}/inverted.yaml"], "is inverted"),
        (["--out", "{tmp}/ds", "--images", "2", "--preset", "{tmp}/negative.yaml"], "sensor.blur_px: range [-1.0"),
        (["--out", "{tmp}/file/ds", "--images", "2"], "cannot write the output folder"),
        (["--out", "{tmp}/ds", "--images", "1000000000000"], "GB is free there (render fewer --images"),
        (["--out", "/proc/ds", "--images", "2"], "/proc/ds: cannot write the output folder"),
        (["--preview", "{tmp}/sheet.jpg"], "must end in .png"),
        (["--preview", "{tmp}/file/sheet.png"], "is a file, not a folder"),
        (["--preview", "{tmp}/file"], "must end in .png"),
        (["--preview", "/proc/sheet.png"], "cannot be written"),
        (["--out", "{tmp}/ds", "--images", "2", "--preview", "{tmp}/ds/images/train/000000.png"],
         "inside the dataset folder --out"),
        (["--out", "{tmp}/ds", "--images", "2", "--preview", "{tmp}/ds/../ds/sheet.png"], "inside the dataset folder"),
    ])
    def test_user_errors_exit_2_before_rendering(self, capsys, tmp_path, argv, message):
        (tmp_path / "file").write_text("x")
        (tmp_path / "inverted.yaml").write_text(yaml.safe_dump({"preset": "nominal",
                                                                "lighting": {"ambient": [1.2, 0.5]}}))
        (tmp_path / "negative.yaml").write_text(yaml.safe_dump({"preset": "nominal", "sensor": {"blur_px": [-1, 2]}}))
        code, out, err = render(capsys, *[a.format(tmp=tmp_path) for a in argv])
        assert code == 2 and out == ""
        assert message in err and err.count("\n") == 1 and "Traceback" not in err
        assert not (tmp_path / "ds").exists()

    def test_help_lists_options(self, capsys):
        with pytest.raises(SystemExit) as exit_:
            main(["render", "--help"])
        out = capsys.readouterr().out
        assert exit_.value.code == 0
        for option in ("--out", "--images", "--preset", "--workers", "--split", "--overwrite", "--preview", "--seed",
                       "--json"):
            assert option in out
