"""Tests of detectors/row_confidence.py: choosing the row-confidence threshold on validation crops."""

import json
import shutil

import pytest

from detectors.evaluate import evaluate_decoder
from detectors.network_decoder import TorchDecoder
from detectors.row_confidence import choose, group_name, main, sweep
from ledcomm.errors import ConfigError, DatasetError


@pytest.fixture(scope="module")
def two_presets(dataset, tmp_path_factory):
    """`dataset` and a copy whose card says `hard`: two presets of the same crops."""
    other = tmp_path_factory.mktemp("row_confidence") / "hard"
    shutil.copytree(dataset, other)
    card = json.loads((other / "manifest.json").read_text())
    card["preset"] = "hard"
    (other / "manifest.json").write_text(json.dumps(card))
    return dataset, other


def _result(wrong_by_preset, thresholds=(0.5, 0.6, 0.7)):
    return {"thresholds": list(thresholds),
            "presets": {name: {"at": [{"wrong_passing_per_crop": w} for w in wrongs]}
                        for name, wrongs in wrong_by_preset.items()}}


def test_group_name_names_a_config_file_once_however_its_path_is_spelled(dataset, tmp_path):
    folders = []
    for k, preset in enumerate(("configs/render/close_nominal.yaml", "/elsewhere/close_nominal.yaml", "nominal")):
        folder = tmp_path / f"set{k}"
        shutil.copytree(dataset, folder)
        card = json.loads((folder / "manifest.json").read_text())
        card["preset"] = preset
        (folder / "manifest.json").write_text(json.dumps(card))
        folders.append(folder)
    assert group_name(folders[:2]) == "close_nominal"
    assert group_name(folders) == "close_nominal+nominal"


class TestSweep:
    def test_matches_evaluate_at_each_threshold_per_preset(self, two_presets, tiny_decoder):
        dec = TorchDecoder.load(tiny_decoder.weights)
        out = sweep(dec, [[two_presets[0]], [two_presets[1]]], thresholds=[0.0, 0.5, 0.9], split="val")
        assert sorted(out["presets"]) == ["hard", "nominal"]
        for k, t in enumerate(out["thresholds"]):
            ref = evaluate_decoder(dec, two_presets[0], split="val", min_row_confidence=t)
            wrong = ref["details"]["wrong_message_passing_check_per_crop"]
            for preset in ("nominal", "hard"):
                at = out["presets"][preset]["at"][k]
                assert at["threshold"] == t
                assert at["message_accuracy"] == pytest.approx(ref["message_accuracy"], nan_ok=True)
                assert at["wrong_passing_per_crop"] == pytest.approx(wrong["value"])
                assert at["wrong_passing"] == round(wrong["value"] * wrong["n"])
        assert out["presets"]["nominal"]["scored_crops"] == ref["details"]["crops"] > 0

    @pytest.mark.parametrize("kwargs, error, text", [
        ({"thresholds": [1.5]}, ConfigError, "thresholds must be"),
        ({"thresholds": []}, ConfigError, "thresholds must be"),
        ({"split": "test"}, ConfigError, "split 'test'"),
    ])
    def test_bad_arguments(self, dataset, tiny_decoder, kwargs, error, text):
        with pytest.raises(error, match=text):
            sweep(TorchDecoder.load(tiny_decoder.weights), [[dataset]], **kwargs)

    def test_bad_groups(self, two_presets, tiny_decoder, tmp_path):
        dec = TorchDecoder.load(tiny_decoder.weights)
        with pytest.raises(DatasetError, match="manifest.json"):
            sweep(dec, [[tmp_path]])
        for groups in ([], [[two_presets[0]], []]):
            with pytest.raises(ConfigError, match="at least one group of dataset folders, none empty"):
                sweep(dec, groups)
        with pytest.raises(ConfigError, match="two groups are both 'nominal'"):
            sweep(dec, [[two_presets[0]], [two_presets[0]]])
        both = sweep(dec, [list(two_presets)], thresholds=[0.5])
        assert list(both["presets"]) == ["hard+nominal"]
        assert both["presets"]["hard+nominal"]["scored_crops"] == 2 * sweep(dec, [[two_presets[0]]], [0.5])[
            "presets"]["nominal"]["scored_crops"]


    def test_thresholds_are_sorted_so_choose_names_the_smallest(self, dataset, tiny_decoder):
        out = sweep(TorchDecoder.load(tiny_decoder.weights), [[dataset]], thresholds=[0.9, 0.0, 0.9, 0.5])
        assert out["thresholds"] == [0.0, 0.5, 0.9]
        assert [a["threshold"] for a in out["presets"]["nominal"]["at"]] == [0.0, 0.5, 0.9]

    def test_group_without_scored_crops_is_refused(self, dataset, tiny_decoder, tmp_path):
        small = tmp_path / "small"
        shutil.copytree(dataset, small)
        for split in ("train", "val"):
            path = small / "crops" / f"{split}.jsonl"
            rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
            path.write_text("".join(json.dumps({**r, "height_px": 10.0}) + "\n" for r in rows))
        with pytest.raises(DatasetError, match="no scored crops"):
            sweep(TorchDecoder.load(tiny_decoder.weights), [[small]])


class TestChoose:
    def test_smallest_threshold_every_preset_meets(self):
        assert choose(_result({"nominal": [0.0, 0.0, 0.0], "hard": [0.004, 0.001, 0.0]})) == 0.6
        assert choose(_result({"nominal": [0.002, 0.0, 0.0], "hard": [0.0, 0.0, 0.0]})) == 0.6
        assert choose(_result({"nominal": [0.0, 0.0, 0.0]})) == 0.5

    def test_none_when_no_threshold_meets(self):
        assert choose(_result({"nominal": [0.0, 0.0, 0.0], "hard": [0.01, 0.005, 0.002]})) is None
        assert choose(_result({"hard": [0.01, 0.005, 0.002]}), target=0.002) == 0.7


def test_cli_prints_the_table_and_writes_json(two_presets, tiny_decoder, tmp_path, capsys):
    out = tmp_path / "sweep.json"
    args = ["--data", str(two_presets[0]), "--data", str(two_presets[1]), "--weights", str(tiny_decoder.weights),
            "--thresholds", "0.5", "0.9", "--out", str(out)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "smallest threshold meeting 0.10 % in every group" in text and "nominal" in text and "hard" in text
    data = json.loads(out.read_text())
    assert data["thresholds"] == [0.5, 0.9] and data["chosen"] == choose(data)
    assert main(["--data", str(tmp_path), "--weights", str(tiny_decoder.weights)]) == 2
    assert "error:" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--data", str(two_presets[0]), "--target", "2"])
