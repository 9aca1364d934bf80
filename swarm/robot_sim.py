"""The `sim` backend of `ledcomm robot`: one robot runtime, alone, against the simulated warehouse.

Each frame the robot's perception runs (rendered camera + detectors in `camera` mode, the
geometric stand-in otherwise), the firmware runtime ticks on it through the simulated
devices, and the world integrates until the next frame.
"""

from __future__ import annotations

import argparse
import sys
import time

from ledcomm.errors import ConfigError


def shipped_weights_present() -> bool:
    """True when the detectors' shipped detector and CNN decoder weights are on disk."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.find_spec("detectors")
    weights = Path(next(iter(spec.submodule_search_locations))) / "weights"
    has_detector = (weights / "yolo.pt").is_file() or (weights / "yolo.onnx").is_file()
    has_decoder = (weights / "cnn.safetensors").is_file() or (weights / "cnn.onnx").is_file()
    return has_detector and has_decoder


def _camera_loop(episode):
    """Give the robot a simulated camera and return its `perceive(image) -> Percept`."""
    from dataclasses import replace

    from firmware.percept import Percept
    from ledcomm.codec import encode
    from swarm.backends import SimCamera

    cam = episode.perception  # a swarm.camera.CameraPerception: its scene and detectors
    scene, rng = cam.scene, episode.rng_perception
    robot = episode.runtimes[0]

    def capture(index: int):
        scene.set_tower(index, None if robot.shown is None else encode(robot.shown))
        scene.sync()
        return scene.robot_view(index, 0.0, rng)

    robot.hw = replace(robot.hw, camera=SimCamera(capture, 0))

    def perceive(image) -> Percept:
        observations = cam.perception.perceive([image], stream_ids=[0])[0]
        return Percept(tuple(observations), cam.grain()[0], 0 in episode.neutralised_by)

    return perceive


def run_robot(args: argparse.Namespace) -> dict:
    """Run one robot for `args.duration` simulated seconds; returns a summary."""
    from tqdm import tqdm

    from detectors.cli import mirror_filter_choice
    from firmware.percept import Percept
    from swarm.cli import check_mode_options
    from swarm.config import EpisodeConfig, WorldConfig
    from swarm.episode import Episode

    mode = args.perception or ("camera" if shipped_weights_present() else "oracle")
    check_mode_options(args, mode, "--perception")
    if args.duration <= 0:
        raise ConfigError(f"--duration {args.duration}: must be > 0 seconds")
    config = EpisodeConfig(
        world=WorldConfig(robots=1, rats=args.rats),
        mode=mode,
        policy=args.policy,
        seed=int(getattr(args, "seed", 0) or 0),
        duration_s=args.duration,
        stop_at_goal=False,
        detector=getattr(args, "detector", None),
        detector_imgsz=getattr(args, "detector_imgsz", None),
        mirror_filter=mirror_filter_choice(args),
        decoder=getattr(args, "decoder", None),
        render_workers=0,  # the firmware's loop renders its one camera itself
    )
    episode = Episode(config)
    robot = episode.runtimes[0]
    camera_loop = _camera_loop(episode) if mode == "camera" else None
    mirror = getattr(episode.perception.perception.detector, "mirror", None) if mode == "camera" else None
    steps = config.steps_per_frame
    wall0 = time.perf_counter()
    behaviours: dict[str, int] = {}
    bar = tqdm(total=round(config.frames * config.frame_dt_s, 4), unit="sim s", desc=f"robot {mode}", leave=False,
               file=sys.stderr)
    try:
        for _ in range(config.frames):
            bar.update(round(config.frame_dt_s, 4))
            if camera_loop is not None:  # the firmware's own loop: capture → perceive → tick
                record = robot.step(camera_loop)
            else:
                perception = episode.perception
                percepts, _ = perception.perceive(episode.shown, episode.neutralised_by, episode.rng_perception)
                percept = percepts[0] if not isinstance(percepts[0], Exception) else (
                    Percept(neutralised=0 in episode.neutralised_by))  # sees nothing, but a catch is a catch
                record = robot.tick(percept)
            episode.neutralised_by = set()
            episode.shown[0] = record.shown
            behaviours[record.behaviour.value] = behaviours.get(record.behaviour.value, 0) + 1
            for _ in range(steps):
                report = episode.world.step(config.physics_dt_s, episode.commands, episode.rng_physics)
                for _rat, catchers in report.neutralised:
                    episode.neutralised_by.update(catchers)
    finally:
        bar.close()
        episode.close()
    wall = time.perf_counter() - wall0
    w = episode.world
    return {
        "backend": "sim",
        "perception": mode,
        "mirror_filter": None if mirror is None else str(mirror.path),
        "detector_imgsz": episode.perception.detector_imgsz if mode == "camera" else None,
        "sim_time_s": round(float(w.time_s), 3),
        "wall_time_s": round(wall, 3),
        "rats_neutralised": int((~w.rat_active).sum()),
        "battery": round(float(w.battery[0]), 4),
        "final_pose": [round(float(v), 3) for v in (*w.robot_pos[0], w.robot_yaw[0])],
        "ticks_per_behaviour": behaviours,
        "tower": None if robot.shown is None else str(robot.shown),
    }
