"""Tests for swarm/camera.py and swarm/scene.py: the scenarios also run with rendered cameras in the loop.

Camera mode uses the shipped detector weights when `detectors/weights/` has them; until
then this module trains a tiny YOLO (one epoch on 40 real renders, as the detectors tests
do) so the whole loop (render → YOLO → tower crops → decoder → decode → runtime) runs for
real. Small resolution and a short horizon keep it fast.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from ledcomm.errors import ConfigError, OutputError
from swarm.config import EpisodeConfig, Placement, WorldConfig
from swarm.episode import Episode, run_episode
from swarm.robot_sim import shipped_weights_present
from swarm.scenarios import SCENARIOS, scenario
from swarm.scene import RenderScene, VideoRecorder
from swarm.world import World2D


@pytest.fixture(scope="module")
def detector(tmp_path_factory):
    """Path of YOLO weights for camera mode (None: the shipped ones)."""
    if shipped_weights_present():
        return None
    from datasets.generate import DatasetSpec, generate
    from detectors.detector import train_detector
    from sim_render.config import load_config

    root = tmp_path_factory.mktemp("swarm_camera")
    spec = DatasetSpec(config=load_config("nominal"), n_images=40, seed=5, train_fraction=0.75, preset="nominal")
    generate(spec, root / "data", workers=1)
    return str(train_detector(root / "data", root / "yolo.pt", imgsz=64, epochs=1, batch=8, workers=0, device="cpu"))


def camera(config: EpisodeConfig, detector, seconds: float = 2.0) -> EpisodeConfig:
    decoder = None if detector is None else "classical"
    return replace(config, mode="camera", resolution=(160, 120), duration_s=seconds, detector=detector,
                   decoder=decoder)


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_completes_in_camera_mode(name, detector):
    result = run_episode(camera(scenario(name).config, detector))
    m = result.metrics
    assert m["mode"] == "camera" and m["faults"] == 0
    assert m["goal_reached"] or m["sim_time_s"] == pytest.approx(2.0)
    assert m["time_share"]["render"] > 0 and m["time_share"]["detect"] > 0
    robots = {e["robot"] for e in result.events if e["event"] == "signal"}
    assert robots == set(range(m["robots"]))  # every tower lit


def test_the_shipped_perception_reads_towers_and_chases_a_rat_through_the_camera():
    """Two robots 0.7 m apart facing each other, a rat 0.5 m off robot 0's side: at 320×240 the rendered
    frames carry what they need (the shipped weights are in the repository)."""
    assert shipped_weights_present()
    place = Placement(robots=((1.4, 2.0, 0.0), (2.1, 2.0, math.pi)), rats=((1.55, 1.75),), battery=(0.9, 0.9),
                      rat_headings=(0.0,))
    cfg = EpisodeConfig(world=WorldConfig(robots=2, rats=1, width_m=4.0, height_m=4.0, placement=place),
                        mode="camera", seed=0, duration_s=2.0, render_workers=0)
    r = run_episode(cfg)
    m = r.metrics
    assert m["messages_read"] >= 2 and m["messages_misread"] == 0  # towers decoded, and decoded right
    spotted = [e for e in r.events if e["event"] == "rat_spotted"]
    assert spotted and spotted[0]["robot"] == 0 and spotted[0]["mine"]
    assert {"robot": 0, "from": "patrol", "to": "chase"}.items() <= next(
        e for e in r.events if e["event"] == "behaviour" and e["robot"] == 0).items()


def test_channel_modes_blind_zone_is_the_rendered_cameras():
    """`WorldConfig.rat_near_m` follows from the camera `camera` mode renders and the rat's height."""
    from swarm.scene import rat_blind_m

    assert WorldConfig().rat_near_m == pytest.approx(rat_blind_m(), abs=0.005)


def test_channel_modes_camera_and_tower_heights_are_the_rendered_robots():
    """Channel mode's elevation condition uses the heights `camera` mode renders."""
    from sim_render.world import CAMERA_MOUNT_M
    from swarm.scene import CAMERA_MOUNT_M as SCENE_MOUNT_M
    from swarm.scene import camera_model, robot_geometry

    assert SCENE_MOUNT_M == CAMERA_MOUNT_M
    g, w = robot_geometry(), WorldConfig()
    assert w.camera_height_m == pytest.approx(camera_model((320, 240)).mount_height_m)
    assert w.tower_height_m == pytest.approx(g.body_height_m + g.tower_height_m / 2)


class TestScene:
    def test_robot_view_is_an_image_and_seeded(self):
        world = World2D(WorldConfig(robots=2, rats=1), np.random.default_rng(0))
        a = RenderScene(world, (96, 72), np.random.default_rng(1))
        b = RenderScene(world, (96, 72), np.random.default_rng(1))
        try:
            a.sync()
            b.sync()
            img_a = a.robot_view(0, 0.0, np.random.default_rng(2))
            img_b = b.robot_view(0, 0.0, np.random.default_rng(2))
            assert img_a.shape == (72, 96, 3) and img_a.dtype == np.uint8
            assert np.array_equal(img_a, img_b)
        finally:
            a.close()
            b.close()

    def test_overhead_projects_robots_inside_the_image(self):
        world = World2D(WorldConfig(robots=3, rats=0), np.random.default_rng(0))
        scene = RenderScene(world, (96, 72), np.random.default_rng(1))
        try:
            scene.sync()
            render = scene.overhead(128, 128, np.random.default_rng(0))
            uv = scene.to_pixels(render.camera, world.robot_pos)
            assert render.rgb.shape == (128, 128, 3)
            assert ((uv > 0) & (uv < 128)).all()
        finally:
            scene.close()


class TestVideo:
    def test_records_overlaid_frames(self, tmp_path):
        recorder = VideoRecorder(size=(96, 96), every=2)
        ep = Episode(EpisodeConfig(world=WorldConfig(robots=2, rats=1), duration_s=2.0), recorder=recorder)
        try:
            ep.run()
            assert len(recorder.images) == 4 and recorder.images[0].shape == (96, 96 + 230, 3)
            assert recorder.save(tmp_path / "v.mp4").stat().st_size > 500
            assert recorder.save(tmp_path / "v.gif").read_bytes()[:3] == b"GIF"
        finally:
            ep.close()
            recorder.close()


    def test_a_video_that_cannot_be_written_whole_is_an_error(self, tmp_path, file_size_limit):
        recorder = VideoRecorder(size=(64, 64))
        with pytest.raises(OutputError, match="no frames recorded"):
            recorder.save(tmp_path / "empty.mp4")
        recorder.images = list(np.random.default_rng(0).integers(0, 256, (20, 64, 64, 3), dtype=np.uint8))
        with file_size_limit(3000), pytest.raises(OutputError, match=r"v.mp4: (cannot write|the video holds)"):
            recorder.save(tmp_path / "v.mp4")
        assert not (tmp_path / "v.mp4").exists()
        assert recorder.save(tmp_path / "v.mp4").stat().st_size > 3000


def test_robot_command_runs_the_firmware_camera_loop(detector, capsys):
    import argparse
    import json

    from firmware import cli as robot_cli

    parser = argparse.ArgumentParser()
    robot_cli.add_arguments(parser)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    argv = ["--perception", "camera", "--duration", "1", "--json"]
    if detector is not None:
        argv += ["--detector", detector, "--decoder", "classical"]
    assert robot_cli.run(parser.parse_args(argv)) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["perception"] == "camera" and sum(out["ticks_per_behaviour"].values()) == 4
    assert out["detector_imgsz"] == (320 if detector is None else 64)  # the size the weights were trained at
    assert robot_cli.run(parser.parse_args([*argv, "--detector-imgsz", "256"])) == 0
    assert json.loads(capsys.readouterr().out)["detector_imgsz"] == 256
    with pytest.raises(ConfigError, match=r"episode.detector_imgsz=300 must be a multiple of 32"):
        robot_cli.run(parser.parse_args([*argv, "--detector-imgsz", "300"]))


class _FailsEveryThirdFrame:
    """A real detector that throws on every third frame it is given."""

    def __init__(self, inner) -> None:
        self.inner, self.calls = inner, 0

    def detect(self, frames, conf=0.25):
        self.calls += 1
        if self.calls % 3 == 0:
            raise RuntimeError("lens fogged")
        return self.inner.detect(frames, conf)


class TestPipelinedDetection:
    def config(self, detector) -> EpisodeConfig:
        return camera(EpisodeConfig(world=WorldConfig(robots=3, rats=1), seed=4), detector, seconds=1.5)

    def test_same_seed_same_episode(self, detector):
        a, b = run_episode(self.config(detector)), run_episode(self.config(detector))
        assert a.events == b.events
        assert {k: v for k, v in a.metrics.items() if k not in ("wall_time_s", "real_time_factor", "time_share")} == {
            k: v for k, v in b.metrics.items() if k not in ("wall_time_s", "real_time_factor", "time_share")}

    def test_detections_handed_in_give_the_same_observations(self, detector):
        """What the pipeline does (detect frame by frame on a thread, then perceive) equals one batch call."""
        from concurrent.futures import ThreadPoolExecutor

        ep = Episode(self.config(detector))
        try:
            ep.frame()
            cam = ep.perception
            frames = [cam.scene.robot_view(i, 0.0, np.random.default_rng(i)) for i in range(3)]
            with ThreadPoolExecutor(1) as pool:
                detections = [job.result()[0] for job in [pool.submit(cam.perception.detect, [f]) for f in frames]]
            assert cam.perception.perceive(frames, detections=detections) == cam.perception.perceive(frames)
            with pytest.raises(ConfigError, match="detections has 1 entries for 3 frames"):
                cam.perception.perceive(frames, detections=detections[:1])
        finally:
            ep.close()

    def test_a_frame_the_detector_fails_on_costs_one_robot_its_percept(self, detector):
        ep = Episode(replace(self.config(detector), render_workers=0))  # the detector swapped in runs here
        try:
            ep.perception.perception.detector = _FailsEveryThirdFrame(ep.perception.perception.detector)
            r = ep.run()
        finally:
            ep.close()
        errors = [e for e in r.events if e["event"] == "perception_error"]
        assert errors and all("lens fogged" in e["error"] and e["robot"] in (0, 1, 2) for e in errors)
        assert r.metrics["faults"] == len(errors) and r.metrics["sim_time_s"] == pytest.approx(1.5)
        assert r.metrics["messages_read"] + r.metrics["messages_undecoded"] + r.metrics["messages_misread"] > 0


class _Blind:
    """A detector that finds nothing."""

    def detect(self, frames, conf=0.25):
        return [[] for _ in frames]


def test_towers_in_view_that_no_detection_found_count_as_missed(detector):
    """Camera mode's read counts are per tower in view, as channel mode's are: a blind camera misses them all."""
    from swarm.sensing import MISSED

    cfg = replace(camera(EpisodeConfig(world=WorldConfig(robots=4, rats=1), seed=4), detector, seconds=2.0),
                  render_workers=0)
    first = {}
    for name in ("seeing", "blind"):
        ep = Episode(cfg)
        try:
            ep.frame()  # towers light up
            if name == "blind":
                ep.perception.perception.detector = _Blind()
            _, stats = ep.perception.perceive(ep.shown, set(), np.random.default_rng(0))
            first[name] = stats.reads
            if name == "blind":
                metrics = ep.run().metrics
        finally:
            ep.close()
    seen = {(i, str(shown)) for i, shown, _, _ in first["seeing"]}
    assert first["blind"] and all(read is None and error == MISSED for _, _, read, error in first["blind"])
    assert {(i, str(shown)) for i, shown, _, _ in first["blind"]} <= seen  # the same towers were in view
    assert sum(error == MISSED for *_, error in first["seeing"]) < len(first["blind"])  # the detector found some
    assert metrics["messages_read"] == metrics["messages_misread"] == metrics["messages_undecoded"] == 0
    assert metrics["towers_missed"] > len(first["blind"])


class TestRenderPool:
    """Views rendered and detected in worker processes (swarm/render_pool.py)."""

    def config(self, detector, workers: int) -> EpisodeConfig:
        return replace(camera(EpisodeConfig(world=WorldConfig(robots=3, rats=1), seed=6), detector, seconds=1.5),
                       render_workers=workers)

    def test_workers_give_the_same_episode_as_one_process(self, detector):
        here, pooled = (run_episode(self.config(detector, w)) for w in (0, 2))
        assert pooled.events == here.events
        skip = ("wall_time_s", "real_time_factor", "time_share")
        assert {k: v for k, v in pooled.metrics.items() if k not in skip} == {
            k: v for k, v in here.metrics.items() if k not in skip}
        assert here.metrics["messages_read"] + here.metrics["messages_undecoded"] > 0  # towers were seen

    def test_a_dead_worker_hands_rendering_back_to_the_main_process(self, detector):
        ep = Episode(self.config(detector, 2))
        try:
            cam = ep.perception
            assert cam.pool is not None and cam.pool.workers == 2
            cam.pool.procs[1].kill()
            cam.pool.procs[1].wait()
            with pytest.warns(UserWarning, match="a render worker died"):
                r = ep.run()
            assert cam.pool is None and "render worker died" in str(cam.pool_error)
        finally:
            ep.close()
        assert r.metrics["faults"] == 0 and r.metrics["sim_time_s"] == pytest.approx(1.5)

    def test_a_hung_worker_is_given_up_after_the_frame_timeout(self, detector, monkeypatch):
        import signal

        import swarm.render_pool as render_pool

        monkeypatch.setattr(render_pool, "FRAME_TIMEOUT_S", 2.0)
        ep = Episode(replace(self.config(detector, 2), duration_s=0.5))
        try:
            cam = ep.perception
            hung = cam.pool.procs[0]
            hung.send_signal(signal.SIGSTOP)
            with pytest.warns(UserWarning, match="sent nothing for 2 s"):
                r = ep.run()
            assert hung.poll() is not None  # killed, not left behind
        finally:
            ep.close()
        assert cam.pool is None and r.metrics["faults"] == 0 and r.metrics["sim_time_s"] == pytest.approx(0.5)

    @pytest.mark.parametrize("overlapped", [False, True])
    def test_a_failing_view_costs_only_itself(self, overlapped):
        from concurrent.futures import ThreadPoolExecutor

        from swarm.render_pool import View, render_views

        world = World2D(WorldConfig(robots=3, rats=0), np.random.default_rng(0))
        scene = RenderScene(world, (64, 48), np.random.default_rng(1))

        calls = []
        scene.sync()
        glitch = scene.robot_view(1, 0.5, np.random.default_rng(2))

        def detect(frames):  # fails on the second view's frame, and so on any batch that holds it
            calls.append(len(frames))
            if any(np.array_equal(f, glitch) for f in frames):
                raise ValueError("sensor glitch")
            return [[] for _ in frames]

        try:
            with ThreadPoolExecutor(1) as executor:
                out = render_views(scene, detect, [View(0, 0.0, 1), View(1, 0.5, 2), View(2, 0.0, 3)],
                                   executor=executor if overlapped else None)
        finally:
            scene.close()
        assert [r.index for r in out] == [0, 1, 2]
        assert isinstance(out[1].error, ValueError) and out[0].error is None and out[2].error is None
        assert out[0].frame.shape == (48, 64, 3) and out[0].detections == [] and out[1].detections is None
        # one by one while rendering, or one batch and then one by one to find the failing frame
        assert calls == ([1, 1, 1] if overlapped else [3, 1, 1, 1])
        again = RenderScene(world, (64, 48), np.random.default_rng(1))
        try:
            again.sync()
            assert np.array_equal(again.robot_view(2, 0.0, np.random.default_rng(3)), out[2].frame)  # seeded per view
        finally:
            again.close()

    def test_views_are_read_where_they_are_drawn(self):
        """`read` turns the views that got their boxes into observations; a failing read costs each of them."""
        from swarm.render_pool import View, render_views

        world = World2D(WorldConfig(robots=3, rats=0), np.random.default_rng(0))
        scene = RenderScene(world, (64, 48), np.random.default_rng(1))
        seen = []

        def read(frames, detections):
            seen.append(len(frames))
            return [[f"observation of {len(d)} boxes"] for d in detections]

        def broken(frames, detections):
            raise ValueError("decoder glitch")

        def detect(frames):
            return [["box"] * (k + 1) for k in range(len(frames))]

        views = [View(0, 0.0, 1), View(1, 0.5, 2), View(2, 0.0, 3)]
        try:
            scene.sync()
            read_ok = render_views(scene, detect, views, read=read)
            failed = render_views(scene, detect, views, read=broken)
        finally:
            scene.close()
        assert seen == [3]  # one batch
        assert [r.observations for r in read_ok] == [["observation of 1 boxes"], ["observation of 2 boxes"],
                                                       ["observation of 3 boxes"]]
        assert all(r.error is None and r.read_s > 0 for r in read_ok)
        assert all(isinstance(r.error, ValueError) and r.observations is None for r in failed)

    def test_workers_send_observations_not_frames(self, detector):
        from swarm.render_pool import View

        ep = Episode(self.config(detector, 2))
        try:
            cam = ep.perception
            cam.pool.submit([None] * 3, [View(i, 0.0, i) for i in range(3)])
            results = cam.pool.collect()
        finally:
            ep.close()
        assert [r.index for r in results] == [0, 1, 2]
        assert all(r.error is None and r.frame is None and isinstance(r.observations, list) for r in results)
        assert all(r.render_s > 0 and r.detect_s > 0 and r.read_s >= 0 for r in results)

    def test_a_given_perception_cannot_run_in_workers(self, detector):
        from detectors.perception import Perception
        from swarm.camera import CameraPerception

        world = World2D(WorldConfig(robots=2, rats=0), np.random.default_rng(0))
        with pytest.raises(ValueError, match="workers must be 0"):
            CameraPerception(world, (64, 48), 0.5, np.random.default_rng(0),
                             perception=Perception(decoder="classical"), workers=2)


def test_the_mirror_filter_stands_behind_the_shipped_detector_unless_switched_off(tmp_path):
    from detectors.mirror_filter import FilteredDetector
    from ledcomm.errors import WeightsError

    config = replace(camera(EpisodeConfig(world=WorldConfig(robots=2, rats=0)), None), render_workers=0)
    for mirror_filter, filtered in (("shipped", True), (None, False)):
        ep = Episode(replace(config, mirror_filter=mirror_filter))
        try:
            assert isinstance(ep.perception.perception.detector, FilteredDetector) == filtered
        finally:
            ep.close()
    with pytest.raises(WeightsError, match="mirror filter weights .*m.onnx not found"):
        Episode(replace(config, mirror_filter=str(tmp_path / "m.onnx"), render_workers=2))
    with pytest.raises(ConfigError, match="episode.mirror_filter=3"):
        replace(config, mirror_filter=3)


def test_camera_mode_measures_neighbours_from_the_robots_centre(detector):
    """Observations are robot-centred: the camera sits `CameraModel.forward_m` ahead of the centre and a tower's
    range is to its axis, as channel and oracle mode (and the runtime) take it."""
    from ledcomm.message import Message, SignalType
    from swarm.config import Placement

    other = (1.0 + 0.8 * np.cos(np.pi / 6), 1.5 + 0.8 * np.sin(np.pi / 6), np.pi)  # 0.8 m away, 30° left
    world = WorldConfig(robots=2, rats=1, chargers=0, placement=Placement(
        robots=((1.0, 1.5, 0.0), other), rats=((2.8, 0.2),), grain=(), battery=(1.0, 1.0)))
    ep = Episode(replace(camera(EpisodeConfig(world=world, seed=1), detector), resolution=(320, 240)))
    try:
        msg = Message(SignalType.PATROLLING, (0.0,) * 8 + (1.0,))
        for _ in range(4):  # the patrolling turret sweeps 240° in four frames; the percept remembers them
            percepts, _ = ep.perception.perceive([msg, msg], set(), np.random.default_rng(0))
    finally:
        ep.close()
    robots = [o for o in percepts[0].observations if o.kind == "robot"]
    assert len(robots) == 1  # 30° to the left: in the middle of one turret view
    assert robots[0].distance_m == pytest.approx(0.8, abs=0.03) and robots[0].bearing_rad == pytest.approx(
        np.pi / 6, abs=0.03)
