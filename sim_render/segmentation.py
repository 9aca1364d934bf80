"""Reading pybullet's segmentation buffer: (body, link) per pixel, boxes and pixel counts.

With `ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX` a pixel holds `body | (link + 1) << 24`
(the base link is -1, so its field is 0) and -1 where nothing was hit.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

MAX_BODIES = 62
"""Bodies (and links per body) a world may hold, so (body, link) packs into one small label."""

_SLOTS = 64
"""Label slots per body (a power of two above MAX_BODIES + 1: ids are packed with a bit mask)."""
Boxes = dict[tuple[int, int], tuple[int, int, int, int]]


def label_boxes(seg: np.ndarray) -> tuple[Boxes, dict[tuple[int, int], int]]:
    """Per (body, link) in view: tight pixel box (x0, y0, x1, y1) and pixel count.

    Body ids and links below `MAX_BODIES` are packed into one label per pixel (empty
    pixels get the last label, which is left out), so one `find_objects` and one
    `bincount` cover every object of the frame.

    Args:
        seg: int32 (H, W) segmentation buffer.
    """
    lab = (seg & (_SLOTS - 1)) * _SLOTS + ((seg >> 24) & (_SLOTS - 1)) + 1
    counts = np.bincount(lab.ravel(), minlength=_SLOTS * _SLOTS + 1)
    boxes: Boxes = {}
    sizes: dict[tuple[int, int], int] = {}
    for i, sl in enumerate(ndimage.find_objects(lab, max_label=_SLOTS * _SLOTS - 1), start=1):
        if sl is None:
            continue
        body, link_field = divmod(i - 1, _SLOTS)
        key = (body, link_field - 1)
        boxes[key] = (sl[1].start, sl[0].start, sl[1].stop, sl[0].stop)
        sizes[key] = int(counts[i])
    return boxes, sizes
