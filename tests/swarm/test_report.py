"""Tests for swarm/report.py's study JSON (the run folder and the table are tested in test_cli.py)."""

import json

import pytest

from swarm.config import EpisodeConfig, WorldConfig
from swarm.report import study_json, write_run


def test_study_json_reads_back_with_one_run_per_line():
    doc = {"benchmark": "x", "settings": {"seeds": 2}, "runs": [{"seed": 0, "t": [1, 2]}, {"seed": 1, "t": None}]}
    text = study_json(doc)
    assert json.loads(text) == doc
    lines = text.splitlines()
    assert sum(line.strip().startswith('{"seed"') for line in lines) == 2
    assert json.loads(study_json({"runs": []})) == {"runs": []}


def test_trajectory_panels_draw_every_rat_and_tell_short_marks_apart():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from swarm.config import EpisodeConfig, WorldConfig
    from swarm.episode import run_episode
    from swarm.plots import _panel

    short = run_episode(EpisodeConfig(world=WorldConfig(robots=2, rats=3), duration_s=0.25))
    fig, ax = plt.subplots()
    _panel(ax, short, marks=5)
    starts = [ln for ln in ax.get_lines() if ln.get_marker() == "o" and ln.get_color() == "#8b4513"]
    assert len(starts) == 3  # one sample each: no line to see, but a start mark
    plt.close(fig)
    three = run_episode(EpisodeConfig(world=WorldConfig(robots=2, rats=1), duration_s=3.0))
    fig, ax = plt.subplots()
    _panel(ax, three, marks=5)
    (label,) = [t.get_text() for t in ax.get_legend().get_texts() if t.get_text().startswith("marks: ")]
    times = [m.split("=")[1] for m in label.removeprefix("marks: ").split(", ")]
    assert len(set(times)) == len(times) == 5, label  # 0.5 s apart, not rounded to whole seconds
    plt.close(fig)


def test_the_video_panel_lists_every_robot_of_a_big_swarm():
    from swarm.config import EpisodeConfig, WorldConfig
    from swarm.episode import Episode
    from swarm.scene import VideoRecorder, panel_rows

    for robots in (1, 5, 10, 15):
        row_h, compact = panel_rows(robots, 360)
        assert 34 + (robots - 1) * row_h + (0 if compact else 24) < 360, robots  # the last robot's lines fit
        assert compact == (robots > 9)
    recorder = VideoRecorder(size=(240, 240), every=1, seed=0)
    episode = Episode(EpisodeConfig(world=WorldConfig(robots=15, rats=1), duration_s=0.25), recorder=recorder)
    try:
        episode.run()
    finally:
        episode.close()
        recorder.close()
    assert recorder.images and recorder.images[-1].shape[0] == 240


def test_a_video_that_cannot_be_written_leaves_the_rest_of_the_run(tmp_path, monkeypatch):
    from ledcomm.errors import OutputError
    from swarm.scene import VideoRecorder

    def refuses(self, path, fps):
        raise OutputError(f"{path}: OpenCV cannot open an MP4 writer here")

    monkeypatch.setattr(VideoRecorder, "save", refuses)
    cfg = EpisodeConfig(world=WorldConfig(robots=2, rats=1), duration_s=1.0)
    with pytest.raises(OutputError, match=r"MP4 writer here \(metrics.json, events.jsonl and trajectories.png are "):
        write_run([cfg], tmp_path / "run")
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["sim_time_s"] == 1.0
    assert (tmp_path / "run" / "events.jsonl").is_file() and (tmp_path / "run" / "trajectories.png").is_file()


def test_a_figure_path_without_an_ending_is_a_png(tmp_path):
    """The temporary name's ending (.tmp) chose the format, so such a path failed ('Format tmp is not supported')."""
    from swarm.episode import run_episode
    from swarm.plots import plot_trajectories

    result = run_episode(EpisodeConfig(world=WorldConfig(robots=2, rats=1), duration_s=0.5))
    path = plot_trajectories(result, tmp_path / "plot")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_run_of_no_episode_is_refused_before_anything_is_written(tmp_path):
    from ledcomm.errors import ConfigError

    for video in (False, True):
        with pytest.raises(ConfigError, match="write_run: no episode configuration given"):
            write_run([], tmp_path / "run", video=video)
    assert not (tmp_path / "run").exists()


def test_a_run_folder_that_is_a_file_is_named(tmp_path):
    from ledcomm.errors import OutputError

    (tmp_path / "taken").write_text("")
    with pytest.raises(OutputError, match="run folder .*taken is a file, not a folder"):
        write_run([EpisodeConfig(world=WorldConfig(robots=2, rats=1), duration_s=0.5)], tmp_path / "taken", video=False)
