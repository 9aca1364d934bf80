"""Reading a dataset's JSONL files back: crop lines and reflection lines (no torch needed).

A crop line holds: `crop`, `image`, `tower` (index among the image's real towers),
`robot_index`, `box` (x1, y1, x2, y2 px in the full frame), `rows` (8 ints: 0..5 a data
colour, -1 not visible), `row_visibility` (8 floats in [0, 1]), `frame` (the 8 symbols
the tower showed, 6 = off), `valid_message`, `message` (`Message.to_json()` or null),
`height_px`, `reflected` (always false: reflected towers get no crop) and `conditions`.
The `conditions` hold at least distance_m, bearing_rad, elevation_rad, ambient, reflection,
blur_px, noise, occlusion and exposure (see `sim_render.labels.TOWER_CONDITIONS`). Their
distance_m runs from the camera's optical centre to the tower's centre, and bearing_rad is
the camera-frame angle positive to the **right** (image x), the opposite sign of an
`Observation`'s bearing (positive left, from the robot's centre).
A reflection line holds per image (every image has one): `image`, `width`, `height`,
`objects` (reflected objects: `cls`, `name`, `box`, `reflected`), `towers` (reflected
towers, with the keys of a crop line's tower) and the scene `conditions`.
"""

from __future__ import annotations

import json
from pathlib import Path

from datasets.crops import check_box
from datasets.layout import DatasetLayout
from datasets.manifest import load_manifest
from ledcomm.errors import ConfigError, DatasetError
from ledcomm.frame import N_ROWS
from ledcomm.message import Message
from ledcomm.palette import N_DATA_SYMBOLS, NOT_VISIBLE
from ledcomm.values import is_integer, is_real

CROP_KEYS: tuple[str, ...] = ("crop", "image", "rows", "row_visibility", "valid_message", "message", "height_px",
                              "conditions")


def read_jsonl(path: Path) -> list[dict]:
    """Every line of a JSONL file as a dict.

    Raises:
        DatasetError: missing file, or a line that is not a JSON object (names file and line).
    """
    return [item for _number, item in numbered_jsonl(path)]


def numbered_jsonl(path: Path) -> list[tuple[int, dict]]:
    """`read_jsonl` with each object's line number in the file (blank lines skipped, but counted).

    Raises:
        DatasetError: as `read_jsonl`.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DatasetError(f"{path}: missing") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DatasetError(f"{path}: unreadable ({err.__class__.__name__})") from None
    out = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            item = json.loads(line)
        except json.JSONDecodeError:
            raise DatasetError(f"{path}:{number}: not valid JSON") from None
        if not isinstance(item, dict):
            raise DatasetError(f"{path}:{number}: expected a JSON object")
        out.append((number, item))
    return out


def _check_crop(item: dict, where: str) -> dict:
    missing = [k for k in CROP_KEYS if k not in item]
    if missing:
        raise DatasetError(f"{where}: crop line lacks {', '.join(missing)}")
    rows = item["rows"]
    if not (isinstance(rows, list) and len(rows) == N_ROWS
            and all(is_integer(r) and -1 <= r < N_DATA_SYMBOLS for r in rows)):  # true is no row label
        raise DatasetError(f"{where}: rows must be {N_ROWS} ints in -1..{N_DATA_SYMBOLS - 1}, got {rows!r}")
    vis = item["row_visibility"]
    if not (isinstance(vis, list) and len(vis) == N_ROWS and all(is_real(v) and 0 <= v <= 1 for v in vis)):
        raise DatasetError(f"{where}: row_visibility must be {N_ROWS} shares in [0, 1], got {vis!r}")
    height = item["height_px"]
    if not (is_real(height) and height >= 0):  # NaN or -5 dropped the crop from scoring without a word
        raise DatasetError(f"{where}: height_px must be a finite number >= 0, got {height!r}")
    if not isinstance(item["crop"], str) or Path(item["crop"]).name != item["crop"]:
        raise DatasetError(f"{where}: crop must be a file name in its split's crop folder, got {item['crop']!r}")
    if not isinstance(item["conditions"], dict):
        raise DatasetError(f"{where}: conditions must be an object, got {type(item['conditions']).__name__}")
    if "box" in item:
        try:
            check_box(item["box"])
        except ConfigError as err:
            raise DatasetError(f"{where}: {err}") from None
    if item["valid_message"] != (item["message"] is not None):
        raise DatasetError(f"{where}: valid_message and message disagree")
    return item


def crop_records(root: Path, split: str) -> list[dict]:
    """The checked crop lines of one split (`crops/{split}.jsonl`).

    Raises:
        DatasetError: missing file, a malformed line (names file and line), or fewer or more lines than
            the dataset card lists.
    """
    layout = DatasetLayout(root)
    path = layout.crops_jsonl(split)
    records = [_check_crop(item, f"{path}:{n}") for n, item in numbered_jsonl(path)]
    if layout.manifest.is_file():  # a finished dataset: its card says how many crops the split holds
        listed = load_manifest(layout.root)["counts"].get("crops", {}).get(split)
        if listed is not None and listed != len(records):
            raise DatasetError(f"{path}: {len(records)} crop lines, its dataset card lists {listed}: the dataset "
                               "is damaged (ledcomm render --overwrite renders it again)")
    return records


def reflection_records(root: Path, split: str) -> list[dict]:
    """The reflection lines of one split (`reflections/{split}.jsonl`), one per image."""
    return read_jsonl(DatasetLayout(root).reflections_jsonl(split))


def row_labels(rows: list[int]) -> list[int]:
    """Decoder class per row: the symbol, or `NOT_VISIBLE` (6) for -1."""
    return [NOT_VISIBLE if r < 0 else int(r) for r in rows]


def true_message(record: dict) -> Message | None:
    """The `Message` a crop line's tower showed, or None when its frame is not a valid message."""
    return None if record["message"] is None else Message.from_json(record["message"])
