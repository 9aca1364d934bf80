"""Tests for benchmarks/message_fallback.py: the likeliest message where the rows as read give none."""

import json

import numpy as np
import pytest

from detectors.evaluate import evaluate_decoder
from detectors.led_decoder import MIN_ROW_CONFIDENCE, read_symbols
from detectors.network_decoder import TorchDecoder
from detectors.shipped import CNN_WEIGHTS as SHIPPED_DECODER
from ledcomm.codec import Status, check_symbol, symbols_to_codes


def _probs(rng, n, spread=3.0, sure=0.0):
    """Row probabilities of n frames: noise of `spread`, plus `sure` on the rows of a codeword."""
    logits = rng.normal(0.0, spread, size=(n, 8, 7))
    data = rng.integers(0, 6, size=(n, 7))
    frames = np.concatenate([data, check_symbol(data)[:, None]], axis=1)
    np.put_along_axis(logits, frames[..., None], np.take_along_axis(logits, frames[..., None], -1) + sure, -1)
    p = np.exp(logits)
    return p / p.sum(axis=-1, keepdims=True)


def test_the_likeliest_codeword_passes_the_check_and_beats_every_frame_one_row_away(benchmark_script):
    bench = benchmark_script("message_fallback")
    probs = _probs(np.random.default_rng(0), 300)
    frames, probability = bench.likeliest_codeword(probs)
    assert frames.shape == (300, 8) and ((frames >= 0) & (frames < 6)).all()
    assert (check_symbol(frames[:, :7]) == frames[:, 7]).all()
    assert np.allclose(probability, np.prod(np.take_along_axis(probs, frames[..., None], -1)[..., 0], axis=1))
    best = probs[..., :6].argmax(axis=-1)
    passes = check_symbol(best[:, :7]) == best[:, 7]
    assert 0 < passes.sum() < 300 and (frames[passes] == best[passes]).all()
    for i in np.flatnonzero(~passes)[:40]:  # by brute force over every frame one row from the likeliest colours
        candidates = [best[i].copy() for _ in range(48)]
        for k, c in enumerate(candidates):
            c[k // 6] = k % 6
        valid = [c for c in candidates if check_symbol(c[:7]) == c[7]]
        top = max(np.prod(probs[i, np.arange(8), c]) for c in valid)
        assert probability[i] == pytest.approx(top)


def test_the_fallback_only_adds_messages_where_the_rule_gives_none(benchmark_script):
    bench = benchmark_script("message_fallback")
    probs = _probs(np.random.default_rng(1), 2000, spread=1.5, sure=5.0)
    rule = read_symbols(probs, MIN_ROW_CONFIDENCE)
    assert (bench.fallback_read(probs, MIN_ROW_CONFIDENCE, np.inf) == rule).all()
    _, ruled = symbols_to_codes(rule)
    _, loose = symbols_to_codes(bench.fallback_read(probs, MIN_ROW_CONFIDENCE, 0.0))
    _, strict = symbols_to_codes(bench.fallback_read(probs, MIN_ROW_CONFIDENCE, 0.3))
    ok = ruled == Status.OK
    assert (loose[ok] == Status.OK).all() and (strict[ok] == Status.OK).all()
    assert (ok.sum() < (strict == Status.OK).sum() < (loose == Status.OK).sum())


def test_on_renders_the_rule_alone_is_what_evaluate_reads(dataset, tmp_path, capsys, benchmark_script):
    bench = benchmark_script("message_fallback")
    out = tmp_path / "f.json"
    assert bench.main(["--data", str(dataset), "--weights", str(SHIPPED_DECODER), "--split", "val",
                       "--fallbacks", "0.0", "0.4", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    (preset,) = doc["presets"].values()
    ref = evaluate_decoder(TorchDecoder.load(SHIPPED_DECODER), dataset, split="val")
    assert preset["scored_crops"] == ref["details"]["crops"] > 0
    assert preset["rule"]["message_accuracy"] == pytest.approx(ref["message_accuracy"])
    loose, _ = preset["fallbacks"]
    assert loose["wrong_messages"] <= preset["rule"]["wrong_messages"]
    assert loose["wrong_passing"] >= preset["rule"]["wrong_passing"]
    assert "rule alone" in capsys.readouterr().out


def test_a_probability_out_of_range_is_refused(dataset, benchmark_script):
    with pytest.raises(SystemExit) as exit_info:
        benchmark_script("message_fallback").main(["--data", str(dataset), "--fallbacks", "1.5"])
    assert exit_info.value.code == 2


def test_an_out_that_cannot_be_written_is_refused_before_the_work(dataset, tmp_path, capsys, benchmark_script):
    (tmp_path / "blocker").write_text("a file")
    assert benchmark_script("message_fallback").main(["--data", str(dataset),
                                                      "--out", str(tmp_path / "blocker" / "f.json")]) == 2
    out = capsys.readouterr()
    assert "blocker" in out.err and "rule alone" not in out.out
