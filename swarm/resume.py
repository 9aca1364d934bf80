"""Studies that go on after a kill: the finished episodes of a long run, kept beside its output.

A study (a benchmark over many seeds and modes, the rat-sightings measurement) runs its
episodes one by one. `EpisodeStore` keeps each finished episode's result in
`.NAME.episodes.json` beside the study's output `NAME`, rewritten atomically after every
episode. Started again with the same settings, the study takes those episodes from the file
instead of running them again (episodes are deterministic, so the result is the same as an
uninterrupted run's), and removes the file once its output is written. A file written with
other settings is refused with the settings named, never mixed in.

`code_identity()` belongs in a study's settings: the digest of the packages' Python and the
shipped weights, so that a `git pull` between a kill and its resume starts afresh.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from ledcomm.atomic import atomic_write_text
from ledcomm.errors import ConfigError
from ledcomm.values import json_safe
from ledcomm.yamlfile import load_json_mapping

FORMAT = "swarm.episodes"
"""Format of a resume file: {"format", "settings", "episodes": {key: result}}."""

PACKAGES = ("agent", "datasets", "detectors", "firmware", "ledcomm", "sim_render", "swarm")
"""The packages whose code decides an episode (`code_identity`)."""


def resume_path(out: str | Path) -> Path:
    """Where a study keeps its finished episodes until it has written `out`: `.NAME.episodes.json` beside it.

    Raises:
        ConfigError: `out` names no file (empty, or a folder such as "." or "/").
    """
    if not Path(out).name:
        raise ConfigError(f"study output {str(out)!r}: names no file")
    return Path(out).with_name(f".{Path(out).name}.episodes.json")


def code_identity() -> str:
    """SHA-256 over the packages' Python sources, the shipped weights and the render presets."""
    root = Path(__file__).resolve().parents[1]
    files = [p for package in PACKAGES for p in (root / package).rglob("*.py")]
    files += [p for p in (root / "detectors" / "weights").glob("*") if p.is_file()]
    files += list((root / "sim_render" / "presets").glob("*.yaml")) + list((root / "configs").rglob("*.yaml"))
    digest = hashlib.sha256()
    for path in sorted(set(files)):
        digest.update(path.relative_to(root).as_posix().encode() + b"\n")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


class EpisodeStore:
    """The finished episodes of one study (see the module docstring).

    Args:
        path: the file the episodes are kept in (`resume_path` of the study's output).
        settings: everything that decides the episodes' results (JSON values); a file with other
            settings is refused.
        fmt: the file's format tag (a study with a format of its own keeps its old files readable).
        what: the study, for messages ("rat sightings", "bench_modes", ...).

    Raises:
        ConfigError: the file is not a resume file of this kind, cannot be read, or holds episodes of
            other settings (named); the message says to remove it to start afresh.
    """

    def __init__(self, path: str | Path, settings: dict, *, fmt: str = FORMAT, what: str = "study") -> None:
        self.path = Path(path)
        self.settings = _as_stored(settings)  # as the file holds them: lists, not tuples; NaN as null
        self.fmt = fmt
        self.episodes: dict[str, dict] = {}
        if not self.path.exists():
            return
        doc = load_json_mapping(self.path, f"{what} resume file")
        if doc.get("format") != fmt or not isinstance(doc.get("episodes"), dict):
            raise ConfigError(f"{self.path}: not a {what} resume file; remove it to start afresh")
        stored = doc.get("settings") if isinstance(doc.get("settings"), dict) else {}
        differ = sorted(k for k in {*self.settings, *stored} if stored.get(k) != self.settings.get(k))
        if differ:
            raise ConfigError(f"{self.path} holds episodes run with other {', '.join(differ)}; remove it to start "
                              "afresh, or run with the same settings")
        self.episodes = doc["episodes"]

    def __len__(self) -> int:
        return len(self.episodes)

    def resumed(self, keys: Sequence[str]) -> int:
        """How many of the study's episodes `keys` an earlier run finished (said on stderr when any)."""
        n = sum(k in self.episodes for k in keys)
        if n:
            print(f"resuming: {n} of {len(keys)} episodes from {self.path}", file=sys.stderr)
        return n

    def get(self, key: str) -> dict | None:
        """The result of episode `key` when an earlier run finished it, else None."""
        return self.episodes.get(str(key))  # a JSON object's keys are strings

    def put(self, key: str, result: dict) -> dict:
        """Keep the result of a finished episode (the file is rewritten atomically); returns it as the file holds
        it, so that a resumed study and an uninterrupted one compute from the same values."""
        key = str(key)  # a JSON object's keys are strings: an int key would not be found after a resume
        self.episodes[key] = json.loads(json.dumps(result))  # a NaN figure stays NaN, as the study computed it
        atomic_write_text(self.path, json.dumps({"format": self.fmt, "settings": self.settings,
                                                 "episodes": self.episodes}) + "\n")
        return self.episodes[key]

    def run(self, key: str, episode: Callable[..., dict], *args) -> dict:
        """The result of episode `key`: an earlier run's, else `episode(*args)`'s, kept (`put`)."""
        done = self.get(key)
        return done if done is not None else self.put(key, episode(*args))

    def close(self) -> None:
        """The study's output is written: the episodes are no longer needed."""
        self.path.unlink(missing_ok=True)


def _as_stored(settings: dict) -> dict:
    """Settings as a resume file holds them: lists for tuples, null for NaN (which never equals itself, so a file
    of NaN settings would be refused forever)."""
    return json.loads(json.dumps(json_safe(settings), allow_nan=False))


def study_store(parser, out: str | Path, settings: dict, what: str) -> EpisodeStore:
    """A benchmark script's `EpisodeStore` beside its output `out`; a resume file it may not use is the script's
    usage error (`parser.error`: the message, exit 2), not a traceback."""
    try:
        return EpisodeStore(resume_path(out), settings, what=what)
    except ConfigError as err:
        parser.error(str(err))
