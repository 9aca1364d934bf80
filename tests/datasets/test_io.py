"""Tests of datasets/io.py: atomic writes, PNG round trip, JSON forms."""

import json

import numpy as np
import pytest

from datasets.io import (
    AtomicTextFile,
    atomic_write_bytes,
    dump_json_line,
    encode_png,
    read_png,
    remove_temp_files,
    sha256_bytes,
    sha256_file,
    to_jsonable,
    write_png,
)
from ledcomm.message import Message, SignalType


class TestAtomicWrite:
    def test_writes_and_hashes(self, tmp_path):
        path = tmp_path / "a.bin"
        digest = atomic_write_bytes(path, b"hello")
        assert path.read_bytes() == b"hello" and digest == sha256_bytes(b"hello") == sha256_file(path)
        assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]

    def test_replaces_whole_file(self, tmp_path):
        path = tmp_path / "a.bin"
        atomic_write_bytes(path, b"x" * 1000)
        atomic_write_bytes(path, b"y")
        assert path.read_bytes() == b"y"

    def test_failed_write_leaves_old_file_and_no_temp(self, tmp_path):
        path = tmp_path / "a.bin"
        atomic_write_bytes(path, b"old")
        with pytest.raises(TypeError):
            atomic_write_bytes(path, "not bytes")  # type: ignore[arg-type]
        assert path.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1

    def test_streamed_text_file(self, tmp_path):
        path = tmp_path / "a.jsonl"
        path.write_text("old\n")
        with pytest.raises(RuntimeError), AtomicTextFile(path) as f:
            f.write("new, half written")
            raise RuntimeError("killed")
        assert path.read_text() == "old\n" and len(list(tmp_path.iterdir())) == 1
        with AtomicTextFile(path) as f:
            f.write("a\n")
            f.write("b\n")
        assert path.read_text() == "a\nb\n" and f.sha256 == sha256_file(path)

    def test_remove_temp_files(self, tmp_path):
        (tmp_path / ".x.png.123.tmp").write_bytes(b"partial")
        (tmp_path / "keep.png").write_bytes(b"ok")
        assert remove_temp_files([tmp_path, tmp_path / "missing"]) == 1
        assert [p.name for p in tmp_path.iterdir()] == ["keep.png"]


class TestPng:
    def test_round_trip_and_deterministic(self, tmp_path, rng):
        image = rng.integers(0, 256, size=(24, 40, 3), dtype=np.uint8)
        digest = write_png(tmp_path / "i.png", image)
        assert np.array_equal(read_png(tmp_path / "i.png"), image)
        assert digest == sha256_bytes(encode_png(image))

    def test_rgb_order_kept(self, tmp_path):
        image = np.zeros((2, 2, 3), np.uint8)
        image[..., 0] = 255
        write_png(tmp_path / "red.png", image)
        assert read_png(tmp_path / "red.png")[0, 0].tolist() == [255, 0, 0]

    def test_bad_image(self):
        with pytest.raises(ValueError, match=r"uint8 \(H, W, 3\)"):
            encode_png(np.zeros((4, 4), np.uint8))

    def test_unreadable(self, tmp_path):
        (tmp_path / "bad.png").write_bytes(b"not a png")
        with pytest.raises(OSError, match="not a readable image"):
            read_png(tmp_path / "bad.png")

    def test_a_header_that_declares_too_many_pixels_is_unreadable(self, tmp_path):
        """A 100000 x 100000 PNG of a few bytes (a decompression bomb): refused like any unreadable image."""
        import struct
        import zlib

        def chunk(kind: bytes, data: bytes) -> bytes:
            return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

        header = struct.pack(">IIBBBBB", 100_000, 100_000, 8, 2, 0, 0, 0)
        bomb = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(
            b"IEND", b"")
        (tmp_path / "bomb.png").write_bytes(bomb)
        with pytest.raises(OSError, match="bomb.png: not a readable image"):
            read_png(tmp_path / "bomb.png")


class TestJson:
    def test_to_jsonable(self):
        data = {"a": np.float32(0.5), "b": (np.int64(3), True), "c": np.arange(3), "m": Message(SignalType.INACTIVE,
                                                                                                   arg=1)}
        out = to_jsonable(data)
        assert out == {"a": 0.5, "b": [3, True], "c": [0, 1, 2],
                       "m": {"signal": "inactive", "state": None, "arg": 1}}
        assert json.loads(dump_json_line(out)) == out

    def test_nan_rejected(self):
        with pytest.raises(ValueError, match="non-finite number"):
            to_jsonable({"x": float("nan")})
        with pytest.raises(ValueError):
            dump_json_line({"x": float("inf")})

    def test_unknown_type(self):
        with pytest.raises(TypeError, match="cannot store a object"):
            to_jsonable(object())
