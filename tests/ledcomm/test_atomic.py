"""Tests of ledcomm/atomic.py: atomic replace, cleanup on failure, file mode."""

import os

import pytest

from ledcomm.atomic import (
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    check_output_file,
    check_output_folder,
    claim_folder,
    output_folder,
    refuse_others_files,
)
from ledcomm.errors import OutputError


class TestAtomicWrite:
    def test_writes_and_replaces(self, tmp_path):
        path = tmp_path / "sub" / "a.json"
        atomic_write_text(path, "old")
        atomic_write_bytes(path, b"new")
        assert path.read_bytes() == b"new"
        assert sorted(p.name for p in path.parent.iterdir()) == ["a.json"]

    def test_failure_keeps_old_file_and_leaves_no_temp(self, tmp_path):
        path = tmp_path / "a.png"
        path.write_bytes(b"good")
        with pytest.raises(RuntimeError, match="boom"), atomic_path(path, suffix=".tmp.png") as tmp:
            assert tmp.name.endswith(".tmp.png") and tmp.parent == tmp_path
            tmp.write_bytes(b"half")
            raise RuntimeError("boom")
        assert path.read_bytes() == b"good"
        assert [p.name for p in tmp_path.iterdir()] == ["a.png"]

    def test_mode_follows_umask(self, tmp_path):
        old = os.umask(0o022)
        try:
            path = atomic_write_text(tmp_path / "m.txt", "x")
        finally:
            os.umask(old)
        assert path.stat().st_mode & 0o777 == 0o644

    def test_a_rewritten_file_keeps_its_mode(self, tmp_path):
        path = atomic_write_text(tmp_path / "secret.json", "old")
        path.chmod(0o600)
        atomic_write_text(path, "new")
        assert path.stat().st_mode & 0o777 == 0o600 and path.read_text() == "new"

    def test_a_symbolic_link_keeps_pointing_at_the_new_file(self, tmp_path):
        target = atomic_write_text(tmp_path / "real.json", "old")
        link = tmp_path / "link.json"
        link.symlink_to(target)
        atomic_write_text(link, "new")
        assert link.is_symlink() and target.read_text() == "new"

    def test_something_other_than_a_file_is_never_replaced(self, tmp_path):
        """A rename onto /dev/null (as root) put a regular file in the device's place; here a pipe stands in."""
        fifo = tmp_path / "pipe"
        os.mkfifo(fifo)
        for write in (lambda: atomic_write_text(fifo, "x"), lambda: check_output_file(fifo)):
            with pytest.raises(OutputError, match="not a regular file"):
                write()
        assert not fifo.is_file() and sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]
        with pytest.raises(OutputError, match="it is a folder"):
            atomic_write_text(tmp_path, "x")

    def test_a_file_where_a_folder_belongs_is_named(self, tmp_path):
        (tmp_path / "afile").write_text("")
        with pytest.raises(OutputError, match=r"cannot write \(.*afile is a file, not a folder\)"):
            atomic_write_text(tmp_path / "afile" / "sub" / "o.json", "x")

    def test_rejects_text_as_bytes(self, tmp_path):
        with pytest.raises(TypeError, match="takes bytes, got str"):
            atomic_write_bytes(tmp_path / "x", "text")


class TestOutputChecks:
    def test_a_new_folder_is_made_and_left_empty(self, tmp_path):
        out = check_output_folder(tmp_path / "a" / "b")
        assert out.is_dir() and list(out.iterdir()) == []

    def test_a_failed_block_leaves_no_empty_folder_it_made(self, tmp_path):
        (tmp_path / "kept").mkdir()
        with pytest.raises(RuntimeError), output_folder(tmp_path / "kept" / "a" / "b"):
            raise RuntimeError("failed before writing")
        assert list((tmp_path / "kept").iterdir()) == []
        with pytest.raises(RuntimeError), output_folder(tmp_path / "c" / "d") as out:
            (out / "part.json").write_text("{}")
            raise RuntimeError("failed after writing")
        assert (tmp_path / "c" / "d" / "part.json").is_file()
        with output_folder(tmp_path / "e") as out:
            pass
        assert out.is_dir()

    def test_a_claimed_folder_is_never_shared_and_goes_when_its_block_fails_empty(self, tmp_path):
        (tmp_path / "runs").mkdir()
        first, second = claim_folder(tmp_path / "runs", "t"), claim_folder(tmp_path / "runs", "t")
        assert (first.name, second.name) == ("t", "t-2") and first.is_dir() and second.is_dir()
        with pytest.raises(RuntimeError), output_folder(second, claimed=True):
            raise RuntimeError("failed before writing")
        assert not second.exists() and first.is_dir()
        (tmp_path / "file").write_text("x")
        with pytest.raises(OutputError, match="is a file, not a folder"):
            claim_folder(tmp_path / "file", "t")

    def test_a_file_in_the_way_is_named(self, tmp_path):
        (tmp_path / "f").write_text("x")
        with pytest.raises(OutputError, match=r"out .*f is a file, not a folder"):
            check_output_folder(tmp_path / "f", "out")
        with pytest.raises(OutputError, match=r"cannot be made \(.*f is a file, not a folder\)"):
            check_output_file(tmp_path / "f" / "g" / "x.png")
        assert (tmp_path / "f").read_text() == "x"

    def test_file_endings_and_folders(self, tmp_path):
        assert check_output_file(tmp_path / "x.PNG", suffixes=(".png",)) == tmp_path / "x.PNG"
        with pytest.raises(OutputError, match="must end in .png"):
            check_output_file(tmp_path / "x.jpg", suffixes=(".png",))
        with pytest.raises(OutputError, match="is a folder; give a file name"):
            check_output_file(tmp_path)


class TestWriteFailures:
    def test_a_failed_write_names_the_file_and_keeps_the_old_one(self, tmp_path, file_size_limit):
        path = tmp_path / "metrics.json"
        atomic_write_text(path, "old")
        with file_size_limit(1000), pytest.raises(OutputError, match=r"metrics.json: cannot write \(File too large\)"):
            atomic_write_bytes(path, b"x" * 5000)
        assert path.read_text() == "old"
        assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]  # no temporary file left


@pytest.mark.parametrize("command", [["render"], ["bench", "--quick"], ["run", "--mode", "oracle"],
                                     ["train-decoder", "--data", "d"], ["train-mirror-filter", "--data", "d"]])
def test_an_empty_out_is_refused_not_taken_for_the_current_folder(command, tmp_path, monkeypatch, capsys):
    from ledcomm.cli import main

    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as stop:
        main([*command, "--out", ""])
    assert stop.value.code == 2 and "--out: empty path" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # nothing written into the current folder


def test_an_output_folder_holding_others_files_is_refused_unless_it_is_an_earlier_run(tmp_path):
    refuse_others_files(tmp_path / "new", "--out")  # not there yet: fine
    refuse_others_files(tmp_path, "--out")  # there and empty: fine
    (tmp_path / "events.jsonl").write_text("mine")
    with pytest.raises(OutputError, match="already holds files; give a new or empty folder"):
        refuse_others_files(tmp_path, "--out")
    with pytest.raises(OutputError, match=r"no earlier run of this command \(no points\)"):
        refuse_others_files(tmp_path, "bench output folder", ours="points")
    (tmp_path / "points").mkdir()
    refuse_others_files(tmp_path, "bench output folder", ours="points")
    assert (tmp_path / "events.jsonl").read_text() == "mine"
