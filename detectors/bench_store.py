"""On-disk state of a bench run: one file per scene point, atomic writes, resume by config hash.

`OUT/points/<hash>.json` holds one rendered point: its identity (everything that decides
its content: the scene point, samples, seed, decoders and weight hashes, detector, render
base, bench version), the hash of that identity, the per-sample records and the time it
took. A rerun loads every point file whose stored hash equals the hash it would write and
renders only the rest, so an interrupted run resumes where it stopped. Files are written
to a temporary name and `os.replace`d, so a killed run never leaves a half point.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from ledcomm.atomic import atomic_write_text
from ledcomm.errors import ConfigError

POINT_FORMAT = "ledcomm.bench.point"
POINT_VERSION = 1


def canonical_json(data) -> str:
    """Sorted-key, compact JSON: the text that is hashed."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def identity_hash(identity: dict) -> str:
    """sha256 hex digest of an identity's canonical JSON."""
    return hashlib.sha256(canonical_json(identity).encode()).hexdigest()


def atomic_write_json(path: Path, data, indent: int | None = 1) -> Path:
    """Write JSON atomically (NaN written as null is not allowed: callers pass finite numbers or None)."""
    return atomic_write_text(path, json.dumps(data, indent=indent, allow_nan=False) + "\n")



class PointStore:
    """One folder of finished units of a bench output directory (`points/`, or `temporal/` for its cells).

    Args:
        out: the bench output directory (created when missing).
        folder: the sub-folder.

    Raises:
        ConfigError: `out` exists and is not a directory.
    """

    def __init__(self, out: Path, folder: str = "points") -> None:
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise ConfigError(f"out: {out} exists and is not a directory")
        self.root = out / folder

    def path(self, digest: str) -> Path:
        """File of the point with identity hash `digest`."""
        return self.root / f"{digest[:24]}.json"

    def load(self, digest: str) -> dict | None:
        """The stored point with this hash, or None when missing, unreadable or of another identity."""
        try:
            data = json.loads(self.path(digest).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            return None
        if not isinstance(data, dict) or data.get("format") != POINT_FORMAT or data.get("version") != POINT_VERSION:
            return None
        if data.get("hash") != digest or not isinstance(data.get("samples"), list):
            return None
        return data

    def save(self, identity: dict, samples: list[dict], seconds: float, extra: dict | None = None) -> dict:
        """Write one finished point atomically and return its document."""
        digest = identity_hash(identity)
        doc = {"format": POINT_FORMAT, "version": POINT_VERSION, "hash": digest, "identity": identity,
               "seconds": seconds, **(extra or {}), "samples": samples}
        atomic_write_json(self.path(digest), doc, indent=None)
        return doc

    def remove_temp_files(self) -> int:
        """Delete temporary files a killed run left behind; returns how many."""
        if not self.root.is_dir():
            return 0
        stale = list(self.root.glob(".*.tmp"))
        for p in stale:
            p.unlink(missing_ok=True)
        return len(stale)
