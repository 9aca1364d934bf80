"""One rendered `Sample` → its files in a dataset folder, and the record the card is built from.

Per sample the writer makes the full frame PNG, its YOLO label file (real objects only)
and one crop PNG per real tower. A real tower's `led_tower` label is the same box its crop
is cut from (see `yolo_boxes`). Boxes without area get no label and no crop.
Reflected towers get no crop: a decoder is trained on what the robot should read, and a
mirror image is what the detector must ignore. Their boxes and truth go to the
reflections sidecar with the reflected objects, for the reflection false-positive metric.
"""

from __future__ import annotations

from datasets.crops import CropGeometry, crop_tower
from datasets.io import atomic_write_text, to_jsonable, write_png
from datasets.layout import IMAGE_SUFFIX, LABEL_SUFFIX, DatasetLayout
from datasets.yolo import yolo_line
from sim_render.classes import LED_TOWER


def crop_name(image_stem: str, tower: int) -> str:
    """File name of crop number `tower` (0-based among the image's real towers)."""
    return f"{image_stem}_t{tower}{IMAGE_SUFFIX}"


def _box(box) -> list[float]:
    return [float(v) for v in box]


def has_area(box) -> bool:
    """True when a box has positive width and height (a label or crop needs both)."""
    x1, y1, x2, y2 = (float(v) for v in box)
    return x2 > x1 and y2 > y1


def cropped_towers(sample) -> list:
    """The real (not reflected) towers that get a crop and a `led_tower` label, in render order:
    those whose box has area and with some part of a row in view."""
    return [t for t in sample.towers if not t.reflected and has_area(t.box) and max(t.row_visibility) > 0.0]


def yolo_boxes(sample) -> list[tuple[int, list[float]]]:
    """The `(cls, box)` pairs that become YOLO labels, in pixels.

    Real objects with area, except that a real tower's label is its band box
    (`TowerLabel.box`: the 8 rows, occluded parts included, clipped to the image) instead of
    the tight box of its visible pixels: the crop is cut from that box, so a detector that
    learns it gives the decoder at inference the same crop it was trained on.
    """
    boxes = [(int(o.cls), _box(o.box)) for o in sample.objects
             if not o.reflected and int(o.cls) != LED_TOWER and has_area(o.box)]
    return boxes + [(LED_TOWER, _box(t.box)) for t in cropped_towers(sample)]


def write_sample(layout: DatasetLayout, index: int, seed: int, split: str, stem: str, sample,
                 geometry: CropGeometry) -> dict:
    """Write one sample's image, label and crops atomically and return its record.

    Args:
        layout: the dataset folder.
        index: sample index in the dataset (0-based).
        seed: the render seed of this sample.
        split: `"train"` or `"val"`.
        stem: file stem, the zero-padded index.
        sample: a `sim_render.sample.Sample`.
        geometry: crop geometry.

    Returns:
        JSON-ready record: index, seed, split, image name and size, YOLO boxes (px), the
        crop lines, the reflections line, the scene conditions and `files` {relative path: sha256}.
    """
    image = sample.image
    height, width = image.shape[:2]
    image_name = stem + IMAGE_SUFFIX
    files: dict[str, str] = {}

    path = layout.images(split) / image_name
    files[layout.relative(path)] = write_png(path, image)

    boxes = yolo_boxes(sample)
    label_text = "".join(yolo_line(cls, box, width, height) for cls, box in boxes)
    path = layout.labels(split) / (stem + LABEL_SUFFIX)
    files[layout.relative(path)] = atomic_write_text(path, label_text)

    crops = []
    for k, tower in enumerate(cropped_towers(sample)):
        name = crop_name(stem, k)
        path = layout.crops(split) / name
        files[layout.relative(path)] = write_png(path, crop_tower(image, tower.box, geometry))
        crops.append({"crop": name, "image": image_name, "tower": k, **to_jsonable(tower.to_json())})

    reflections = {
        "image": image_name,
        "width": int(width),
        "height": int(height),
        "objects": [to_jsonable(o.to_json()) for o in sample.objects if o.reflected],
        "towers": [to_jsonable(t.to_json()) for t in sample.towers if t.reflected],
        "conditions": to_jsonable(sample.conditions),
    }
    return {
        "index": int(index),
        "seed": int(seed),
        "split": split,
        "image": image_name,
        "width": int(width),
        "height": int(height),
        "labels": [[cls, *box] for cls, box in boxes],
        "crops": crops,
        "reflections": reflections,
        "files": files,
    }
