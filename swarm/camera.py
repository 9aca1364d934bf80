"""`camera` perception: render every robot's camera, run the detectors, decode.

Per camera frame: the pybullet scene is synced to the 2-D world, each live robot's camera
is rendered (its turret stepping through `swarm.views.TURRET_DEG` while it patrols, straight ahead
while it pursues), the detector finds its boxes and `detectors.perception.Perception` reads
its towers. With `workers` > 0 the views are shared out over worker processes
(`swarm.render_pool`: pybullet holds the GIL while it draws, so one process renders on one
core), each of which does all three for its views and sends back their observations. With
none, they render here and each frame goes to the detector on a worker thread as soon as it
is rendered, so YOLO on one robot's frame runs while the next one renders (ONNX Runtime lets
go of the GIL), and the towers of all frames are then decoded in one batch. Each view draws
its noise from its own seed, so the result is the same either way. Each robot's
observations are then turned from the camera frame into the robot frame; those of the other
turret directions are kept for `swarm.views.MEMORY_S` so a robot's percept covers its ~240°
view.

Grain colour is graded geometrically (see `swarm.sensing`): the detectors find grain
stacks but do not grade their colour. Message reads are scored against the truth by
matching each decoded tower to the true robot at the nearest bearing; a lit tower the view
holds by the geometric test of the other modes (within `range_m`, in the camera's
`HFOV_DEG`, under half hidden) that no detection matched counts as missed, so the read
rates of `camera` and `channel` mode are per tower in view in both. Rats are counted the
same way (`spot_rats`): what `swarm.sightings` measures channel mode's rat sightings from.
"""

from __future__ import annotations

import math
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from detectors.types import Observation
from firmware.behaviours import wrap
from firmware.percept import Percept
from swarm.render_pool import RenderPool, View, generator_from_state, render_views, show
from swarm.scene import HFOV_DEG, RenderScene, camera_model, robot_geometry
from swarm.sensing import MISSED, ReadStats, sweep_grain_readings, visible_table
from swarm.views import ViewSchedule
from swarm.world import World2D

DETECT_THREADS: int | None = 1
"""ONNX Runtime threads of the detector here: one, since rendering keeps the other core busy."""

MATCH_RAD = math.radians(8.0)
"""A decoded tower within this bearing of a true robot is scored against that robot's message."""


def spot_rats(observer: int, in_view: list[tuple], detections, stats: ReadStats) -> None:
    """Record which rats of one view its rat detections found (`ReadStats.rats`, `rats_unmatched`).

    Nearest rats first, each takes the unused rat detection nearest its bearing within
    `MATCH_RAD`; detections left over count as unmatched.

    Args:
        observer: the robot whose view it is.
        in_view: the view's `visible_table` entries (camera-frame bearings).
        detections: the view's observations (camera-frame bearings).
    """
    free = [o for o in detections if o.kind == "rat"]
    for _kind, rat, bearing, dist, _occ in sorted((e for e in in_view if e[0] == "rat"), key=lambda e: e[3]):
        diff = [abs(wrap(o.bearing_rad - bearing)) for o in free]
        k = int(np.argmin(diff)) if diff else -1
        estimated = None
        if k >= 0 and diff[k] <= MATCH_RAD:
            estimated = free.pop(k).distance_m
        stats.rats.append((observer, rat, dist, bearing, estimated))
    stats.rats_unmatched += len(free)


class _Timed:
    """Wraps a detector or decoder and adds its call time to a timing dict."""

    def __init__(self, inner, method: str, timing: dict, key: str) -> None:
        self._inner, self._method, self._timing, self._key = inner, method, timing, key

    def __getattr__(self, name):
        attr = getattr(self._inner, name)
        if name != self._method:
            return attr

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return attr(*args, **kwargs)
            finally:
                self._timing[self._key] = self._timing.get(self._key, 0.0) + time.perf_counter() - t0

        return timed


class CameraPerception:
    """Rendered cameras + detectors for every robot of an episode.

    Args:
        world: the 2-D world.
        resolution: (width, height) of each robot camera.
        inspect_m: grain colour is read for certain within this surface distance.
        rng: seeds the scene build.
        behaviours: callable returning each robot's current behaviour name (turret control).
        perception: a `detectors.perception.Perception` (None: build one from `detector` / `decoder`).
        detector: YOLO weights path, or None for the shipped detector.
        mirror_filter: the filter behind it, as `detectors.shipped.load_default_detector` takes it.
        detector_imgsz: the detector's input size (None: the size its weights were trained at).
        decoder: decoder name or weights path, or None for the shipped cnn.
        workers: render processes (0: render in this process). A given `perception`'s
            detector runs only here, so it needs 0.
    """

    def __init__(self, world: World2D, resolution: tuple[int, int], inspect_m: float, rng: np.random.Generator,
                 behaviours=None, perception=None, detector: str | None = None, decoder: str | None = None,
                 workers: int = 0, mirror_filter: str | None = "shipped", detector_imgsz: int | None = None) -> None:
        from detectors.perception import Perception
        from detectors.shipped import load_default_detector

        if perception is not None and workers:
            raise ValueError("a given perception's detector runs in this process: workers must be 0")
        self.world = world
        self.inspect_m = inspect_m
        self.resolution = resolution
        self._build_state = rng.bit_generator.state  # every scene (here and in workers) is built from this
        # in this process at once without workers; with them only if asked for (video, fallback)
        self._scene = None if workers else self._new_scene()
        self.behaviours = behaviours or (lambda: ["patrol"] * world.config.robots)
        self.timing: dict[str, float] = {}
        if perception is None:
            yolo = load_default_detector(None if detector is None else Path(detector), threads=DETECT_THREADS,
                                         mirror_filter=mirror_filter, imgsz=detector_imgsz)
            perception = Perception(detector=yolo, decoder=decoder, camera=camera_model(resolution),
                                    tower_height_m=robot_geometry().tower_height_m,
                                    tower_radius_m=robot_geometry().tower_radius_m, temporal_k=1)
        perception.decoder = _Timed(perception.decoder, "predict_proba", self.timing, "decode")
        self.perception = perception
        self.threads = ThreadPoolExecutor(max_workers=1, thread_name_prefix="detect")
        reader = dict(decoder=decoder, camera=perception.camera, tower_height_m=perception.tower_height_m,
                      tower_radius_m=perception.tower_radius_m, conf=perception.conf,
                      min_tower_px=perception.min_tower_px, min_row_confidence=perception.min_row_confidence)
        self.pool = (RenderPool(world, resolution, self._build_state, detector, reader, workers,
                                threads=DETECT_THREADS or 1, mirror_filter=mirror_filter,
                                detector_imgsz=detector_imgsz) if workers else None)
        self.pool_error: Exception | None = None
        self.schedule = ViewSchedule(world.config.robots)

    @property
    def detector_imgsz(self) -> int | None:
        """The input size its detector runs at (the episode's metrics name it)."""
        return getattr(self.perception.detector, "imgsz", None)

    @property
    def scene(self) -> RenderScene:
        """The scene in this process (with workers, built when first asked for: video, fallback)."""
        if self._scene is None:
            self._scene = self._new_scene()
        return self._scene

    def _new_scene(self) -> RenderScene:
        return RenderScene(self.world, self.resolution, generator_from_state(self._build_state))

    def perceive(self, shown, neutralised: set[int], rng: np.random.Generator) -> tuple[list, ReadStats]:
        """Percepts of all robots (a robot whose render or detection fails gets the exception instead)."""
        from ledcomm.codec import encode

        w = self.world
        towers = [None if msg is None else encode(msg) for msg in shown]
        behaviours = self.behaviours()
        seeds = rng.integers(0, 2**63, size=w.config.robots)
        turrets = self.schedule.turrets(behaviours)
        views = [View(i, turrets[i], int(seeds[i])) for i in range(w.config.robots) if w.alive[i]]
        results = None
        if self.pool is not None:
            t0 = time.perf_counter()
            try:
                self.pool.submit(towers, views)
                grain = self.grain()  # while the workers render
                t1 = time.perf_counter()
                results = self.pool.collect()
            except RuntimeError as err:  # a dead worker: go on rendering here
                warnings.warn(f"camera mode: {err}; rendering in the main process from now on", stacklevel=2)
                self.pool_error, self.pool = err, None
            else:
                self._share_wait(results, time.perf_counter() - t1, t1 - t0)
        if results is None:
            results = self._render_here(towers, views)
            grain = self.grain()
        failed = {r.index: r.error for r in results if r.error is not None}
        kept = [r for r in results if r.error is None]
        owners = [r.index for r in kept]
        turret_of = {v.index: v.turret_rad for v in views}
        if all(r.observations is not None for r in kept):  # read where they were drawn (the workers)
            detected = [r.observations for r in kept]
        else:
            try:
                detected = self.perception.perceive([r.frame for r in kept], stream_ids=owners,
                                                    detections=[r.detections for r in kept])
            except Exception as err:  # noqa: BLE001 - a failing decoder batch must not stop the swarm
                failed.update({i: err for i in owners})
                detected, owners = [], []
        stats = ReadStats([])
        now = w.time_s
        percepts: list = []
        by_robot = dict(zip(owners, detected, strict=True))
        in_view = visible_table(w, HFOV_DEG, w.config.range_m, heading=w.robot_yaw + np.array(turrets))
        for i in range(w.config.robots):
            if i in failed:
                percepts.append(failed[i])
                continue
            if i in by_robot:
                turret = turret_of[i]
                turned = [replace(o, bearing_rad=wrap(o.bearing_rad + turret)) for o in by_robot[i]]
                towers = [j for kind, j, *_ in in_view[i] if kind == "robot" and shown[j] is not None]
                self._score(i, turned, shown, towers, stats)
                spot_rats(i, in_view[i], by_robot[i], stats)
                merged = self.schedule.remember(i, turret, now, turned)
            else:
                merged = ()
            percepts.append(Percept(merged, grain[i], i in neutralised))
        return percepts, stats

    def _share_wait(self, results: list, wait: float, before: float) -> None:
        """Split the wait for the workers in their own proportions of render, detect and read time
        (so the shares of an episode add up to its wall time); `before`: the time to hand the views out."""
        parts = {"render": sum(r.render_s for r in results), "detect": sum(r.detect_s for r in results),
                 "decode": sum(r.read_s for r in results)}
        total = sum(parts.values())
        for key, part in parts.items():
            share = part / total if total > 0 else float(key == "render")
            self.timing[key] = self.timing.get(key, 0.0) + wait * share + (before if key == "render" else 0.0)

    def _render_here(self, towers: list, views) -> list:
        """Render `views` in this process, each frame detected on the worker thread while the next renders."""
        show(self.scene, towers)
        results = render_views(self.scene, self.perception.detect, views, executor=self.threads)
        self.timing["render"] = self.timing.get("render", 0.0) + sum(r.render_s for r in results)
        # only the detection time not hidden behind rendering: the shares of an episode add up to its wall time
        self.timing["detect"] = self.timing.get("detect", 0.0) + sum(r.detect_s for r in results)
        return results

    def grain(self) -> list[tuple]:
        """Grain colour readings of every robot (geometric, see the module docstring)."""
        return sweep_grain_readings(self.world, self.inspect_m)

    def _score(self, i: int, obs: list[Observation], shown, in_view: list[int], stats: ReadStats) -> None:
        """Match decoded towers to the true robots by bearing and record what was read.

        `in_view`: the lit towers robot `i`'s view holds (geometric test); those no detection
        matched are recorded as missed.
        """
        w = self.world
        others = [j for j in range(w.config.robots) if j != i and shown[j] is not None]
        if not others:
            return
        rel = w.robot_pos[others] - w.robot_pos[i]
        true_b = (np.arctan2(rel[:, 1], rel[:, 0]) - w.robot_yaw[i] + np.pi) % (2 * np.pi) - np.pi
        matched = set()
        for o in obs:
            if o.kind != "robot" or (o.message is None and o.frame is None):
                continue
            diff = np.abs((true_b - o.bearing_rad + np.pi) % (2 * np.pi) - np.pi)
            k = int(np.argmin(diff))
            if diff[k] > MATCH_RAD:
                continue
            matched.add(others[k])
            stats.reads.append((i, shown[others[k]], o.message, o.decode_error))
        for j in in_view:
            if j not in matched:
                stats.reads.append((i, shown[j], None, MISSED))

    def close(self) -> None:
        """Release the pybullet scene, the render workers and the detection thread."""
        self.threads.shutdown(wait=True)
        if self.pool is not None:
            self.pool.close()
        if self._scene is not None:
            self._scene.close()
