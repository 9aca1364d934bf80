"""The perception pipeline: camera frames → YOLO → tower crops → decoder → `ledcomm.decode` → `Observation`s.

Frames from many robots go through in one batch (one detector call, one decoder call).
Distances come from box geometry: a robot's from its LED tower's pixel height and the
known tower height (the 8-row band, `tower_height_m`), other objects' from the bottom of
their box on the floor plane seen from the camera's mounting height and pitch. Bearings
are angles from the optical axis, positive to the left.

A `TemporalFilter` per camera stream associates tower boxes across frames and votes the
row probabilities of the last k frames, which turns frame-level read errors into fewer
message-level errors.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from datasets.crops import CropGeometry, complete_clipped_box, cut_edges
from detectors.led_decoder import MIN_ROW_CONFIDENCE, LedDecoder, read_symbols
from detectors.scoring import box_iou
from detectors.types import OBSERVATION_KINDS, Detection, Observation, is_box, overlaps_frame
from ledcomm.codec import decode
from ledcomm.errors import ConfigError, DecodeError, StateError, WeightsError
from ledcomm.frame import N_ROWS, LedFrame
from ledcomm.palette import N_CLASSES
from ledcomm.values import is_integer, is_real
from sim_render.classes import CLASS_NAMES, LED_TOWER, ROBOT

CUT_TOWER_ASPECT = 0.5
"""Width / height of a tower box that the frame's top or bottom edge cuts: the towers cut are near ones, and up
close the box is relatively taller than the 0.56 of the crop geometry (on `eval_nominal`, the cut towers'
width / full height has median 0.49-0.51). Perception completes such a box to this aspect before taking the
range from its height; uncompleted, near robots read up to 1.8× too far (median 1.33× under 0.4 m)."""

_RANGE_GEOMETRY = CropGeometry(tower_aspect=CUT_TOWER_ASPECT, aspect_taper=0.0)


def whole_tower_box(box: tuple[float, float, float, float], cam: CameraModel) -> tuple[float, float, float, float]:
    """A tower box the frame's edge cuts, grown to the tower's whole height (what its range is taken from).

    Cut at the top or bottom only: completed from its width (`datasets.crops.complete_clipped_box`,
    `CUT_TOWER_ASPECT`). Cut on two sides (a corner): at least as tall as its width says, a lower bound.
    Uncut, or cut at the sides only: unchanged.
    """
    x1, y1, x2, y2 = complete_clipped_box(box, cam.width, cam.height, _RANGE_GEOMETRY)
    top, bottom, left, right = cut_edges(box, cam.width, cam.height)
    if (top or bottom) and (left or right):  # cut on both axes, kept above (no complete_corners): grow the height
        grow = max(0.0, _RANGE_GEOMETRY.tower_height(x2 - x1, cam.height) - (y2 - y1))
        y1, y2 = (y1 - grow, y2) if top else (y1, y2 + grow)
    return x1, y1, x2, y2


@dataclass(frozen=True)
class CameraModel:
    """What perception knows of the camera.

    Attributes:
        width, height: resolution in pixels (> 0).
        hfov_deg: horizontal field of view, degrees, in (0, 170).
        mount_height_m: optical centre above the floor, metres (> 0), for floor-plane distances.
        pitch_deg: camera tilt, degrees, positive looking up, in [-60, 60].
        forward_m: how far ahead of the robot's centre the optical centre sits along the view
            axis, metres (>= 0); observations are given from the robot's centre (`centred`).
    """

    width: int = 320
    height: int = 240
    hfov_deg: float = 60.0
    mount_height_m: float = 0.154
    pitch_deg: float = 0.0
    forward_m: float = 0.0

    def __post_init__(self) -> None:
        if not (is_integer(self.width) and is_integer(self.height) and self.width > 0 and self.height > 0):
            raise ConfigError(f"camera resolution must be positive whole pixels, got {self.width!r}x{self.height!r}")
        for name in ("hfov_deg", "mount_height_m", "pitch_deg", "forward_m"):
            if not is_real(getattr(self, name)):
                raise ConfigError(f"camera {name} must be a finite number, got {getattr(self, name)!r}")
        if not 0.0 < self.hfov_deg < 170.0:
            raise ConfigError(f"camera hfov_deg {self.hfov_deg} out of (0, 170)")
        if not self.mount_height_m > 0:
            raise ConfigError(f"camera mount_height_m {self.mount_height_m} must be > 0")
        if not -60.0 <= self.pitch_deg <= 60.0:
            raise ConfigError(f"camera pitch_deg {self.pitch_deg} out of [-60, 60]")
        if not 0.0 <= self.forward_m < 1.0:
            raise ConfigError(f"camera forward_m {self.forward_m} out of [0, 1)")

    @property
    def fx(self) -> float:
        """Focal length in pixels (square pixels)."""
        return 0.5 * self.width / math.tan(math.radians(self.hfov_deg) / 2.0)

    def bearing(self, u: float) -> float:
        """Bearing (radians, positive left) of image column `u` (pixels)."""
        return math.atan2(self.width / 2.0 - u, self.fx)

    def centred(self, range_m: float, bearing_rad: float) -> tuple[float, float]:
        """A point seen `range_m` from the optical centre at `bearing_rad` as (range, bearing) from the robot's
        centre (the camera sits `forward_m` ahead of it on its view axis)."""
        x = self.forward_m + range_m * math.cos(bearing_rad)
        y = range_m * math.sin(bearing_rad)
        return math.hypot(x, y), math.atan2(y, x)

    def distance_from_height(self, box: tuple[float, float, float, float], height_m: float) -> float:
        """Range (metres) to an upright object of known height from its box's pixel height."""
        px = max(box[3] - box[1], 1e-3)
        return self.fx * height_m / px / math.cos(self.bearing((box[0] + box[2]) / 2.0))

    def distance_on_floor(self, box: tuple[float, float, float, float]) -> float:
        """Range (metres) to the floor point under the box's bottom edge; NaN above the horizon."""
        below = math.atan2(box[3] - self.height / 2.0, self.fx) - math.radians(self.pitch_deg)
        if below <= 1e-3:
            return math.nan
        forward = self.mount_height_m / math.tan(below)
        return forward / math.cos(self.bearing((box[0] + box[2]) / 2.0))


@dataclass
class _Tower:
    """One tower read in one frame (internal)."""

    box: tuple[float, float, float, float]
    confidence: float
    probs: np.ndarray  # (8, 7)
    robot_box: tuple[float, float, float, float] | None = None
    track_id: int | None = None


@dataclass
class _Track:
    track_id: int
    box: tuple[float, float, float, float]
    history: deque
    missed: int = 0


@dataclass
class TemporalFilter:
    """Per-neighbour vote over the last `k` frames of one camera stream.

    Towers are associated to tracks greedily by IoU of their boxes (a robot moves little
    between frames); a track's row probabilities of the last `k` frames are combined by
    summing log-probabilities (independent reads), and the vote replaces the frame's read.
    Tracks unseen for more than `max_missed` frames are dropped.

    Attributes:
        k: frames voted (>= 1; 1 disables the vote).
        min_iou: lowest IoU that continues a track, in (0, 1].
        max_missed: frames a track survives unseen (>= 0).
    """

    k: int = 5
    min_iou: float = 0.3
    max_missed: int = 2
    _tracks: list[_Track] = field(default_factory=list, repr=False)
    _next_id: int = field(default=0, repr=False)

    def __post_init__(self) -> None:
        if not is_integer(self.k) or self.k < 1:
            raise ConfigError(f"temporal filter k {self.k!r}: must be an integer >= 1")
        if not (is_real(self.min_iou) and 0.0 < self.min_iou <= 1.0):
            raise ConfigError(f"temporal filter min_iou {self.min_iou!r}: must be in (0, 1]")
        if not is_integer(self.max_missed) or self.max_missed < 0:
            raise ConfigError(f"temporal filter max_missed {self.max_missed!r}: must be an integer >= 0")
        self.k, self.max_missed = int(self.k), int(self.max_missed)

    def reset(self) -> None:
        """Forget every track; track ids start again at 0, as in a new filter."""
        self._tracks.clear()
        self._next_id = 0

    def update(
        self, boxes: list[tuple[float, float, float, float]], probs: list[np.ndarray]
    ) -> tuple[list[int], list[np.ndarray]]:
        """Feed one frame's towers.

        Args:
            boxes: tower boxes (xyxy pixels) of this frame.
            probs: their row probabilities, (8, 7) each.

        Returns:
            track ids and voted probabilities (8, 7), one per input tower.

        Raises:
            StateError: not one probability table per box, a box that is not 4 finite numbers, or a table
                that is not (8, 7) probabilities in [0, 1] (each named by its index); the tracks are left as
                they were.
        """
        probs = _checked_towers(boxes, probs)
        ids: list[int | None] = [None] * len(boxes)
        if self._tracks and boxes:
            iou = box_iou(np.array(boxes), np.array([t.box for t in self._tracks]))
            n_tracks = len(self._tracks)
            pairs = sorted(((iou[i, j], i, j) for i in range(len(boxes)) for j in range(n_tracks)), reverse=True)
            used_t: set[int] = set()
            for v, i, j in pairs:
                if v < self.min_iou:
                    break
                if ids[i] is None and j not in used_t:
                    ids[i] = j
                    used_t.add(j)
        seen = set()
        voted = []
        out_ids = []
        for i, (box, p) in enumerate(zip(boxes, probs, strict=True)):
            if ids[i] is None:
                track = _Track(self._next_id, box, deque(maxlen=self.k))
                self._next_id += 1
                self._tracks.append(track)
            else:
                track = self._tracks[ids[i]]
                track.box = box
                track.missed = 0
            track.history.append(p)
            seen.add(track.track_id)
            logp = np.log(np.clip(np.stack(track.history), 1e-6, 1.0)).sum(axis=0)
            e = np.exp(logp - logp.max(axis=1, keepdims=True))
            voted.append((e / e.sum(axis=1, keepdims=True)).astype(np.float32))
            out_ids.append(track.track_id)
        for t in self._tracks:
            if t.track_id not in seen:
                t.missed += 1
        self._tracks = [t for t in self._tracks if t.missed <= self.max_missed]
        return out_ids, voted


def _checked_towers(boxes, probs) -> list[np.ndarray]:
    """`TemporalFilter.update`'s input checked (see there), the tables as float arrays."""
    if len(boxes) != len(probs):
        raise StateError(f"temporal filter: {len(boxes)} boxes for {len(probs)} probability tables")
    tables = []
    for i, (box, p) in enumerate(zip(boxes, probs, strict=True)):
        if not is_box(box):
            raise StateError(f"temporal filter: box {i} must be 4 finite numbers (x0, y0, x1, y1), x0 < x1, y0 < y1, "
                             f"got {box!r}")
        p = np.asarray(p, dtype=np.float64)
        if p.shape != (N_ROWS, N_CLASSES) or not (np.isfinite(p).all() and (p >= 0).all() and (p <= 1).all()):
            raise StateError(f"temporal filter: probabilities {i} must be ({N_ROWS}, {N_CLASSES}) in [0, 1], got "
                             f"shape {p.shape}" + ("" if p.shape != (N_ROWS, N_CLASSES) else " with values outside"))
        tables.append(p)
    return tables


def _match_robots(towers: list[tuple], robots: list[tuple]) -> list[int | None]:
    """For each tower box, the robot box whose top part holds its centre (best IoU-free match), or None."""
    out: list[int | None] = []
    taken: set[int] = set()
    for tb in towers:
        cx, cy = (tb[0] + tb[2]) / 2, (tb[1] + tb[3]) / 2
        best, best_d = None, math.inf
        for j, rb in enumerate(robots):
            if j in taken or not (rb[0] <= cx <= rb[2] and rb[1] <= cy <= rb[3]):
                continue
            d = abs((rb[0] + rb[2]) / 2 - cx)
            if d < best_d:
                best, best_d = j, d
        if best is not None:
            taken.add(best)
        out.append(best)
    return out


class Perception:
    """Camera frames (one per robot) → `Observation`s of the robots, rats, grain and chargers in view.

    Args:
        detector: a `detectors.detector.Detector` or a weights path; None: the shipped detector
            (named by its path too, it keeps the shipped mirror-image filter: `load_default_detector`).
        decoder: an `LedDecoder`, a decoder name (`cnn`, `vgg16`, `classical`) or a weights
            path; None: the shipped cnn.
        camera: intrinsics and mounting of the cameras (all robots share one model); its
            width and height must be the frames' (`CameraModel(width=..., height=...)`).
        tower_height_m: height of the 8-row LED band (prototype 1: 0.08 m, prototype 2: 0.048 m).
        tower_radius_m: radius of the LED tower (metres): a tower's range is taken to its axis,
            the robot's centre, not to its near side.
        conf: detection confidence threshold, in [0, 1].
        temporal_k: frames the per-neighbour filter votes over, an integer >= 1 (1: no filter).
        min_tower_px: towers shorter than this (pixels, >= 0) are reported without being decoded.
        min_row_confidence: rows read with less confidence count as not visible (a lone one
            in its frame excepted, see `read_symbols`), so the frame fails to decode rather
            than risk a wrong message (see `MIN_ROW_CONFIDENCE`).
    """

    def __init__(self, detector=None, decoder: LedDecoder | str | Path | None = None,
                 camera: CameraModel = CameraModel(), tower_height_m: float = 0.08, tower_radius_m: float = 0.0,
                 conf: float = 0.25,
                 temporal_k: int = 1, min_tower_px: float = 6.0,
                 min_row_confidence: float = MIN_ROW_CONFIDENCE) -> None:
        from detectors.detector import Detector
        from detectors.shipped import load_decoder, load_default_detector

        if not is_real(conf) or not 0.0 <= conf <= 1.0:
            raise ConfigError(f"perception conf {conf!r} out of [0, 1]")
        if not is_real(tower_height_m) or not tower_height_m > 0:
            raise ConfigError(f"tower_height_m {tower_height_m!r} must be a finite number > 0")
        if not is_real(tower_radius_m) or not 0.0 <= tower_radius_m < 1.0:
            raise ConfigError(f"tower_radius_m {tower_radius_m!r} out of [0, 1)")
        if not is_real(min_row_confidence) or not 0.0 <= min_row_confidence <= 1.0:
            raise ConfigError(f"perception min_row_confidence {min_row_confidence!r} out of [0, 1]")
        if not is_integer(temporal_k) or temporal_k < 1:
            raise ConfigError(f"perception temporal_k {temporal_k!r}: must be an integer >= 1 (1: no temporal filter)")
        if not is_real(min_tower_px) or min_tower_px < 0:
            raise ConfigError(f"perception min_tower_px {min_tower_px!r}: must be a finite number >= 0")
        if not isinstance(camera, CameraModel):
            raise ConfigError(f"perception camera must be a CameraModel, got {type(camera).__name__}")
        if detector is None or isinstance(detector, (str, Path)):
            detector = load_default_detector(None if detector is None else Path(detector))
        elif not isinstance(detector, Detector):
            raise ConfigError(f"perception detector must be a Detector, a weights path or None, got "
                              f"{type(detector).__name__}")
        if decoder is None:
            decoder = load_decoder("cnn")
        elif isinstance(decoder, str) and decoder in ("cnn", "classical"):
            decoder = load_decoder(decoder)
        elif decoder == "vgg16":
            raise WeightsError("vgg16 is not shipped (too large): give its weights file as the decoder "
                               "(e.g. --decoder PATH.safetensors)")
        elif isinstance(decoder, (str, Path)):
            path = Path(decoder)
            if path.suffix not in (".json", ".safetensors", ".onnx"):
                raise ConfigError(f"decoder {str(decoder)!r}: expected cnn, classical, or a weights file "
                                  "(.safetensors, .onnx, or a classical thresholds .json)")
            decoder = load_decoder("classical" if path.suffix == ".json" else _arch_of(path), weights=path)
        elif not isinstance(decoder, LedDecoder):
            raise ConfigError(f"perception decoder must be an LedDecoder, a decoder name, a weights path or None, "
                              f"got {type(decoder).__name__}")
        self.detector = detector
        self.decoder = decoder
        self.camera = camera
        self.tower_height_m = tower_height_m
        self.tower_radius_m = tower_radius_m
        self.conf = conf
        self.temporal_k = int(temporal_k)
        self.min_tower_px = min_tower_px
        self.min_row_confidence = min_row_confidence
        self._filters: dict[int, TemporalFilter] = {}

    @property
    def geometry(self):
        """How towers are cut into crops: the decoder's (`LedDecoder.geometry`)."""
        return self.decoder.geometry

    def reset(self) -> None:
        """Forget every temporal track (e.g. between episodes)."""
        self._filters.clear()

    def detect(self, frames) -> list[list[Detection]]:
        """The detector's boxes for each frame, at this pipeline's confidence threshold."""
        return self.detector.detect(frames, conf=self.conf)

    def perceive(self, frames, stream_ids: list[int] | None = None,
                 detections: list[list[Detection]] | None = None) -> list[list[Observation]]:
        """Observations for each frame.

        Args:
            frames: uint8 RGB (H, W, 3), (N, H, W, 3), or a list of frames (one per robot), each
                of the camera model's size.
            stream_ids: which camera each frame comes from (for the temporal filter);
                default 0..N-1.
            detections: `detect(frames)` already run (e.g. frame by frame while the next
                frame renders): one list of `Detection`s per frame, each box at least partly
                inside its frame; None runs it here.

        Returns:
            one list of `Observation`s per frame.

        Raises:
            ImageError: a frame is not uint8 RGB (`prepare_frames`).
            ConfigError: a frame's size is not the camera model's; malformed `stream_ids` or
                `detections`.
        """
        from datasets.crops import crop_tower
        from detectors.detector import prepare_frames

        frames = prepare_frames(frames)
        cam = self.camera
        for f, frame in enumerate(frames):
            if frame.shape[:2] != (cam.height, cam.width):
                h, w = frame.shape[:2]
                raise ConfigError(f"frame {f} is {w}x{h} but the camera model is {cam.width}x{cam.height}: "
                                  f"distances and bearings would be wrong; pass "
                                  f"Perception(camera=CameraModel(width={w}, height={h}, ...))")
        if stream_ids is None:
            stream_ids = list(range(len(frames)))
        if not isinstance(stream_ids, (list, tuple)) or not all(is_integer(s) for s in stream_ids):
            raise ConfigError(f"stream_ids must be a list of integers, one camera id per frame, got {stream_ids!r}")
        if len(stream_ids) != len(frames):
            raise ConfigError(f"stream_ids has {len(stream_ids)} entries for {len(frames)} frames")
        if len(set(stream_ids)) != len(stream_ids):  # two frames in one camera's track would vote as one
            twice = sorted({s for s in stream_ids if stream_ids.count(s) > 1})
            raise ConfigError(f"stream_ids {twice} given twice in one batch: one frame per camera a call")
        if detections is None:
            detections = self.detect(frames)
        else:
            _check_detections(detections, frames)
        per_frame_towers: list[list[_Tower]] = []
        crops, owners, geometry = [], [], self.geometry
        for f, (frame, dets) in enumerate(zip(frames, detections, strict=True)):
            tboxes = [d for d in dets if d.cls == LED_TOWER]
            rboxes = [d for d in dets if d.cls == ROBOT]
            match = _match_robots([d.box for d in tboxes], [d.box for d in rboxes])
            towers = []
            for d, m in zip(tboxes, match, strict=True):
                t = _Tower(d.box, d.confidence, np.zeros(0), None if m is None else rboxes[m].box)
                towers.append(t)
                if d.box[3] - d.box[1] >= self.min_tower_px:
                    crops.append(crop_tower(frame, d.box, geometry))
                    owners.append((f, len(towers) - 1))
            per_frame_towers.append(towers)
        if crops:
            probs = self.decoder.predict_proba(np.stack(crops))
            for (f, k), p in zip(owners, probs, strict=True):
                per_frame_towers[f][k].probs = p
        out = []
        for f, (towers, dets) in enumerate(zip(per_frame_towers, detections, strict=True)):
            if self.temporal_k > 1:
                filt = self._filters.setdefault(stream_ids[f], TemporalFilter(k=self.temporal_k))
                read = [t for t in towers if t.probs.size]
                ids, voted = filt.update([t.box for t in read], [t.probs for t in read])
                for t, i, v in zip(read, ids, voted, strict=True):
                    t.track_id, t.probs = i, v
            out.append(self._observations(towers, dets))
        return out

    def _observations(self, towers: list[_Tower], dets) -> list[Observation]:
        cam = self.camera
        obs = []
        used_robots = {t.robot_box for t in towers if t.robot_box is not None}
        for t in towers:
            distance, bearing = cam.centred(
                cam.distance_from_height(whole_tower_box(t.box, cam), self.tower_height_m) + self.tower_radius_m,
                cam.bearing((t.box[0] + t.box[2]) / 2.0))
            message = frame = error = conf_rows = None
            if t.probs.size:
                symbols = read_symbols(t.probs, self.min_row_confidence)
                frame = LedFrame(tuple(int(s) for s in symbols))
                conf_rows = tuple(float(v) for v in t.probs.max(axis=1))
                try:
                    message = decode(frame)
                except DecodeError as err:
                    error = str(err)
            else:
                error = f"tower too small to read ({t.box[3] - t.box[1]:.1f} px < {self.min_tower_px} px)"
            obs.append(Observation("robot", _wrap(bearing), distance, t.confidence, message, frame, error,
                                   t.track_id, t.box, conf_rows))
        for d in dets:
            name = CLASS_NAMES[d.cls]
            if name not in OBSERVATION_KINDS or (d.cls == ROBOT and d.box in used_robots):
                continue
            distance = cam.distance_on_floor(d.box)
            if not math.isfinite(distance) or distance <= 0:
                continue
            distance, bearing = cam.centred(distance, cam.bearing((d.box[0] + d.box[2]) / 2.0))
            error = "no LED tower seen" if d.cls == ROBOT else None
            obs.append(Observation(name, _wrap(bearing), distance, d.confidence, decode_error=error, box=d.box))
        return obs


def _check_detections(detections, frames: list[np.ndarray]) -> None:
    """Detections handed to `Perception.perceive`: one list of `Detection`s per frame, boxes touching their frame
    and reaching no further beyond it than its own size."""
    if len(detections) != len(frames):
        raise ConfigError(f"detections has {len(detections)} entries for {len(frames)} frames")
    for f, (dets, frame) in enumerate(zip(detections, frames, strict=True)):
        if not isinstance(dets, (list, tuple)):
            raise ConfigError(f"detections[{f}] must be a list of Detection (one list per frame, as detect() "
                              f"gives), got {type(dets).__name__}")
        h, w = frame.shape[:2]
        for j, d in enumerate(dets):
            if not isinstance(d, Detection):
                raise ConfigError(f"detections[{f}] must be a list of Detection (one list per frame, as detect() "
                                  f"gives); detections[{f}][{j}] is a {type(d).__name__}")
            if not overlaps_frame(d.box, w, h):
                raise ConfigError(f"detections[{f}][{j}] box {d.box} lies wholly outside the {w}x{h} frame {f}")
            x0, y0, x1, y1 = d.box
            if x0 < -w or y0 < -h or x1 > 2 * w or y1 > 2 * h:  # its crop would be that large: memory, not a tower
                raise ConfigError(f"detections[{f}][{j}] box {d.box} reaches more than the frame's own size beyond "
                                  f"the {w}x{h} frame {f} (boxes are pixel coordinates in their frame)")


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _arch_of(path: Path) -> str:
    from detectors.decoder_config import read_config

    return read_config(path).arch
