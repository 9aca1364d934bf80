"""Tests of datasets/generate.py on real renders: determinism across workers, resume after
SIGKILL, refusal of foreign folders, and errors before anything is rendered."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from datasets.generate import DISK_BYTES_PER_PIXEL, DatasetSpec, generate
from datasets.layout import DatasetLayout
from datasets.manifest import load_manifest, verify_dataset
from ledcomm.errors import ConfigError, DatasetError

ROOT = Path(__file__).resolve().parents[2]


def tree(root: Path) -> dict[str, bytes]:
    """Every file under `root` by relative path, with its bytes."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def assert_same_dataset(a: Path, b: Path) -> None:
    """Same files with the same bytes, except the absolute path in data.yaml and the card's `run` fields."""
    ta, tb = tree(a), tree(b)
    assert sorted(ta) == sorted(tb)
    for name in ta:
        if name == "data.yaml":
            assert ta[name].replace(str(a).encode(), b"DIR") == tb[name].replace(str(b).encode(), b"DIR")
        elif name == "manifest.json":
            ma, mb = json.loads(ta[name]), json.loads(tb[name])
            ma.pop("run"), mb.pop("run")
            assert ma == mb
        else:
            assert ta[name] == tb[name], name


class TestDatasetSpec:
    @pytest.mark.parametrize("kwargs, text", [
        ({"n_images": 0}, r"images: the number of images must be an integer >= 1, got 0"),
        ({"n_images": -3}, r"got -3"),
        ({"seed": -1}, r"seed: must be an integer >= 0"),
        ({"train_fraction": 0.0}, r"split: the train fraction must be in \(0, 1\], got 0.0"),
        ({"train_fraction": 1.5}, r"split: the train fraction must be in \(0, 1\]"),
        ({"config": {"camera": {}}}, r"config must be a RenderConfig"),
    ])
    def test_invalid(self, make_spec, kwargs, text):
        with pytest.raises(ConfigError, match=text):
            make_spec(**kwargs)

    def test_identity_is_json_and_complete(self, make_spec):
        identity = make_spec().identity()
        assert json.loads(json.dumps(identity)) == identity
        assert {"generator", "format_version", "seed", "images", "train_fraction", "config",
                "crop_geometry"} <= set(identity)
        assert identity["config"]["camera"]["width"] == 160
        assert make_spec(seed=6).identity() != identity


class TestGenerate:
    def test_layout_and_counts(self, make_spec, dataset):
        layout = DatasetLayout(dataset)
        manifest = verify_dataset(dataset)
        counts = manifest["counts"]
        assert counts["images"]["train"] + counts["images"]["val"] == 12
        for split in ("train", "val"):
            assert len(list(layout.images(split).glob("*.png"))) == counts["images"][split]
            assert len(list(layout.crops(split).glob("*.png"))) == counts["crops"][split]
            assert len(layout.crops_jsonl(split).read_text().splitlines()) == counts["crops"][split]
            assert len(layout.reflections_jsonl(split).read_text().splitlines()) == counts["images"][split]
        assert not layout.work.exists()
        assert sum(counts["labels"].values()) > 0 and sum(counts["crops"].values()) > 0
        names = sorted(p.name for p in layout.images("train").glob("*.png"))
        assert all(len(n) == len("000000.png") for n in names)

    def test_workers_give_identical_files(self, make_spec, dataset, tmp_path):
        result = generate(make_spec(), tmp_path / "k2", workers=2, shard_size=4)
        assert result.workers == 2 and result.rendered == 12
        assert load_manifest(tmp_path / "k2")["run"]["workers"] == 2
        assert_same_dataset(dataset, tmp_path / "k2")

    def test_shard_size_does_not_change_files(self, make_spec, dataset, tmp_path):
        generate(make_spec(), tmp_path / "s5", shard_size=5)
        assert_same_dataset(dataset, tmp_path / "s5")

    def test_rerun_of_finished_dataset_renders_nothing(self, make_spec, dataset):
        before = tree(dataset)
        result = generate(make_spec(), dataset)
        assert result.rendered == 0 and not result.resumed and result.to_json()["already_complete"]
        assert tree(dataset) == before

    def test_rerun_of_a_damaged_dataset_says_so(self, make_spec, dataset, tmp_path):
        import shutil

        damaged = tmp_path / "damaged"
        shutil.copytree(dataset, damaged)
        label = next((damaged / "labels" / "train").glob("*.txt"))
        label.unlink()
        with pytest.raises(DatasetError, match=f"{label}: listed in the dataset card but missing: the dataset is "
                                               "damaged; pass --overwrite"):
            generate(make_spec(), damaged)
        (damaged / "crops" / "train.jsonl").write_text("")
        result = generate(make_spec(), damaged, overwrite=True)
        assert result.rendered == 12
        assert_same_dataset(dataset, damaged)

    def test_a_file_slipped_in_or_a_card_edited_is_caught(self, dataset, tmp_path):
        import json
        import shutil

        copy = tmp_path / "copy"
        shutil.copytree(dataset, copy)
        extra = copy / "images" / "train" / "000099.png"
        shutil.copyfile(next((copy / "images" / "train").glob("*.png")), extra)
        with pytest.raises(DatasetError, match=f"{extra}: not in the dataset card"):
            verify_dataset(copy)
        extra.unlink()
        card = json.loads((copy / "manifest.json").read_text())
        for change, message in (({"files": {}}, "not in the dataset card"),
                                ({"files": [1]}, "'files' is not an object"),
                                ({"counts": "x"}, "'counts' is not an object"),
                                ({"counts": {**card["counts"], "images": {"train": 99, "val": 0}}},
                                 "counts 99 train images, its file table lists")):
            (copy / "manifest.json").write_text(json.dumps({**card, **change}))
            with pytest.raises(DatasetError, match=message):
                verify_dataset(copy)

    def test_other_spec_is_refused_and_nothing_is_touched(self, make_spec, dataset):
        before = tree(dataset)
        with pytest.raises(DatasetError, match=r"holds a dataset made with another spec \(differs in: seed\); "
                                               r"pass --overwrite"):
            generate(make_spec(seed=6), dataset)
        with pytest.raises(DatasetError, match=r"differs in: images"):
            generate(make_spec(n_images=13), dataset)
        with pytest.raises(DatasetError, match=r"differs in: config\.name\)"):
            generate(make_spec(config=make_spec().config.from_dict({"name": "x"}, base=make_spec().config)),
                     dataset)
        assert tree(dataset) == before

    def test_overwrite_replaces(self, make_spec, tmp_path):
        out = tmp_path / "ds"
        generate(make_spec(n_images=2), out)
        (out / "notes.txt").write_text("mine")
        result = generate(make_spec(n_images=3, seed=9), out, overwrite=True)
        assert result.rendered == 3 and load_manifest(out)["spec"]["seed"] == 9
        assert (out / "notes.txt").read_text() == "mine"  # only dataset entries are removed
        verify_dataset(out)

    def test_corrupt_manifest(self, make_spec, tmp_path):
        out = tmp_path / "ds"
        generate(make_spec(n_images=2), out)
        (out / "manifest.json").write_text('{"format": "ledcomm-dataset", "spe')
        with pytest.raises(DatasetError, match=r"manifest\.json: corrupt dataset card, not valid JSON"):
            generate(make_spec(n_images=2), out)
        assert generate(make_spec(n_images=2), out, overwrite=True).rendered == 2
        verify_dataset(out)

    def test_foreign_dataset_files_are_refused(self, make_spec, tmp_path):
        (tmp_path / "ds" / "images").mkdir(parents=True)
        with pytest.raises(DatasetError, match="holds dataset files but no dataset card"):
            generate(make_spec(n_images=2), tmp_path / "ds")

    @pytest.mark.parametrize("overwrite", [False, True])
    def test_a_folder_of_other_files_is_not_rendered_into(self, make_spec, tmp_path, overwrite):
        run = tmp_path / "run"
        run.mkdir()
        for name in ("metrics.json", "events.jsonl", "trajectories.png", "episode.mp4"):
            (run / name).write_text(name)
        with pytest.raises(DatasetError, match=r"run holds other files \(episode.mp4, events.jsonl, metrics.json, "
                                               r"\.\.\.\) and no dataset; render into a new or empty folder"):
            generate(make_spec(n_images=2), run, overwrite=overwrite)
        assert sorted(p.name for p in run.iterdir()) == ["episode.mp4", "events.jsonl", "metrics.json",
                                                         "trajectories.png"]  # not even the writer's lock file
        empty = tmp_path / "empty"
        empty.mkdir()
        assert generate(make_spec(n_images=2), empty).rendered == 2  # an empty folder is a new one

    def test_one_writer_at_a_time(self, make_spec, tmp_path):
        import fcntl

        out = tmp_path / "ds"
        out.mkdir()
        with open(out / ".ledcomm-lock", "a+b") as held:
            fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
            with pytest.raises(DatasetError, match="is being written by another ledcomm render right now"):
                generate(make_spec(n_images=2), out)
            assert [p.name for p in out.iterdir()] == [".ledcomm-lock"]
        assert generate(make_spec(n_images=2), out).rendered == 2

    def test_unwritable_output(self, make_spec, tmp_path):
        (tmp_path / "file").write_text("x")
        with pytest.raises(DatasetError, match="exists and is not a folder"):
            generate(make_spec(n_images=2), tmp_path / "file")
        with pytest.raises(DatasetError, match="cannot write the output folder"):
            generate(make_spec(n_images=2), tmp_path / "file" / "ds")

    def test_a_dataset_its_disk_cannot_hold_is_refused_and_nothing_is_touched(self, make_spec, dataset, tmp_path):
        n = 2 * int(shutil.disk_usage(tmp_path).free / (160 * 120 * DISK_BYTES_PER_PIXEL)) + 100
        gb = r"[0-9,]+\.[0-9] GB"
        with pytest.raises(DatasetError, match=rf"{n} images at 160x120 need about {gb}, {gb} is free there "
                                               r"\(render fewer --images"):
            generate(make_spec(n_images=n), tmp_path / "ds")
        assert not (tmp_path / "ds").exists()
        before = tree(dataset)
        with pytest.raises(DatasetError, match="GB is free there"):  # the dataset it would replace stays
            generate(make_spec(n_images=n), dataset, overwrite=True)
        assert tree(dataset) == before

    def test_the_disk_estimate_is_near_what_a_render_takes(self, make_spec, dataset):
        per_image = sum(len(b) for b in tree(dataset).values()) / make_spec().n_images
        assert 0.5 < per_image / (160 * 120 * DISK_BYTES_PER_PIXEL) < 1.5

    @pytest.mark.parametrize("kwargs, text", [({"workers": 0}, "workers: must be an integer >= 1"),
                                              ({"shard_size": 0}, "shard_size: must be an integer >= 1")])
    def test_bad_arguments(self, make_spec, tmp_path, kwargs, text):
        with pytest.raises(ConfigError, match=text):
            generate(make_spec(n_images=2), tmp_path / "ds", **kwargs)
        assert not (tmp_path / "ds").exists()


_CHILD = """
import json, sys
from datasets.generate import DISK_BYTES_PER_PIXEL, DatasetSpec, generate
from sim_render.config import RenderConfig
spec = json.loads(sys.argv[1])
spec["config"] = RenderConfig.from_dict(spec["config"])
generate(DatasetSpec(**spec), sys.argv[2], workers=int(sys.argv[3]), shard_size=2)
"""


def _start_and_kill(spec, out: Path, workers: int, min_markers: int, group: bool) -> None:
    """Run the generation of `spec` in a child process and SIGKILL it mid-run: the whole process
    group (`group`), or the main process alone, which orphans its workers."""
    fields = {"config": spec.config.to_dict(), "n_images": spec.n_images, "seed": spec.seed,
              "train_fraction": spec.train_fraction, "preset": spec.preset}
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    args = [sys.executable, "-c", _CHILD, json.dumps(fields), str(out), str(workers)]
    child = subprocess.Popen(args, cwd=ROOT, env=env, start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    work = DatasetLayout(out).work
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and child.poll() is None:
        if len(list(work.glob("shard-*.json"))) >= min_markers:
            break
        time.sleep(0.01)
    assert child.poll() is None, f"the child finished or failed before the kill: {child.stderr.read()!r}"
    if group:
        os.killpg(child.pid, signal.SIGKILL)
    else:
        os.kill(child.pid, signal.SIGKILL)
    child.wait()
    child.stderr.close()


class TestResume:
    def test_sigkill_then_rerun_equals_uninterrupted(self, make_spec, dataset, tmp_path):
        out = tmp_path / "killed"
        _start_and_kill(make_spec(), out, workers=1, min_markers=2, group=True)
        layout = DatasetLayout(out)
        assert not layout.manifest.exists() and layout.work_spec.exists()
        markers = len(list(layout.work.glob("shard-*.json")))
        assert 2 <= markers < 6
        result = generate(make_spec(), out, shard_size=2)
        assert result.resumed and result.rendered == 12 - 2 * markers
        verify_dataset(out)
        assert_same_dataset(dataset, out)

    def test_sigkill_of_parallel_main_process_then_rerun_with_other_workers(self, make_spec, dataset, tmp_path):
        out = tmp_path / "killed2"
        _start_and_kill(make_spec(), out, workers=2, min_markers=1, group=False)
        time.sleep(1.0)  # orphaned workers notice their parent is gone and stop before their next sample
        result = generate(make_spec(), out, workers=1, shard_size=2)
        assert result.resumed
        assert not list(out.rglob("*.tmp"))
        assert_same_dataset(dataset, out)

    def test_rerun_with_another_spec_while_unfinished_is_refused(self, make_spec, tmp_path):
        out = tmp_path / "ds"
        layout = DatasetLayout(out)
        layout.work.mkdir(parents=True)
        layout.work_spec.write_text(json.dumps(make_spec().identity()))
        with pytest.raises(DatasetError, match=r"holds an unfinished dataset with another spec \(differs in: seed\)"):
            generate(make_spec(seed=1), out)
        assert layout.work_spec.exists()


def test_dataset_spec_is_frozen(make_spec):
    with pytest.raises(AttributeError):
        make_spec().seed = 3  # type: ignore[misc]
    assert isinstance(make_spec(), DatasetSpec)
