"""Robot cameras rendered, detected and read in worker processes, so both cores render.

pybullet holds the GIL while it draws (two threads with a scene each render no faster than
one), so `camera` mode on one process spends most of its time on one core. A `RenderPool`
starts `workers` processes; each builds the same `RenderScene` (from a copy of the build
generator, so every scene is the same) and the perception pipeline (detector and decoder).
Per camera frame the episode sends each worker the poses and tower frames (a few hundred
bytes) and a share of the views — (robot, turret angle, seed of the view's draws) — and gets
back each view's observations: the worker renders its views, detects them in one batch and
reads their towers, so the parent's only work between frames is the robots' own. A view's
pixels depend only on the world state and its seed, never on which process drew it, so an
episode gives the same result with any number of workers.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

from swarm.world import World2D

STATE_FIELDS = ("robot_pos", "robot_yaw", "alive", "rat_pos", "rat_active", "rat_yaw")
"""The `World2D` arrays a scene sync reads."""

START_TIMEOUT_S = 120.0
"""A worker that has not built its scene and loaded the detector by then has failed."""

FRAME_TIMEOUT_S = 120.0
"""A worker that has not answered a frame's views by then is taken for hung (a view takes ~50 ms)."""


@dataclass(frozen=True)
class View:
    """One camera view to render: robot `index`, turret offset `turret_rad`, draws from `seed`."""

    index: int
    turret_rad: float
    seed: int


@dataclass
class ViewResult:
    """A rendered view: its frame and boxes (and, if read where it was drawn, its observations), or the error
    that cost it.

    A worker reads its views' towers itself and sends back `observations` without the frame
    (`frame` None), so the parent has nothing left to do with the pixels.
    """

    index: int
    frame: np.ndarray | None
    detections: list | None
    error: Exception | None
    render_s: float
    detect_s: float
    observations: list | None = None
    read_s: float = 0.0


def show(scene, towers: list) -> None:
    """Put `towers` (each robot's `LedFrame` or None) on `scene` and sync it to its world."""
    for i, frame in enumerate(towers):
        scene.set_tower(i, frame)
    scene.sync()


def render_views(scene, detect, views: list[View], executor=None, read=None) -> list[ViewResult]:
    """Render, detect (and read) `views` on a synced `scene`; a failing view costs only itself.

    Args:
        scene: a `swarm.scene.RenderScene`.
        detect: frames → boxes per frame (a detector's `detect`).
        views: what to draw.
        executor: if given, each frame is detected on it while the next one renders (ONNX
            Runtime lets go of the GIL; pybullet does not); `detect_s` is then only the wait
            for the boxes after the last render, the part not hidden behind rendering.
            Without one, the frames are detected together once all are drawn (one batch:
            the same boxes as frame by frame, a little faster), and frame by frame only if
            the batch fails, so that the failure is pinned on its view.
        read: if given, (frames, detections) → observations per frame (`Perception.perceive`),
            run on the views that got their boxes; its time is `read_s`, shared out by frame.
    """
    out, jobs = [], []
    for v in views:
        t0 = time.perf_counter()
        try:
            frame = scene.robot_view(v.index, v.turret_rad, np.random.default_rng(v.seed))
        except Exception as err:  # noqa: BLE001 - a robot's camera fault must not stop the swarm
            out.append(ViewResult(v.index, None, None, err, time.perf_counter() - t0, 0.0))
            jobs.append(None)
            continue
        out.append(ViewResult(v.index, frame, None, None, time.perf_counter() - t0, 0.0))
        jobs.append(None if executor is None else executor.submit(detect, [frame]))
    drawn = [r for r in out if r.frame is not None]
    if executor is None:
        _detect_together(detect, drawn)
    else:
        for r, job in zip(out, jobs, strict=True):
            if r.frame is not None:
                _boxes_of_one(r, lambda job=job: job.result()[0])
    if read is not None:
        _read(read, [r for r in drawn if r.error is None])
    return out


def _detect_together(detect, drawn: list[ViewResult]) -> None:
    """Boxes for the `drawn` views in one call; frame by frame if that fails (see `render_views`)."""
    if not drawn:
        return
    t0 = time.perf_counter()
    try:
        boxes = detect([r.frame for r in drawn])
        if len(boxes) != len(drawn):
            raise RuntimeError(f"the detector gave {len(boxes)} results for {len(drawn)} frames")
    except Exception:  # noqa: BLE001 - find which frame it was, below
        boxes = None
    if boxes is not None:
        share = (time.perf_counter() - t0) / len(drawn)
        for r, b in zip(drawn, boxes, strict=True):
            r.detections, r.detect_s = b, share
        return
    for r in drawn:
        _boxes_of_one(r, lambda r=r: detect([r.frame])[0])


def _boxes_of_one(r: ViewResult, boxes) -> None:
    """Set a view's detections from `boxes()` and the time it took, or the error it raised."""
    t0 = time.perf_counter()
    try:
        r.detections = boxes()
    except Exception as err:  # noqa: BLE001 - a frame the detector fails on costs that robot its percept
        r.error = err
    r.detect_s = time.perf_counter() - t0


def _read(read, detected: list[ViewResult]) -> None:
    """Observations of the `detected` views in one batch (a failing batch costs each of them its percept)."""
    if not detected:
        return
    t0 = time.perf_counter()
    try:
        observations = read([r.frame for r in detected], [r.detections for r in detected])
    except Exception as err:  # noqa: BLE001 - a failing decoder batch must not stop the swarm
        for r in detected:
            r.error = err
        observations = [None] * len(detected)
    share = (time.perf_counter() - t0) / len(detected)
    for r, obs in zip(detected, observations, strict=True):
        r.observations, r.read_s = obs, share


def _portable(err: Exception) -> RuntimeError:
    """A worker's error as the parent gets it: a RuntimeError naming the original type and text."""
    return RuntimeError(f"{type(err).__name__}: {err}")


def serve(fd: int) -> None:
    """A worker process on socket `fd`: build the scene and the perception, then answer render requests until told
    to stop."""
    from detectors.perception import Perception
    from detectors.shipped import load_default_detector
    from ledcomm.cores import worker_process_init
    from swarm.scene import RenderScene

    worker_process_init()  # Ctrl-C is the parent's to handle: it closes the pool
    conn = Connection(fd)
    world, resolution, build_state, detector, mirror_filter, imgsz, reader, threads = conn.recv()
    try:
        scene = RenderScene(world, tuple(resolution), generator_from_state(build_state))
        yolo = load_default_detector(None if detector is None else Path(detector), threads=threads,
                                     mirror_filter=mirror_filter, imgsz=imgsz)
        perception = Perception(detector=yolo, **reader)
    except Exception as err:  # noqa: BLE001 - reported to the parent, which raises it
        conn.send(("error", _portable(err)))
        return
    conn.send(("ready", None))

    def read(frames, detections):
        return perception.perceive(frames, detections=detections)

    while True:
        try:
            msg = conn.recv()
        except EOFError:  # the parent is gone
            break
        if msg is None:
            break
        state, towers, views = msg
        for name, value in zip(STATE_FIELDS, state, strict=True):
            setattr(world, name, value)
        show(scene, towers)
        results = render_views(scene, perception.detect, views, read=read)
        for r in results:
            r.frame = None  # read here: the parent needs the observations only
            if r.error is not None:
                r.error = _portable(r.error)  # the parent need not import what raised it
        conn.send(results)
    scene.close()


def generator_from_state(state: dict) -> np.random.Generator:
    """A new generator in `state` (a `bit_generator.state` dict): a copy that does not advance the original."""
    bit = getattr(np.random, state["bit_generator"])()
    bit.state = state
    return np.random.Generator(bit)


class RenderPool:
    """Worker processes that render robot cameras and run the perception pipeline on them.

    Args:
        world: the 2-D world (copied into each worker; its state is sent every frame).
        resolution: (width, height) of robot cameras.
        build_state: the scene-build generator's `bit_generator.state` (each worker builds from a copy).
        detector: YOLO weights path, or None for the shipped detector.
        reader: the keyword arguments of each worker's `detectors.perception.Perception`
            besides its detector (decoder, camera model, tower size, thresholds). It must
            not vote over frames (`temporal_k` 1): a robot's views go to any worker.
        workers: number of processes (>= 1).
        threads: ONNX Runtime threads per worker.
        mirror_filter: the filter behind the detector, as `detectors.shipped.load_default_detector` takes it.
        detector_imgsz: the detector's input size (None: the size its weights were trained at).

    Raises:
        RuntimeError: a worker failed to start (its error is chained).
    """

    def __init__(self, world: World2D, resolution: tuple[int, int], build_state: dict,
                 detector: str | None, reader: dict, workers: int, threads: int = 1,
                 mirror_filter: str | None = "shipped", detector_imgsz: int | None = None) -> None:
        if workers < 1:
            raise ValueError(f"workers={workers}: at least one")
        if reader.get("temporal_k", 1) != 1:
            raise ValueError("render workers read each view on its own: temporal_k must be 1")
        self.world = world
        self._pending = 0
        self.conns: list[Connection] = []
        self.procs: list[subprocess.Popen] = []
        # a fresh interpreter per worker (not multiprocessing's spawn, which re-runs the caller's main script)
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p or os.getcwd() for p in sys.path)}
        try:
            for _ in range(workers):
                ours, theirs = socket.socketpair()
                code = f"from swarm.render_pool import serve; serve({theirs.fileno()})"
                proc = subprocess.Popen([sys.executable, "-c", code],
                                        pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL,
                                        stdout=subprocess.DEVNULL, env=env)
                theirs.close()
                conn = Connection(ours.detach())
                self.conns.append(conn)
                self.procs.append(proc)
                conn.send((world, resolution, build_state, detector, mirror_filter, detector_imgsz, reader, threads))
            for conn in self.conns:
                if not conn.poll(START_TIMEOUT_S):
                    raise RuntimeError(f"a render worker did not start within {START_TIMEOUT_S:.0f} s")
                kind, err = conn.recv()
                if kind == "error":
                    raise RuntimeError(f"a render worker failed to start: {err}") from err
        except BaseException:
            self.close()
            raise

    @property
    def workers(self) -> int:
        """Number of worker processes."""
        return len(self.conns)

    def submit(self, towers: list, views: list[View]) -> None:
        """Start rendering and reading `views` of the world's current state (`collect` gets them).

        Args:
            towers: each robot's tower frame (`LedFrame`, or None for dark).
            views: the views to draw, shared out over the workers.

        Raises:
            RuntimeError: a worker died (the pool is unusable afterwards).
        """
        state = tuple(getattr(self.world, name) for name in STATE_FIELDS)
        self._pending = len(views)
        try:
            for k, conn in enumerate(self.conns):
                conn.send((state, towers, views[k::self.workers]))
        except OSError as err:  # BrokenPipeError and the like
            self._died(err)

    def collect(self) -> list[ViewResult]:
        """The results of the last `submit`, in the order of its views.

        Raises:
            RuntimeError: a worker died (the pool is unusable afterwards).
        """
        answers = []
        try:
            for k, conn in enumerate(self.conns):
                if not conn.poll(FRAME_TIMEOUT_S):
                    raise TimeoutError(f"worker {k} sent nothing for {FRAME_TIMEOUT_S:.0f} s")
                answers.append(conn.recv())
        except (EOFError, OSError) as err:  # TimeoutError is an OSError
            self._died(err)
        out: list = [None] * self._pending
        for k, answer in enumerate(answers):
            out[k::self.workers] = answer
        return out

    def _died(self, err: Exception):
        self.close(wait_s=0.0)
        raise RuntimeError(f"a render worker died: {err!r}") from err

    def close(self, wait_s: float = 10.0) -> None:
        """Stop the workers (those not gone within `wait_s` seconds are killed)."""
        for conn in self.conns:
            try:
                conn.send(None)
            except (OSError, BrokenPipeError):
                pass
        for proc in self.procs:
            try:
                proc.wait(timeout=wait_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for conn in self.conns:
            conn.close()
        self.conns, self.procs = [], []
