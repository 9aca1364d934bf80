"""Dataset generation: sharded, parallel, resumable and atomic.

Sample `i` of a dataset with seed `S` is rendered from `sample_seed(S, i)` and goes to the
split `split_of(S, i, train_fraction)`, so no file depends on sharding or on the number of
workers. The index range is cut into shards of `shard_size` samples. A shard writes its
images, labels and crops (each atomically), then its completion marker
`.ledcomm-work/shard-NNNNNN.json`, which holds the records of all its samples. When every
shard is done, the JSONL files, `data.yaml` and finally `manifest.json` are assembled from
the markers in index order, and the work folder is removed.

Killed at any moment (SIGKILL included), the same call finishes the job: finished shards
are kept, unfinished ones are rendered again (same bytes), stray temporary files are
removed. A folder that holds a dataset of another spec is refused unless `overwrite`.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import resource
import shutil
import sys
import time
from collections.abc import Iterator
from contextlib import ExitStack
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from datasets.crops import DEFAULT_GEOMETRY, CropGeometry
from datasets.io import AtomicTextFile, atomic_write_json, atomic_write_text, dump_json_line, remove_temp_files
from datasets.layout import DATASET_ENTRIES, LOCK_NAME, SPLITS, DatasetLayout, index_digits
from datasets.manifest import FORMAT_VERSION, CardBuilder, load_manifest, verify_dataset
from datasets.seeds import sample_seed, split_of
from datasets.yolo import data_yaml_text
from ledcomm.cores import worker_process_init
from ledcomm.errors import ConfigError, DatasetError

if TYPE_CHECKING:
    from sim_render.config import RenderConfig

SHARD_SIZE = 16
"""Default samples per shard: the unit of parallel work and of resumption."""

DISK_BYTES_PER_PIXEL = 2.0
"""Disk a rendered sample takes per pixel of its frame: the PNG, its tower crops and labels (about 156 KB at
320×240, measured on the nominal and hard presets). A render that would not fit on its disk is refused."""


@dataclass(frozen=True)
class DatasetSpec:
    """Everything that determines a dataset's content.

    Attributes:
        config: the `sim_render.config.RenderConfig` every sample is rendered with.
        n_images: number of samples (>= 1).
        seed: dataset seed (>= 0).
        train_fraction: share of samples that go to `train`, in (0, 1].
        geometry: crop geometry of the LED tower crops.
        preset: where the config came from (a preset name or a YAML path); informative only.
    """

    config: RenderConfig
    n_images: int
    seed: int = 0
    train_fraction: float = 0.9
    geometry: CropGeometry = DEFAULT_GEOMETRY
    preset: str = "custom"

    def __post_init__(self) -> None:
        from sim_render.config import RenderConfig

        if not isinstance(self.config, RenderConfig):
            raise ConfigError(f"config must be a RenderConfig, got {type(self.config).__name__}")
        n = self.n_images
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"images: the number of images must be an integer >= 1, got {n!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed: must be an integer >= 0, got {self.seed!r}")
        f = self.train_fraction
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0.0 < f <= 1.0:
            raise ConfigError(f"split: the train fraction must be in (0, 1], got {f!r}")
        object.__setattr__(self, "train_fraction", float(f))
        if not isinstance(self.geometry, CropGeometry):
            raise ConfigError(f"geometry must be a CropGeometry, got {type(self.geometry).__name__}")

    def n_shards(self, shard_size: int) -> int:
        """Shards of `shard_size` samples that cover the dataset."""
        return -(-self.n_images // shard_size)

    def shard_range(self, shard: int, shard_size: int) -> range:
        """Sample indices of one shard."""
        return range(shard * shard_size, min((shard + 1) * shard_size, self.n_images))

    def identity(self) -> dict:
        """The JSON-ready spec stored in the card: two datasets with equal identities are byte-identical."""
        return json.loads(json.dumps({
            "generator": generator_versions(),
            "format_version": FORMAT_VERSION,
            "seed": self.seed,
            "images": self.n_images,
            "train_fraction": self.train_fraction,
            "config": self.config.to_dict(),
            "crop_geometry": self.geometry.to_dict(),
        }))


CONTENT_SOURCES: tuple[tuple[str, str], ...] = (
    ("sim_render", "**/*.py"),
    ("sim_render", "presets/*.yaml"),
    ("ledcomm", "codec.py"),
    ("ledcomm", "frame.py"),
    ("ledcomm", "message.py"),
    ("ledcomm", "palette.py"),
    ("datasets", "crops.py"),
    ("datasets", "io.py"),
    ("datasets", "seeds.py"),
    ("datasets", "writer.py"),
    ("datasets", "yolo.py"),
)
"""Source files (package, glob) that decide a dataset's bytes; their digest is part of the spec."""


def source_digest() -> str:
    """SHA-256 over the sources in `CONTENT_SOURCES` (relative path + bytes, in path order).

    Part of the spec, so a run is never resumed, nor a finished dataset taken as current, by a
    generator whose renderer or writer has changed since, even within one ledcomm version.
    """
    top = Path(__file__).resolve().parent.parent  # our packages are siblings, in a checkout or installed
    digest = hashlib.sha256()
    for package, pattern in CONTENT_SOURCES:
        folder = top / package
        for path in sorted(folder.glob(pattern)):
            if "__pycache__" in path.parts:
                continue
            digest.update(f"{package}/{path.relative_to(folder).as_posix()}\n".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def generator_versions() -> dict[str, str]:
    """ledcomm's version, the digest of the generator's sources and the versions of the libraries that change pixels."""
    from importlib.metadata import PackageNotFoundError, version

    import cv2
    import numpy

    import ledcomm

    try:
        pybullet = version("pybullet")
    except PackageNotFoundError:  # pragma: no cover - sim extra missing
        pybullet = "missing"
    return {"ledcomm": ledcomm.__version__, "source_sha256": source_digest(), "numpy": numpy.__version__,
            "opencv": cv2.__version__, "pybullet": pybullet}


@dataclass(frozen=True)
class GenerateResult:
    """What one `generate` call did.

    Attributes:
        out: the dataset folder.
        counts: the card's `counts`.
        seconds: wall time of this call.
        workers: worker processes used.
        rendered: samples rendered by this call (0 when the dataset was already complete).
        resumed: True when finished shards of an earlier, interrupted run were kept.
        peak_worker_rss_mb: highest peak resident memory of a rendering process, MiB.
    """

    out: Path
    counts: dict
    seconds: float
    workers: int
    rendered: int
    resumed: bool
    peak_worker_rss_mb: float = 0.0
    manifest: dict = field(default_factory=dict, repr=False)

    def to_json(self) -> dict:
        return {"out": str(self.out), "counts": self.counts, "seconds": round(self.seconds, 3),
                "workers": self.workers, "rendered": self.rendered, "resumed": self.resumed,
                "already_complete": self.rendered == 0 and not self.resumed,
                "peak_worker_rss_mb": round(self.peak_worker_rss_mb, 1)}


# ---- folder state -------------------------------------------------------------------------


def _differences(old: dict, new: dict, prefix: str = "") -> str:
    """Dotted paths of the keys whose values differ, e.g. `seed, config.camera.width`."""
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            out.append(_differences(a, b, f"{prefix}{key}."))
        else:
            out.append(f"{prefix}{key}")
    return ", ".join(out) or "nothing"


def _read_work_spec(layout: DatasetLayout) -> dict | None:
    try:
        return json.loads(layout.work_spec.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None


def _clear(layout: DatasetLayout) -> None:
    for name in DATASET_ENTRIES:
        path = layout.root / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()


def _lock(layout: DatasetLayout):
    """Create the folder if needed and take its writer lock (`.ledcomm-lock`, an flock held until closed).

    Raises:
        DatasetError: the path is a file, the folder cannot be written, or another process
            is writing this dataset right now.
    """
    import fcntl

    root = layout.root
    if root.exists() and not root.is_dir():
        raise DatasetError(f"{root}: exists and is not a folder")
    try:
        root.mkdir(parents=True, exist_ok=True)
        handle = open(layout.lock, "a+b")  # noqa: SIM115 - held for the whole run, closed by the caller
    except OSError as err:
        raise DatasetError(f"{root}: cannot write the output folder ({err.strerror or err})") from None
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise DatasetError(f"{root} is being written by another ledcomm render right now; "
                           "wait for it to finish or choose another folder") from None
    return handle


def _check_space(root: Path, spec: DatasetSpec) -> None:
    """Refuse a dataset that would not fit on the disk of `root` (`DISK_BYTES_PER_PIXEL`). The files already in
    `root` count as room: a dataset there is finished, resumed or replaced (else refused later).

    Raises:
        DatasetError: the estimate exceeds the free space, both named.
    """
    camera = spec.config.camera
    need = spec.n_images * camera.width * camera.height * DISK_BYTES_PER_PIXEL
    usage = shutil.disk_usage(next(p for p in (root, *root.parents) if p.exists()))
    if usage.total == 0:  # no disk (/proc): nothing can be written there, which `_lock` says
        return
    free = usage.free
    if need > free and root.is_dir():  # only then the walk through the folder
        free += sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    if need > free:
        raise DatasetError(f"{root}: {spec.n_images} images at {camera.width}x{camera.height} need about "
                           f"{need / 1e9:,.1f} GB, {free / 1e9:,.1f} GB is free there (render fewer --images, or "
                           "make room)")


def _refuse_foreign(layout: DatasetLayout) -> None:
    """Refuse a folder that holds other files and no dataset, finished or not (a run's, a checkout): a dataset
    is not mixed in among its files.

    Raises:
        DatasetError: names a few of the files.
    """
    root = layout.root
    if not root.is_dir() or layout.manifest.exists() or layout.work.exists():
        return
    if any((root / name).exists() for name in DATASET_ENTRIES):
        return
    others = sorted(p.name for p in root.iterdir() if p.name != LOCK_NAME)
    if others:
        listed = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
        raise DatasetError(f"{root} holds other files ({listed}) and no dataset; render into a new or empty folder")


def _prepare(layout: DatasetLayout, identity: dict, overwrite: bool) -> str:
    """Decide what to do with the folder; returns `"fresh"`, `"resume"` or `"complete"`.

    Nothing is deleted or written unless the folder is ours to (re)use. The folder exists
    and is locked (see `_lock`).

    Raises:
        DatasetError: the folder holds another dataset (without `overwrite`), a corrupt card,
            foreign dataset files, or cannot be written.
    """
    root = layout.root
    hint = "; pass --overwrite to replace it"
    state = "fresh"
    if layout.manifest.exists():
        try:
            old = load_manifest(root)["spec"]
        except DatasetError as err:
            if not overwrite:
                raise DatasetError(f"{err}{hint}") from None
            old = None
        if old == identity and not overwrite:
            return "complete"
        if old is not None and not overwrite:
            raise DatasetError(f"{root} holds a dataset made with another spec (differs in: "
                               f"{_differences(old, identity)}){hint}")
        state = "overwrite"
    elif layout.work.exists():
        old = _read_work_spec(layout)
        if old == identity and not overwrite:
            state = "resume"
        elif not overwrite:
            what = "an unreadable spec" if old is None else f"another spec (differs in: {_differences(old, identity)})"
            raise DatasetError(f"{root} holds an unfinished dataset with {what}{hint}")
        else:
            state = "overwrite"
    elif any((root / name).exists() for name in DATASET_ENTRIES):
        if not overwrite:
            raise DatasetError(f"{root} holds dataset files but no dataset card{hint}")
        state = "overwrite"
    else:
        _refuse_foreign(layout)  # checked before the lock too; again now that no other writer can add files

    if not os.access(root, os.W_OK | os.X_OK):
        raise DatasetError(f"{root}: output folder is not writable")
    try:
        if state == "overwrite":
            _clear(layout)
            state = "fresh"
        for folder in layout.output_dirs():
            folder.mkdir(parents=True, exist_ok=True)
        if state == "fresh":
            atomic_write_json(layout.work_spec, identity)
    except OSError as err:
        raise DatasetError(f"{root}: cannot write the output folder ({err.strerror or err})") from None
    return state


# ---- rendering ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _ShardJob:
    root: str
    spec: DatasetSpec
    shard: int
    shard_size: int
    parent_pid: int | None
    """pid of the process that started the pool; None when rendering in that process itself."""


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _render_shard(job: _ShardJob) -> tuple[int, int, float]:
    """Render one shard, write its files and its marker. Returns (shard, samples, peak RSS MiB)."""
    from datasets.writer import write_sample
    from sim_render.sample import render_sample

    layout = DatasetLayout(Path(job.root))
    spec = job.spec
    digits = index_digits(spec.n_images)
    records = []
    for index in spec.shard_range(job.shard, job.shard_size):
        # orphaned by a killed parent: stop; the next run renders this shard again
        if job.parent_pid is not None and os.getppid() != job.parent_pid:
            os._exit(1)
        seed = sample_seed(spec.seed, index)
        split = split_of(spec.seed, index, spec.train_fraction)
        sample = render_sample(seed, spec.config)
        records.append(write_sample(layout, index, seed, split, f"{index:0{digits}d}", sample, spec.geometry))
    atomic_write_json(layout.shard_record(job.shard), {"shard": job.shard, "records": records})
    return job.shard, len(records), _peak_rss_mb()


def _load_shard(layout: DatasetLayout, spec: DatasetSpec, shard: int, shard_size: int) -> list[dict] | None:
    """The records of a finished shard, or None when its marker is missing or does not fit."""
    try:
        data = json.loads(layout.shard_record(shard).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    records = data.get("records") if isinstance(data, dict) else None
    if not isinstance(records, list) or [r.get("index") for r in records] != list(spec.shard_range(shard, shard_size)):
        return None
    return records


def _run_shards(jobs: list[_ShardJob], workers: int) -> Iterator[tuple[int, int, float]]:
    if workers == 1:
        import cv2

        threads = cv2.getNumThreads()
        cv2.setNumThreads(1)
        try:
            for job in jobs:
                yield _render_shard(job)
        finally:
            cv2.setNumThreads(threads)
        return
    context = multiprocessing.get_context("spawn")
    with context.Pool(processes=workers, initializer=worker_process_init) as pool:
        yield from pool.imap_unordered(_render_shard, jobs, chunksize=1)


# ---- assembly -----------------------------------------------------------------------------


def _assemble(layout: DatasetLayout, spec: DatasetSpec, shard_size: int, run: dict) -> dict:
    """Stream the shard records into the JSONL files and the card; write data.yaml and the card last."""
    builder = CardBuilder()
    with ExitStack() as stack:
        outputs = {}
        for split in SPLITS:
            outputs[split] = (stack.enter_context(AtomicTextFile(layout.crops_jsonl(split))),
                              stack.enter_context(AtomicTextFile(layout.reflections_jsonl(split))))
        for shard in range(spec.n_shards(shard_size)):
            records = _load_shard(layout, spec, shard, shard_size)
            if records is None:  # pragma: no cover - every shard was just checked
                raise DatasetError(f"{layout.shard_record(shard)}: missing shard record")
            for record in records:
                builder.add(record)
                crops, reflections = outputs[record["split"]]
                for line in record["crops"]:
                    crops.write(dump_json_line(line))
                reflections.write(dump_json_line(record["reflections"]))
    extra = {layout.relative(f.path): f.sha256 for pair in outputs.values() for f in pair}
    atomic_write_text(layout.data_yaml, data_yaml_text(layout.root))
    manifest = builder.card(spec.identity(), spec.preset, extra, run)
    atomic_write_json(layout.manifest, manifest)
    shutil.rmtree(layout.work, ignore_errors=True)
    return manifest


# ---- the entry point ----------------------------------------------------------------------


def generate(spec: DatasetSpec, out: Path, *, workers: int = 1, overwrite: bool = False,
             progress: bool = False, shard_size: int = SHARD_SIZE) -> GenerateResult:
    """Generate (or finish, or confirm) the dataset `spec` in folder `out`.

    Args:
        spec: what to generate.
        out: the dataset folder; created if missing.
        workers: rendering processes (>= 1); 1 renders in this process.
        overwrite: replace a dataset of another spec (or a corrupt one) in `out`.
        progress: show a tqdm progress bar on stderr.
        shard_size: samples per shard (the unit of parallel work and of resumption); the
            files do not depend on it. A resumed run with another shard size renders the
            shards that do not match again.

    Returns:
        what was done; the dataset card is `result.manifest`.

    Raises:
        ConfigError: bad `workers`.
        DatasetError: the folder holds another dataset (without `overwrite`), is corrupt or
            not writable, or the dataset would not fit on its disk. Raised before anything is
            rendered or deleted.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers: must be an integer >= 1, got {workers!r}")
    if isinstance(shard_size, bool) or not isinstance(shard_size, int) or shard_size < 1:
        raise ConfigError(f"shard_size: must be an integer >= 1, got {shard_size!r}")
    _check_space(Path(out), spec)
    started = time.monotonic()
    started_utc = datetime.now(UTC).isoformat(timespec="seconds")
    layout = DatasetLayout(Path(out))
    identity = spec.identity()
    _refuse_foreign(layout)  # before the lock, which would leave its file in someone else's folder
    with _lock(layout):
        return _generate_locked(spec, layout, identity, workers, overwrite, progress, shard_size, started,
                                started_utc)


def _generate_locked(spec: DatasetSpec, layout: DatasetLayout, identity: dict, workers: int, overwrite: bool,
                     progress: bool, shard_size: int, started: float, started_utc: str) -> GenerateResult:
    state = _prepare(layout, identity, overwrite)
    if state == "complete":
        try:  # "complete" only if its files are still those its card lists
            manifest = verify_dataset(layout.root)
        except DatasetError as err:
            raise DatasetError(f"{err}: the dataset is damaged; pass --overwrite to render it again") from None
        shutil.rmtree(layout.work, ignore_errors=True)
        return GenerateResult(layout.root, manifest["counts"], time.monotonic() - started, 0, 0, False,
                              manifest=manifest)

    remove_temp_files(layout.output_dirs())
    pending = [s for s in range(spec.n_shards(shard_size)) if _load_shard(layout, spec, s, shard_size) is None]
    done = spec.n_images - sum(len(spec.shard_range(s, shard_size)) for s in pending)
    resumed = done > 0
    used = min(workers, max(len(pending), 1))
    parent = None if used == 1 else os.getpid()
    jobs = [_ShardJob(str(layout.root), spec, s, shard_size, parent) for s in pending]
    peak = 0.0
    rendered = 0
    from tqdm import tqdm

    with tqdm(total=spec.n_images, initial=done, unit="img", desc="render", disable=not progress,
              file=sys.stderr, dynamic_ncols=True) as bar:
        for _shard, n, rss in _run_shards(jobs, used):
            rendered += n
            peak = max(peak, rss)
            bar.update(n)
    seconds = time.monotonic() - started
    run = {"started_utc": started_utc, "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"),
           "seconds": round(seconds, 3), "workers": used, "rendered_this_run": rendered, "resumed": resumed,
           "peak_worker_rss_mb": round(peak, 1)}
    manifest = _assemble(layout, spec, shard_size, run)
    return GenerateResult(layout.root, manifest["counts"], time.monotonic() - started, used, rendered, resumed,
                          peak, manifest=manifest)
