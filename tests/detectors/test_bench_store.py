"""Tests of detectors/bench_store.py: identity hashes, atomic point files, resume lookups."""

import json

import pytest

from detectors.bench_store import PointStore, atomic_write_json, canonical_json, identity_hash
from ledcomm.errors import ConfigError


class TestHash:
    def test_order_independent(self):
        assert identity_hash({"a": 1, "b": [1, 2]}) == identity_hash({"b": [1, 2], "a": 1})
        assert identity_hash({"a": 1}) != identity_hash({"a": 2})

    def test_nan_refused(self):
        with pytest.raises(ValueError):
            canonical_json({"a": float("nan")})


class TestPointStore:
    def test_save_load(self, tmp_path):
        store = PointStore(tmp_path)
        doc = store.save({"point": 1}, [{"i": 0}], 1.5, {"example": None})
        assert store.load(identity_hash({"point": 1})) == doc
        assert doc["samples"] == [{"i": 0}] and doc["seconds"] == 1.5
        assert not list(store.root.glob(".*"))

    def test_other_identity_not_found(self, tmp_path):
        store = PointStore(tmp_path)
        store.save({"point": 1}, [], 0.0)
        assert store.load(identity_hash({"point": 2})) is None

    def test_corrupt_file_is_rerendered(self, tmp_path):
        store = PointStore(tmp_path)
        digest = identity_hash({"point": 1})
        store.path(digest).parent.mkdir(parents=True)
        store.path(digest).write_text('{"format": "ledcomm.bench.point", "vers')
        assert store.load(digest) is None

    def test_hash_mismatch_inside_file(self, tmp_path):
        store = PointStore(tmp_path)
        doc = store.save({"point": 1}, [], 0.0)
        path = store.path(doc["hash"])
        data = json.loads(path.read_text())
        data["hash"] = "0" * 64
        path.write_text(json.dumps(data))
        assert store.load(doc["hash"]) is None

    def test_temp_files_removed(self, tmp_path):
        store = PointStore(tmp_path)
        store.root.mkdir(parents=True)
        (store.root / ".abc.json.123.tmp").write_text("half")
        assert store.remove_temp_files() == 1
        assert not list(store.root.iterdir())

    def test_out_must_be_a_folder(self, tmp_path):
        f = tmp_path / "file"
        f.write_text("x")
        with pytest.raises(ConfigError, match="exists and is not a directory"):
            PointStore(f)

    def test_atomic_json_refuses_nan(self, tmp_path):
        with pytest.raises(ValueError):
            atomic_write_json(tmp_path / "r.json", {"v": float("nan")})
        assert not list(tmp_path.iterdir())


class TestAtomicWrites:
    def test_files_get_the_umask_mode(self, tmp_path):
        import os

        mask = os.umask(0o022)
        try:
            p = atomic_write_json(tmp_path / "r.json", {"v": 1})
        finally:
            os.umask(mask)
        assert p.stat().st_mode & 0o777 == 0o644
        assert json.loads(p.read_text()) == {"v": 1}
