"""Tests of datasets/writer.py: one real rendered sample → image, labels, crops and its record."""

import numpy as np
import pytest

from datasets.crops import DEFAULT_GEOMETRY, crop_tower
from datasets.io import read_png, sha256_file
from datasets.layout import DatasetLayout
from datasets.seeds import sample_seed
from datasets.writer import cropped_towers, has_area, write_sample, yolo_boxes
from sim_render.classes import LED_TOWER


@pytest.fixture(scope="module")
def written(tmp_path_factory, make_spec):
    """Samples rendered until one shows a real tower (and, if the preset makes one within reach, a reflection)."""
    from sim_render.sample import render_sample

    config = make_spec().config
    layout = DatasetLayout(tmp_path_factory.mktemp("writer"))
    for folder in layout.output_dirs():
        folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i in range(40):
        seed = sample_seed(11, i)
        sample = render_sample(seed, config)
        if cropped_towers(sample):
            out.append((sample, write_sample(layout, i, seed, "train", f"{i:06d}", sample, DEFAULT_GEOMETRY)))
        if len(out) == 3:
            break
    assert out, "no sample with a visible tower in 40 renders"
    return layout, out


class TestWriteSample:
    def test_files_exist_with_their_hashes(self, written):
        layout, items = written
        for _, record in items:
            assert record["image"] == f"{record['index']:06d}.png"
            for rel, digest in record["files"].items():
                assert sha256_file(layout.root / rel) == digest

    def test_image_is_the_render(self, written):
        layout, items = written
        sample, record = items[0]
        assert np.array_equal(read_png(layout.images("train") / record["image"]), sample.image)
        assert (record["width"], record["height"]) == (sample.image.shape[1], sample.image.shape[0])

    def test_labels_are_real_objects_only(self, written):
        layout, items = written
        for sample, record in items:
            lines = (layout.labels("train") / record["image"].replace(".png", ".txt")).read_text().splitlines()
            assert len(lines) == len(record["labels"]) == len(yolo_boxes(sample))
            classes = [int(line.split()[0]) for line in lines]
            real = [o for o in sample.objects if not o.reflected and o.cls != LED_TOWER and has_area(o.box)]
            assert sum(c != LED_TOWER for c in classes) == len(real)
            # a real tower is labelled with the band box its crop is cut from
            towers = [b for c, *b in record["labels"] if c == LED_TOWER]
            assert towers == [list(t.box) for t in cropped_towers(sample)]
            mirrored = {tuple(o.box) for o in sample.objects if o.reflected}
            mirrored |= {tuple(t.box) for t in sample.towers if t.reflected}
            assert not mirrored & {tuple(b) for _, *b in record["labels"]}

    def test_one_crop_per_real_tower(self, written):
        layout, items = written
        for sample, record in items:
            towers = cropped_towers(sample)
            assert len(record["crops"]) == len(towers)
            for k, (tower, line) in enumerate(zip(towers, record["crops"], strict=True)):
                assert line["crop"] == f"{record['index']:06d}_t{k}.png" and line["tower"] == k
                assert line["rows"] == list(tower.rows) and line["reflected"] is False
                assert line["valid_message"] == (tower.message is not None)
                crop = read_png(layout.crops("train") / line["crop"])
                assert crop.shape == (96, 32, 3)
                assert np.array_equal(crop, crop_tower(sample.image, tower.box))

    def test_reflections_line(self, written):
        _, items = written
        for sample, record in items:
            line = record["reflections"]
            assert len(line["objects"]) == sum(o.reflected for o in sample.objects)
            assert len(line["towers"]) == sum(t.reflected for t in sample.towers)
            assert all(o["reflected"] for o in line["objects"] + line["towers"])


class TestHasArea:
    @pytest.mark.parametrize("box, expected", [((0, 0, 1, 1), True), ((3, 0, 3, 5), False), ((0, 4, 2, 4), False)])
    def test_cases(self, box, expected):
        assert has_area(box) is expected
