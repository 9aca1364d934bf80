"""Tests of detectors/train_decoder.py: tiny real training learns, is seeded, and never overwrites good weights."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from datasets.crops import CORNER_GEOMETRY, TAPERED_GEOMETRY
from datasets.manifest import crop_geometry
from detectors.decoder_config import DecoderConfig
from detectors.network_decoder import TorchDecoder, load_network
from detectors.train_decoder import TrainConfig, augment_batch, load_crops, train_decoder
from ledcomm.errors import ConfigError, DatasetError, OutputError, WeightsError


def _recut_copy(dataset, out, geometry):
    """A copy of `dataset` whose crops are cut with `geometry`, its card saying so."""
    import json

    from datasets.crops import crop_tower
    from datasets.io import read_png, write_png
    from datasets.records import crop_records

    shutil.copytree(dataset, out)
    for split in ("train", "val"):
        for r in crop_records(out, split):
            write_png(out / "crops" / split / r["crop"], crop_tower(read_png(out / "images" / split / r["image"]),
                                                                     r["box"], geometry))
    from datasets.io import sha256_file

    card = json.loads((out / "manifest.json").read_text())
    card["recropped"] = {"crop_geometry": geometry.to_dict()}
    card["files"] = {rel: sha256_file(out / rel) for rel in card["files"]}  # the new crops, as a re-cut lists them
    (out / "manifest.json").write_text(json.dumps(card))
    return out


class TestTrainDecoder:
    def test_learning_happened(self, tiny_decoder, dataset):
        history = tiny_decoder.history
        assert history[-1]["train_loss"] < 0.1 * history[0]["train_loss"]  # it fits the training crops
        best = history[tiny_decoder.best_epoch - 1]
        assert best["row_accuracy"] > 1 / 7 + 0.1  # held-out rows beat chance (7 classes)
        # the saved checkpoint is the best epoch's: it scores the recorded validation accuracy again
        val = load_crops(dataset, "val")
        pred = TorchDecoder.load(tiny_decoder.weights).decode(val.images).symbols
        scored = val.heights_px >= 24 if (val.heights_px >= 24).any() else np.ones(len(val), bool)
        assert (pred[scored] == val.rows[scored]).mean() == pytest.approx(best["row_accuracy"], abs=1e-6)
        assert tiny_decoder.weights.with_suffix(".json").is_file()
        report = tiny_decoder.weights.with_suffix(".train.json").read_text()

        def refuse(name):
            raise ValueError(f"{name} is not JSON")

        assert json.loads(report, parse_constant=refuse)["best_epoch"] == tiny_decoder.best_epoch  # strict JSON

    def test_seeded(self, dataset, tmp_path):
        config = TrainConfig(epochs=1, batch_size=16, seed=11)
        a = train_decoder(dataset, tmp_path / "a", config, progress=False)
        b = train_decoder(dataset, tmp_path / "b", config, progress=False)
        sa, sb = load_network(a.weights).state_dict(), load_network(b.weights).state_dict()
        assert all(torch.equal(sa[k], sb[k]) for k in sa)

    def test_warm_start(self, tiny_decoder, dataset, tmp_path):
        fresh = train_decoder(dataset, tmp_path / "fresh", TrainConfig(epochs=1, augment=False), progress=False)
        warm = train_decoder(dataset, tmp_path / "warm", TrainConfig(epochs=1, augment=False,
                                                                     init=tiny_decoder.weights), progress=False)
        assert warm.history[0]["train_loss"] < 0.5 * fresh.history[0]["train_loss"]

    def test_warm_start_needs_same_network(self, tiny_decoder, dataset, tmp_path):
        from detectors.cnn import build_network
        from detectors.decoder_config import DecoderConfig
        from detectors.network_decoder import save_network

        other = save_network(build_network(DecoderConfig(width=32)), tmp_path / "wide")
        with pytest.raises(ConfigError, match=r"--init .*: another network than this training's: width 32 "
                                              r"\(this training: 16\)"):
            train_decoder(dataset, tmp_path / "x", TrainConfig(epochs=1, init=other), progress=False)
        export = tmp_path / "x.onnx"
        export.write_bytes(b"onnx")
        with pytest.raises(WeightsError, match="torch loads a .safetensors file"):
            train_decoder(dataset, tmp_path / "x", TrainConfig(epochs=1, init=export), progress=False)

    def test_warm_start_from_a_narrower_cnn_widens_it(self, tiny_decoder, dataset, tmp_path):
        config = TrainConfig(epochs=1, augment=False, width=24, seed=2)
        fresh = train_decoder(dataset, tmp_path / "fresh", config, progress=False)
        wide = train_decoder(dataset, tmp_path / "wide", TrainConfig(**{**vars(config), "init": tiny_decoder.weights}),
                             progress=False)
        assert load_network(wide.weights).config.width == 24
        assert wide.history[0]["train_loss"] < 0.5 * fresh.history[0]["train_loss"]  # it started from what it knew

    def test_half_weights_are_half_the_file_and_read_the_same_rows(self, tiny_decoder, dataset, tmp_path):
        import json

        from safetensors import safe_open

        config = TrainConfig(epochs=1, augment=False, init=tiny_decoder.weights, half_weights=True)
        half = train_decoder(dataset, tmp_path / "half", config, progress=False)
        with safe_open(half.weights, "pt") as f:
            dtypes = {f.get_slice(k).get_dtype() for k in f.keys()}
        assert dtypes == {"F16", "I64"}  # floats halved; batch-norm counters stay integers
        assert half.weights.stat().st_size < 0.55 * tiny_decoder.weights.stat().st_size
        report = json.loads(half.weights.with_suffix(".train.json").read_text())["half_weights"]
        assert report["rows"] == 8 * load_crops(dataset, "val").rows.shape[0]
        assert report["rows_changed"] <= 0.01 * report["rows"]
        assert abs(report["row_accuracy"] - half.best["row_accuracy"]) <= 0.01
        assert load_network(half.weights).body.trunk[0][0].weight.dtype == torch.float32

    def test_visibility_loss_trains_the_row_heads_and_is_not_saved(self, tiny_decoder, dataset, tmp_path):
        config = TrainConfig(epochs=4, augment=False, init=tiny_decoder.weights, seed=4, lr=5e-4, patience=4)
        plain = train_decoder(dataset, tmp_path / "plain", config, progress=False)
        vis = train_decoder(dataset, tmp_path / "vis", TrainConfig(**{**vars(config), "visibility_weight": 2.0}),
                            progress=False)
        a, b = load_network(plain.weights).state_dict(), load_network(vis.weights).state_dict()
        assert a.keys() == b.keys()  # the auxiliary head stays behind
        assert not all(torch.equal(a[k], b[k]) for k in a)  # and it changed what the network learnt
        losses = [h["train_visibility_loss"] for h in vis.history]
        assert losses[-1] < losses[0]  # the head learnt the rows' visible shares
        assert "train_visibility_loss" not in plain.history[0]

    def test_visibility_weight_checked(self):
        for bad in (-0.1, float("nan"), float("inf")):
            with pytest.raises(ConfigError, match="visibility_weight must be a finite number >= 0"):
                TrainConfig(visibility_weight=bad)

    def test_records_the_datasets_crop_geometry(self, tiny_decoder, dataset):
        assert load_network(tiny_decoder.weights).config.crop_geometry == crop_geometry(dataset)

    def test_warm_start_from_crops_cut_another_way_learns_the_datas(self, dataset, tmp_path):
        from detectors.cnn import build_network
        from detectors.decoder_config import DecoderConfig
        from detectors.network_decoder import save_network

        old = save_network(build_network(DecoderConfig(crop_geometry=TAPERED_GEOMETRY)), tmp_path / "old")
        out = train_decoder(dataset, tmp_path / "new", TrainConfig(epochs=1, init=old), progress=False)
        assert crop_geometry(dataset) != TAPERED_GEOMETRY
        assert load_network(out.weights).config.crop_geometry == crop_geometry(dataset)

    def test_a_dataset_changed_since_its_card_is_not_trained_on(self, dataset, tmp_path):
        changed = tmp_path / "changed"
        shutil.copytree(dataset, changed)
        a, b = sorted((changed / "crops" / "train").glob("*.png"))[:2]
        a.write_bytes(b.read_bytes())  # one crop swapped for another: its label no longer fits it
        with pytest.raises(DatasetError, match=f"{a}: content differs from the dataset card"):
            train_decoder(changed, tmp_path / "w", TrainConfig(epochs=1), progress=False)
        assert not (tmp_path / "w.safetensors").exists()

    def test_datasets_cut_differently_are_refused_unless_cut_again(self, dataset, tmp_path):
        other = _recut_copy(dataset, tmp_path / "other", TAPERED_GEOMETRY)
        with pytest.raises(DatasetError, match="train on datasets cut the same way"):
            train_decoder([dataset, other], tmp_path / "x", TrainConfig(epochs=1), progress=False)
        out = train_decoder([dataset, other], tmp_path / "y", TrainConfig(epochs=1, crops="tapered"), progress=False)
        assert load_network(out.weights).config.crop_geometry == TAPERED_GEOMETRY
        out = train_decoder([dataset, other], tmp_path / "z", TrainConfig(epochs=1, crops="corners"), progress=False)
        assert load_network(out.weights).config.crop_geometry == CORNER_GEOMETRY

    def test_unknown_crops(self):
        with pytest.raises(ConfigError, match="allowed: dataset, default, tapered, corners"):
            TrainConfig(crops="square")

    def test_load_crops_cuts_again_for_another_geometry(self, dataset, tmp_path):
        from datasets.crops import crop_tower
        from datasets.io import read_png
        from datasets.records import crop_records

        records = crop_records(dataset, "val")
        again = load_crops(dataset, "val", geometry=TAPERED_GEOMETRY)
        expected = [crop_tower(read_png(dataset / "images" / "val" / r["image"]), r["box"], TAPERED_GEOMETRY)
                    for r in records]
        assert np.array_equal(again.images, np.stack(expected))
        stored = load_crops(dataset, "val")
        assert np.array_equal(load_crops(dataset, "val", geometry=crop_geometry(dataset)).images, stored.images)
        # the same crops as a dataset cut that way from the start holds
        other = _recut_copy(dataset, tmp_path / "other", TAPERED_GEOMETRY)
        assert np.array_equal(load_crops(other, "val").images, again.images)
        assert np.array_equal(load_crops(other, "val", geometry=crop_geometry(dataset)).images, stored.images)

    def test_failed_run_keeps_good_weights(self, tiny_decoder, dataset, tmp_path):
        good = tmp_path / "good.safetensors"
        shutil.copyfile(tiny_decoder.weights, good)
        shutil.copyfile(tiny_decoder.weights.with_suffix(".json"), good.with_suffix(".json"))
        before = good.read_bytes()
        broken = tmp_path / "broken"
        shutil.copytree(dataset, broken)
        (broken / "crops" / "val.jsonl").write_text("{not json\n")
        with pytest.raises(DatasetError, match=r"val\.jsonl: content differs from the dataset card"):
            train_decoder(broken, good, TrainConfig(epochs=1), progress=False)
        assert good.read_bytes() == before

    @pytest.mark.parametrize("beside, text", [(".json", '{"format": "ledcomm-dataset", "counts": {}}'),
                                              (".json", "my notes"), (".train.json", '{"mine": true}')])
    def test_a_file_of_someone_elses_where_the_config_or_report_goes_is_never_overwritten(
            self, dataset, tmp_path, beside, text):
        out = tmp_path / "manifest.safetensors"
        theirs = out.with_suffix(beside)
        theirs.write_text(text)
        with pytest.raises(OutputError, match=f"{theirs.name} is not a decoder"):
            train_decoder(dataset, out, TrainConfig(epochs=1), progress=False)
        assert theirs.read_text() == text and not out.exists()

    def test_a_decoders_own_config_and_report_beside_the_weights_are_replaced(self, tiny_decoder, dataset, tmp_path):
        out = tmp_path / "again.safetensors"
        shutil.copyfile(tiny_decoder.weights.with_suffix(".json"), out.with_suffix(".json"))
        shutil.copyfile(tiny_decoder.weights.with_suffix(".train.json"), out.with_suffix(".train.json"))
        result = train_decoder(dataset, out, TrainConfig(epochs=1, seed=5), progress=False)
        assert json.loads(out.with_suffix(".train.json").read_text())["config"]["seed"] == 5
        assert result.weights == out

    def _killed_in_epoch(self, monkeypatch, epoch: int) -> None:
        """Make the next training run die (KeyboardInterrupt) while validating epoch `epoch`."""
        import detectors.train_decoder as td

        real, calls = td._predict, []

        def dying(*args, **kwargs):
            calls.append(1)
            if len(calls) == epoch:
                raise KeyboardInterrupt
            return real(*args, **kwargs)

        monkeypatch.setattr(td, "_predict", dying)

    @pytest.mark.parametrize("visibility_weight", [0.0, 1.5])  # with the auxiliary head, it is resumed too
    def test_killed_run_resumes_to_the_same_weights(self, dataset, tmp_path, monkeypatch, capsys, visibility_weight):
        config = TrainConfig(epochs=3, batch_size=16, seed=5, patience=3, visibility_weight=visibility_weight)
        whole = train_decoder(dataset, tmp_path / "whole", config, progress=False)
        out = tmp_path / "resumed.safetensors"
        with monkeypatch.context() as m:
            self._killed_in_epoch(m, 2)
            with pytest.raises(KeyboardInterrupt):
                train_decoder(dataset, out, config, progress=False)
        resume = tmp_path / ".resumed.resume.safetensors"
        assert resume.is_file() and not out.exists()
        resumed = train_decoder(dataset, out, config, progress=False)
        assert "resuming after epoch 1 of 3" in capsys.readouterr().err
        sa, sb = load_network(whole.weights).state_dict(), load_network(resumed.weights).state_dict()
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
        strip = [{k: v for k, v in h.items() if k != "seconds"} for h in whole.history]
        assert [{k: v for k, v in h.items() if k != "seconds"} for h in resumed.history] == strip
        assert resumed.best_epoch == whole.best_epoch and not resume.exists()

    def test_a_run_killed_between_publishing_the_weights_and_their_config_leaves_whole_weights(
            self, tiny_decoder, dataset, tmp_path, monkeypatch, capsys):
        import detectors.train_decoder as td

        out = tmp_path / "w.safetensors"
        shutil.copyfile(tiny_decoder.weights, out)  # an earlier checkpoint of another width, config beside it
        shutil.copyfile(tiny_decoder.weights.with_suffix(".json"), out.with_suffix(".json"))
        before = load_network(out).config.width
        config = TrainConfig(epochs=1, batch_size=16, seed=3, width=2 * before)
        self._killed_publishing(monkeypatch, dataset, out, config, out.with_suffix(".json"))  # weights moved
        net = load_network(out)  # the stale JSON beside it is not read: the weights hold their own config
        assert net.config.width == config.width != before
        trained = out.read_bytes()
        ran = []
        with monkeypatch.context() as m:
            m.setattr(td, "_predict", lambda *a, **k: ran.append(1))  # a second training would call it
            again = train_decoder(dataset, out, config, progress=False)  # it finishes the publishing
        assert "finished publishing" in capsys.readouterr().err and not ran
        assert out.read_bytes() == trained and again.best_epoch == 1 and len(again.history) == 1
        beside = DecoderConfig.from_json(json.loads(out.with_suffix(".json").read_text()))
        assert beside == load_network(out).config  # the JSON beside caught up
        assert json.loads(out.with_suffix(".train.json").read_text())["history"] == again.history
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no resume, no note

    def _killed_publishing(self, monkeypatch, dataset, out: Path, config: TrainConfig, at: Path) -> None:
        """Run a training that dies (KeyboardInterrupt) while publishing, as a file is about to be moved onto `at`."""
        import detectors.train_decoder as td

        real = td.os.replace

        def dying(src, dst):
            if Path(dst) == at:
                raise KeyboardInterrupt
            real(src, dst)

        with monkeypatch.context() as m:
            m.setattr(td.os, "replace", dying)
            with pytest.raises(KeyboardInterrupt):
                train_decoder(dataset, out, config, progress=False)

    def test_a_run_killed_while_exporting_onnx_is_finished_without_training(self, dataset, tmp_path, monkeypatch,
                                                                               capsys):
        import detectors.network_decoder as nd
        import detectors.train_decoder as td

        out = tmp_path / "w.safetensors"
        config = TrainConfig(epochs=1, batch_size=16, seed=3)
        with monkeypatch.context() as m:
            m.setattr(nd, "export_onnx", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
            with pytest.raises(KeyboardInterrupt):
                train_decoder(dataset, out, config, progress=False, export_onnx=True)
        assert out.is_file() and not out.with_suffix(".onnx").exists()
        trained, ran = out.read_bytes(), []
        with monkeypatch.context() as m:
            m.setattr(td, "_predict", lambda *a, **k: ran.append(1))  # a second training would call it
            again = train_decoder(dataset, out, config, progress=False, export_onnx=True)
        assert "finished publishing" in capsys.readouterr().err and not ran and out.read_bytes() == trained
        assert again.onnx == out.with_suffix(".onnx") and again.onnx.is_file()
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []

    def test_a_note_that_names_other_weights_is_not_finished(self, dataset, tmp_path, monkeypatch, capsys):
        out = tmp_path / "w.safetensors"
        config = TrainConfig(epochs=1, batch_size=16, seed=3)
        self._killed_publishing(monkeypatch, dataset, out, config, out)  # before the weights moved
        assert (tmp_path / ".w.publish.json").is_file() and not out.exists()
        (tmp_path / ".w.partial.safetensors").unlink()  # the staged weights are gone: nothing to publish
        again = train_decoder(dataset, out, config, progress=False)
        assert "finished publishing" not in capsys.readouterr().err and again.best_epoch == 1 and out.is_file()

    def test_staged_weights_that_are_not_the_noted_ones_never_replace_good_weights(self, dataset, tmp_path,
                                                                                    monkeypatch):
        out = tmp_path / "w.safetensors"
        train_decoder(dataset, out, TrainConfig(epochs=1, batch_size=16, seed=1), progress=False)
        good = out.read_bytes()
        config = TrainConfig(epochs=1, batch_size=16, seed=3)
        self._killed_publishing(monkeypatch, dataset, out, config, out)  # before the weights moved
        staged = tmp_path / ".w.partial.safetensors"
        staged.write_bytes(staged.read_bytes()[:300])  # something else where the noted weights were
        with pytest.raises(WeightsError):
            train_decoder(dataset, out, config, progress=False)
        assert out.read_bytes() == good

    def test_resume_state_of_other_settings_is_not_used(self, dataset, tmp_path, monkeypatch, capsys):
        out = tmp_path / "w.safetensors"
        with monkeypatch.context() as m:
            self._killed_in_epoch(m, 2)
            with pytest.raises(KeyboardInterrupt):
                train_decoder(dataset, out, TrainConfig(epochs=2, batch_size=16, seed=1), progress=False)
        result = train_decoder(dataset, out, TrainConfig(epochs=2, batch_size=16, seed=2), progress=False)
        assert "from other settings or data: starting afresh" in capsys.readouterr().err
        assert [h["epoch"] for h in result.history] == [1, 2]

    def test_a_diverging_run_stops_and_keeps_the_good_weights(self, dataset, tmp_path):
        out = tmp_path / "w.safetensors"
        train_decoder(dataset, out, TrainConfig(epochs=1, batch_size=16, seed=1), progress=False)
        good = out.read_bytes()
        with pytest.raises(ConfigError, match=r"diverged in epoch 1 \(loss (nan|inf|-inf)\); try a lower --lr"):
            train_decoder(dataset, out, TrainConfig(epochs=2, batch_size=16, lr=1e30, seed=1), progress=False)
        assert out.read_bytes() == good and load_network(out) is not None

    def test_missing_crop_image(self, dataset, tmp_path):
        broken = tmp_path / "broken"
        shutil.copytree(dataset, broken)
        next((broken / "crops" / "train").glob("*.png")).unlink()
        with pytest.raises(DatasetError, match="crop image missing"):
            load_crops(broken, "train")

    def test_invalid_config(self):
        with pytest.raises(ConfigError, match="epochs must be >= 1"):
            TrainConfig(epochs=0)


class TestAugment:
    def test_shape_range_and_seed(self):
        x = torch.rand(4, 3, 96, 32) * 255
        a = augment_batch(x, torch.Generator().manual_seed(0))
        b = augment_batch(x, torch.Generator().manual_seed(0))
        assert a.shape == x.shape and torch.equal(a, b)
        assert float(a.min()) >= 0.0 and float(a.max()) <= 255.0
        assert not np.allclose(a.numpy(), x.numpy())
