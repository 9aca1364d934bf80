"""Atomic file writes: write beside the target, then `os.replace` it into place.

A process killed at any moment leaves either the old file or the new one, never half of
one; a failed write removes its temporary file. Every package that writes results uses
these, so "writes are atomic" holds in one place.
"""

from __future__ import annotations

import argparse
import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ledcomm.errors import OutputError


def _file_mode(path: Path) -> int:
    """Mode the written file gets: the one `path` has, or a new regular file's under the current umask
    (mkstemp makes 0600 files)."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def _writable_target(path: Path) -> Path:
    """The file `atomic_path` replaces: `path`, or the file a symbolic link at `path` points to (the link stays).

    Raises:
        OutputError: `path` is something other than a regular file (a folder, a device such as /dev/null, a
            pipe), which a rename would replace with a file; or a folder above it is a file.
    """
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    if path.exists() and not path.is_file():
        kind = "a folder" if path.is_dir() else "not a regular file (a device, pipe or socket)"
        raise OutputError(f"{path}: cannot write: it is {kind}; give a file name")
    blocker = _file_in_the_way(path.parent)
    if blocker is not None:
        raise OutputError(f"{path}: cannot write ({blocker} is a file, not a folder)")
    return path


def _file_in_the_way(folder: Path) -> Path | None:
    """The nearest of `folder` and its parents that exists, when it is not a folder (so `folder` cannot be made)."""
    for candidate in (folder, *folder.parents):
        if candidate.exists():
            return None if candidate.is_dir() else candidate
    return None


@contextmanager
def atomic_path(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside `path`; move it onto `path` when the block succeeds.

    Args:
        path: the file to (re)place; its folder is created if missing.
        suffix: ending of the temporary name; give the real extension last (".tmp.png")
            for writers that choose the format by file name.

    Yields:
        The temporary path (an empty file) to write to.

    A symbolic link at `path` keeps pointing where it did, at the new file; the file keeps its
    permissions.

    Raises:
        OutputError: the file cannot be written (a full disk, a size limit, no permission: an
            `OSError` inside the block or while moving the file into place), or `path` is no regular
            file (a folder, a device such as /dev/null: `os.replace` would put a file in its place), naming `path`.
    """
    path = _writable_target(Path(path))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from err
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, _file_mode(path))
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write `data` to `path` atomically; returns the path."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"atomic_write_bytes takes bytes, got {type(data).__name__}")
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write `text` (UTF-8) to `path` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def output_path(text: str) -> Path:
    """The argparse type of an output path (`--out`): an empty one is refused, since it would mean the
    current folder (an unset shell variable, `--out "$OUT"`, is the usual way to get one)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty path (an unset shell variable?); give a file or folder")
    return Path(text)


def check_output_folder(path: str | Path, what: str = "output folder") -> Path:
    """Make sure `path` can take files: create it (and its parents) and write a probe file in it.

    Commands call this before their work so that a bad `--out` fails in a second, not after
    an hour of training. Returns the path.

    Raises:
        OutputError: `path` or a parent is a file, or the folder cannot be created or written.
    """
    path = Path(path)
    blocker = _file_in_the_way(path)
    if blocker == path:
        raise OutputError(f"{what} {path} is a file, not a folder")
    if blocker is not None:
        raise OutputError(f"{what} {path} cannot be made ({blocker} is a file, not a folder)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".write-check.")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(f"{what} {path} cannot be written ({err.strerror or err})") from None
    return path


def refuse_others_files(path: str | Path, what: str, ours: str | None = None) -> None:
    """Refuse an output folder that already holds files, unless it holds `ours` (a subfolder or file
    only this command writes: an earlier run of it, to resume or redo): its outputs would overwrite
    whatever else is there under the same names.

    Raises:
        OutputError: names the folder.
    """
    path = Path(path)
    if path.is_dir() and any(path.iterdir()) and not (ours is not None and (path / ours).exists()):
        mine = "" if ours is None else f" and is no earlier run of this command (no {ours})"
        raise OutputError(f"{what} {path} already holds files{mine}; give a new or empty folder")


def claim_folder(root: str | Path, name: str, what: str = "output folder") -> Path:
    """Create `root/name` — or `name-2`, `name-3`, ... when that exists — and return it.

    The folder is created here (`os.mkdir` fails on one that exists), so two processes that
    pick the same name in the same second each get a folder of their own.

    Raises:
        OutputError: `root` cannot take folders (see `check_output_folder`).
    """
    root = check_output_folder(root, what)
    k = 1
    while True:
        path = root / (name if k == 1 else f"{name}-{k}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            k += 1
        except OSError as err:
            raise OutputError(f"{what} {path} cannot be made ({err.strerror or err})") from None


@contextmanager
def output_folder(path: str | Path, what: str = "output folder", claimed: bool = False) -> Iterator[Path]:
    """`check_output_folder`, then run the block; if the block fails, remove the folders this made that stay empty.

    A run that fails before writing anything leaves no empty folder behind; one that wrote
    something (a resumable part) keeps it. `claimed`: `path` was made for this block by
    `claim_folder`, so it counts as made here.
    """
    path = Path(path)
    made = [folder for folder in (path, *path.parents) if not folder.exists()]  # deepest first
    if claimed and path not in made:
        made.insert(0, path)
    check_output_folder(path, what)
    try:
        yield path
    except BaseException:
        for folder in made:
            try:
                folder.rmdir()  # only an empty folder goes
            except OSError:
                break
        raise


def check_output_file(path: str | Path, what: str = "output file", suffixes: tuple[str, ...] = ()) -> Path:
    """Make sure a file can be written at `path` (`check_output_folder` on its folder) before the work.

    Args:
        path: the file to be written.
        what: how messages name it (e.g. "--annotate").
        suffixes: the endings allowed (lower case, with the dot), or () for any.

    Raises:
        OutputError: `path` is a folder or some other file than a regular one (a device such as /dev/null),
            has another ending, or its folder cannot be written.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{what} {path} is a folder; give a file name")
    if path.exists() and not path.is_file():
        raise OutputError(f"{what} {path} is not a regular file (a device, pipe or socket); give a file name")
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputError(f"{what} {path} must end in {' or '.join(suffixes)}")
    check_output_folder(path.parent, f"{what} {path}: folder")
    return path
