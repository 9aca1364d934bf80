"""Tests for swarm/camera.py and swarm/scene.py: the scenarios also run with rendered cameras in the loop.

Camera mode uses the shipped detector weights when `detectors/weights/` has them; until
then this module trains a tiny YOLO (one epoch on 40 real renders, as the detectors tests
do) so the whole loop (render → YOLO → tower crops → decoder → decode → runtime) runs for
real. Small resolution and a short horizon keep it fast.
"""

from dataclasses import replace

import numpy as np
import pytest

from ledcomm.errors import ConfigError
from swarm.config import EpisodeConfig, WorldConfig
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
        ep = Episode(self.config(detector))
        try:
            ep.perception.perception.detector = _FailsEveryThirdFrame(ep.perception.perception.detector)
            r = ep.run()
        finally:
            ep.close()
        errors = [e for e in r.events if e["event"] == "perception_error"]
        assert errors and all("lens fogged" in e["error"] and e["robot"] in (0, 1, 2) for e in errors)
        assert r.metrics["faults"] == len(errors) and r.metrics["sim_time_s"] == pytest.approx(1.5)
        assert r.metrics["messages_read"] + r.metrics["messages_undecoded"] + r.metrics["messages_misread"] > 0
