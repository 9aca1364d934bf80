"""Tests of detectors/cnn.py, decoder_config.py and network_decoder.py: shapes, safetensors, ONNX."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from datasets.crops import CORNER_GEOMETRY, DEFAULT_GEOMETRY, TAPERED_GEOMETRY
from detectors.cnn import build_network, widen
from detectors.decoder_config import UNRECORDED_GEOMETRY, DecoderConfig, read_config
from detectors.network_decoder import OnnxDecoder, TorchDecoder, export_onnx, load_network, save_network
from ledcomm.errors import ConfigError, WeightsError


@pytest.fixture(scope="module")
def saved_cnn(tmp_path_factory):
    torch.manual_seed(0)
    return save_network(build_network(DecoderConfig()), tmp_path_factory.mktemp("cnn") / "cnn")


def _trained_looking(config: DecoderConfig):
    """A network of `config` whose batch-norm statistics and biases are not their defaults, as after
    training: a copy or load that skips any tensor (a parameter or a buffer) shows."""
    torch.manual_seed(0)
    net = build_network(config)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-1, 1), m.running_var.uniform_(0.5, 2), m.bias.uniform_(-1, 1)
                m.num_batches_tracked.fill_(7)
    return net


class TestDecoderConfig:
    def test_round_trip(self):
        c = DecoderConfig(arch="vgg16", input_height=64, input_width=24 + 8)
        assert DecoderConfig.from_json(c.to_json()) == c

    @pytest.mark.parametrize(("kwargs", "message"), [
        ({"arch": "resnet"}, "allowed: cnn, vgg16"),
        ({"input_height": 90}, "multiple of 8"),
        ({"input_width": 30}, "multiple of 8"),
        ({"width": 2}, "width 2"),
        ({"input_height": 96.0}, "input_height 96.0: must be an integer"),  # a raw cv2 error at the first crop
        ({"width": 16.0}, "width 16.0: must be an integer"),  # a raw torch error when the network was built
        ({"input_height": "96"}, "input_height '96': must be an integer"),
        ({"arch": ["cnn"]}, "decoder arch"),
    ])
    def test_invalid(self, kwargs, message):
        with pytest.raises(ConfigError, match=message):
            DecoderConfig(**kwargs)

    def test_foreign_json(self):
        with pytest.raises(WeightsError, match="not a ledcomm LED decoder config"):
            DecoderConfig.from_json({"arch": "cnn"})

    def test_unknown_keys_are_named(self):
        doc = DecoderConfig().to_json() | {"input_heigth": 64}  # a typo must not leave the default in its place
        with pytest.raises(WeightsError, match=r"decoder config: unknown key\(s\) input_heigth; allowed: format, "):
            DecoderConfig.from_json(doc)

    def test_crop_geometry_defaults_to_the_datasets_at_the_input_size(self):
        assert DecoderConfig().crop_geometry == DEFAULT_GEOMETRY
        assert DecoderConfig(input_height=64, input_width=24).crop_geometry == replace(DEFAULT_GEOMETRY, height=64,
                                                                                        width=24)

    @pytest.mark.parametrize("geometry", [TAPERED_GEOMETRY, CORNER_GEOMETRY])
    def test_crop_geometry_round_trip(self, geometry):
        c = DecoderConfig(crop_geometry=geometry)
        assert DecoderConfig.from_json(json.loads(json.dumps(c.to_json()))) == c

    def test_config_written_before_geometries_reads_as_fixed_aspect_crops(self):
        old = DecoderConfig(input_height=64, input_width=24).to_json()
        del old["crop_geometry"]
        assert DecoderConfig.from_json(old).crop_geometry == replace(UNRECORDED_GEOMETRY, height=64, width=24)
        assert UNRECORDED_GEOMETRY == DEFAULT_GEOMETRY  # what the default was then, and is

    def test_geometry_of_another_size_is_refused(self):
        with pytest.raises(ConfigError, match="differs from the input size"):
            DecoderConfig(input_height=64, crop_geometry=DEFAULT_GEOMETRY)
        bad = DecoderConfig().to_json()
        bad["crop_geometry"]["aspect_taper"] = -1
        with pytest.raises(WeightsError, match="aspect_taper"):
            DecoderConfig.from_json(bad)

    @pytest.mark.parametrize("geometry", [TAPERED_GEOMETRY, CORNER_GEOMETRY])
    def test_decoders_carry_their_geometry(self, tmp_path, geometry):
        path = save_network(build_network(DecoderConfig(crop_geometry=geometry)), tmp_path / "net")
        assert TorchDecoder.load(path).geometry == geometry
        assert OnnxDecoder(export_onnx(path)).geometry == geometry


class TestNetworks:
    @pytest.mark.parametrize("arch", ["cnn", "vgg16"])
    def test_logit_shape(self, arch):
        net = build_network(DecoderConfig(arch=arch)).eval()
        with torch.no_grad():
            assert net(torch.zeros(2, 3, 96, 32)).shape == (2, 8, 7)

    def test_cnn_is_small(self):
        n = sum(p.numel() for p in build_network(DecoderConfig()).parameters())
        assert n < 1_500_000

    def test_widened_cnn_computes_what_it_did(self):
        net = _trained_looking(DecoderConfig(width=8)).eval()
        wide = widen(net, 12)
        assert wide.config == replace(net.config, width=12) and not wide.training
        x = torch.rand(4, 3, 96, 32) * 255
        with torch.no_grad():
            torch.testing.assert_close(wide(x), net(x), rtol=0, atol=1e-5)
        assert sum(p.numel() for p in wide.parameters()) > 1.5 * sum(p.numel() for p in net.parameters())

    def test_widen_refuses_what_it_cannot_grow(self):
        with pytest.raises(ConfigError, match="must be wider than its width 16"):
            widen(build_network(DecoderConfig()), 16)
        with pytest.raises(ConfigError, match="only a cnn decoder can be widened, not vgg16"):
            widen(build_network(DecoderConfig(arch="vgg16")), 32)


class TestSafetensors:
    def test_round_trip_gives_back_the_saved_network(self, tmp_path):
        net = _trained_looking(DecoderConfig())
        path = save_network(net, tmp_path / "cnn")
        saved, loaded = net.state_dict(), load_network(path).state_dict()
        assert list(loaded) == list(saved)
        for name, tensor in saved.items():
            assert loaded[name].dtype == tensor.dtype and torch.equal(loaded[name], tensor), name
        x = np.random.default_rng(0).integers(0, 256, (3, 96, 32, 3), dtype=np.uint8)
        a = TorchDecoder(net).predict_proba(x)
        np.testing.assert_array_equal(TorchDecoder.load(path).predict_proba(x), a)
        np.testing.assert_allclose(a.sum(-1), 1.0, atol=1e-5)
        assert read_config(path) == net.config

    def test_half_round_trip_gives_back_the_saved_network_rounded_to_float16(self, tmp_path):
        net = _trained_looking(DecoderConfig())
        path = save_network(net, tmp_path / "half", half=True)
        loaded = load_network(path).state_dict()
        # float16 storage: the float32 network read back holds each float tensor rounded to float16
        rounded = {k: v.half().float() if v.is_floating_point() else v for k, v in net.state_dict().items()}
        assert any(not torch.equal(rounded[k], v) for k, v in net.state_dict().items())  # the rounding shows
        for name, tensor in rounded.items():
            assert loaded[name].dtype == tensor.dtype and torch.equal(loaded[name], tensor), name
        reference = build_network(net.config)
        reference.load_state_dict(rounded)
        x = np.random.default_rng(0).integers(0, 256, (3, 96, 32, 3), dtype=np.uint8)
        expected = TorchDecoder(reference).predict_proba(x)
        np.testing.assert_array_equal(TorchDecoder.load(path).predict_proba(x), expected)

    def test_truncated_file(self, saved_cnn, tmp_path):
        bad = tmp_path / "cut.safetensors"
        bad.write_bytes(saved_cnn.read_bytes()[:1000])
        (tmp_path / "cut.json").write_text(saved_cnn.with_suffix(".json").read_text())
        with pytest.raises(WeightsError, match="truncated or not safetensors"):
            load_network(bad)

    def test_a_file_cut_inside_its_header_is_named_truncated_not_missing_its_config(self, saved_cnn, tmp_path):
        bad = tmp_path / "cut.safetensors"  # no JSON beside it: the header is where its config would be
        bad.write_bytes(saved_cnn.read_bytes()[:50])
        with pytest.raises(WeightsError, match="truncated or not safetensors"):
            load_network(bad)

    def test_weights_of_something_else_are_named(self, tmp_path):
        (tmp_path / "m.onnx").write_bytes(b"onnx")
        (tmp_path / "m.json").write_text(json.dumps({"format": "ledcomm-mirror-filter", "format_version": 1}))
        with pytest.raises(WeightsError, match=r"m.json: not a ledcomm LED decoder config"):
            read_config(tmp_path / "m.onnx")

    def test_foreign_file(self, tmp_path):
        bad = tmp_path / "x.safetensors"
        bad.write_bytes(b"PK\x03\x04 this is a zip, not safetensors")
        (tmp_path / "x.json").write_text(json.dumps(DecoderConfig().to_json()))
        with pytest.raises(WeightsError, match="truncated or not safetensors"):
            load_network(bad)

    def test_the_weights_carry_their_config_and_an_older_file_needs_the_one_beside_it(self, saved_cnn, tmp_path):
        from safetensors.torch import load, save

        lone = tmp_path / "lone.safetensors"
        lone.write_bytes(saved_cnn.read_bytes())
        assert load_network(lone).config == load_network(saved_cnn).config  # no JSON beside: the one inside
        older = tmp_path / "older.safetensors"  # written before the config went inside
        older.write_bytes(save(load(saved_cnn.read_bytes()), metadata={"format": "ledcomm-led-decoder"}))
        with pytest.raises(WeightsError, match="config .* not found"):
            load_network(older)
        broken = tmp_path / "broken.safetensors"
        broken.write_bytes(save(load(saved_cnn.read_bytes()), metadata={"config": "{not json"}))
        with pytest.raises(WeightsError, match="the config inside is not valid JSON"):
            load_network(broken)

    def test_nan_weights_are_refused(self, saved_cnn, tmp_path):
        from safetensors.torch import load, save

        state = load(saved_cnn.read_bytes())
        name = next(k for k, v in state.items() if v.is_floating_point())
        state[name] = torch.full_like(state[name], float("nan"))
        w = tmp_path / "nan.safetensors"
        w.write_bytes(save(state))
        (tmp_path / "nan.json").write_text(saved_cnn.with_suffix(".json").read_text())
        with pytest.raises(WeightsError, match=f"tensor {name} holds NaN or infinite values"):
            load_network(w)

    def test_weights_stored_as_integers_are_refused(self, saved_cnn, tmp_path):
        from safetensors.torch import load, save

        state = load(saved_cnn.read_bytes())
        name = next(k for k, v in state.items() if v.is_floating_point())
        state[name] = state[name].to(torch.int32)
        w = tmp_path / "ints.safetensors"
        w.write_bytes(save(state))
        (tmp_path / "ints.json").write_text(saved_cnn.with_suffix(".json").read_text())
        with pytest.raises(WeightsError, match=f"tensor {name} is stored as int32, the network needs float32"):
            load_network(w)

    def test_config_does_not_fit(self, saved_cnn, tmp_path):
        from safetensors.torch import load, save

        w = tmp_path / "w.safetensors"
        narrow = json.dumps(DecoderConfig(width=8).to_json())
        w.write_bytes(save(load(saved_cnn.read_bytes()), metadata={"config": narrow}))
        with pytest.raises(WeightsError, match="has shape"):
            load_network(w)


class TestOnnx:
    def test_export_matches_torch(self, saved_cnn):
        onnx_path = export_onnx(saved_cnn)
        x = np.random.default_rng(1).integers(0, 256, (5, 96, 32, 3), dtype=np.uint8)
        np.testing.assert_allclose(OnnxDecoder(onnx_path).logits(x), TorchDecoder.load(saved_cnn).logits(x),
                                   atol=1e-4)
        assert OnnxDecoder(onnx_path).decode(x[:1]).probs.shape == (1, 8, 7)

    def test_half_weights_export_is_smaller_and_reads_the_same_rows(self, saved_cnn, tmp_path):
        full = export_onnx(saved_cnn, tmp_path / "full.onnx")
        half = export_onnx(saved_cnn, tmp_path / "half.onnx", half_weights=True)
        assert half.stat().st_size < 0.6 * full.stat().st_size
        assert sorted(p.name for p in tmp_path.iterdir()) == ["full.json", "full.onnx", "half.json", "half.onnx"]
        x = np.random.default_rng(2).integers(0, 256, (16, 96, 32, 3), dtype=np.uint8)
        ref, got = TorchDecoder.load(saved_cnn).logits(x), OnnxDecoder(half).logits(x)
        assert 0 < np.abs(ref - got).max() < 0.05
        assert (ref.argmax(-1) == got.argmax(-1)).all()

    def test_failed_export_check_leaves_nothing(self, saved_cnn, tmp_path):
        with pytest.raises(WeightsError, match="disagrees with torch: logits differ by"):
            export_onnx(saved_cnn, tmp_path / "x.onnx", atol=-1.0)
        assert list(tmp_path.iterdir()) == []

    @pytest.mark.parametrize("batch_size", [0, 2.5, True])
    def test_a_batch_size_that_is_no_positive_integer_is_named(self, saved_cnn, batch_size):
        with pytest.raises(ConfigError, match="decoder batch_size"):
            TorchDecoder(load_network(saved_cnn), batch_size=batch_size)

    def test_the_torch_runtime_refuses_an_onnx_file(self, saved_cnn):
        from detectors.shipped import load_decoder

        with pytest.raises(ConfigError, match="runtime 'torch' runs safetensors weights"):
            load_decoder("cnn", export_onnx(saved_cnn), runtime="torch")

    def test_bad_check_crops_are_refused_before_the_export_and_leave_nothing(self, saved_cnn, tmp_path):
        """They failed after the whole export and left its temporary file behind."""
        from detectors.types import ImageError

        with pytest.raises(ImageError):
            export_onnx(saved_cnn, tmp_path / "out.onnx", check_crops=np.zeros((2, 5), np.uint8))
        assert list(tmp_path.iterdir()) == []

    def test_an_onnx_file_of_another_shape_is_named(self, saved_cnn, tmp_path):
        """Another decoder's export beside this config: its input size is not the config's."""
        other = save_network(build_network(DecoderConfig(input_height=64)), tmp_path / "small")
        onnx_path = export_onnx(other, tmp_path / "small.onnx")
        onnx_path.with_suffix(".json").write_text(saved_cnn.with_suffix(".json").read_text())
        with pytest.raises(WeightsError, match=r"its input is \(N, 3, 64, 32\), its config asks for \(N, 3, 96, 32\)"):
            OnnxDecoder(onnx_path)

    def test_bad_onnx(self, saved_cnn, tmp_path):
        bad = tmp_path / "bad.onnx"
        bad.write_bytes(b"not an onnx model")
        (tmp_path / "bad.json").write_text(saved_cnn.with_suffix(".json").read_text())
        with pytest.raises(WeightsError, match="cannot be loaded"):
            OnnxDecoder(bad)


class TestLogitsInputs:
    """`logits` checks and prepares crops as `predict_proba` does, on both runtimes."""

    @pytest.fixture(scope="class", params=["torch", "onnx"])
    @classmethod
    def decoder(cls, request, saved_cnn):
        return TorchDecoder.load(saved_cnn) if request.param == "torch" else OnnxDecoder(export_onnx(saved_cnn))

    def test_crops_are_prepared_like_predict_proba(self, decoder):
        crops = np.random.default_rng(0).integers(0, 256, (2, 96, 32, 3), dtype=np.uint8)
        logits = decoder.logits(crops)
        assert logits.shape == (2, 8, 7) and logits.dtype == np.float32
        np.testing.assert_allclose(decoder.logits(crops[0]), logits[:1], atol=1e-5)  # one crop
        np.testing.assert_allclose(decoder.logits(list(crops)), logits, atol=1e-5)
        np.testing.assert_allclose(decoder.logits(crops[:, :, ::-1]), decoder.logits(crops[:, :, ::-1].copy()),
                                   atol=1e-5)  # negative strides
        other = crops[:, :50]  # another size: resized to the input size
        probs = np.exp(decoder.logits(other))
        np.testing.assert_allclose(probs / probs.sum(-1, keepdims=True), decoder.predict_proba(other), atol=1e-5)
        assert decoder.logits(crops[:0]).shape == (0, 8, 7)

    @pytest.mark.parametrize(("crops", "message"), [
        (np.zeros((2, 96, 32, 3), np.float32), r"crops must be uint8 RGB \(0..255\), got dtype float32"),
        (np.zeros((2, 96, 32, 1), np.uint8), "grayscale"),
        (np.zeros((2, 0, 32, 3), np.uint8), "empty"),
    ])
    def test_bad_crops_are_named(self, decoder, crops, message):
        from detectors.types import ImageError

        with pytest.raises(ImageError, match=message):
            decoder.logits(crops)


class TestExportTarget:
    @pytest.mark.parametrize("out", ["cnn.safetensors", "cnn.json", "cnn.bin"])
    def test_an_export_never_overwrites_its_source(self, saved_cnn, tmp_path, out):
        from ledcomm.errors import OutputError

        weights = tmp_path / "cnn.safetensors"
        weights.write_bytes(saved_cnn.read_bytes())
        (tmp_path / "cnn.json").write_text(saved_cnn.with_suffix(".json").read_text())
        before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
        with pytest.raises(OutputError, match=f"decoder ONNX export .*{out} must end in .onnx"):
            export_onnx(weights, out=tmp_path / out)
        assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
        load_network(weights)
