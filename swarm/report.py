"""A run folder: `metrics.json`, `events.jsonl`, `trajectories.png`, `episode.mp4`, and the side-by-side table.

Metric keys (one dict per episode):
    scenario, seed, policy, mode, robots, rats, goal_reached, time_to_goal_s (null when not reached:
    censored at duration_s), duration_s, rats_neutralised, grain_lost (grain units eaten, one unit
    per full stack), battery_depletions (batteries run empty during the episode: its `battery_empty`
    events), messages_shown (tower changes to a new message), messages_read (towers in view decoded
    to the shown message), messages_misread (decoded to another message: undetected errors),
    messages_undecoded (read but failed to decode), towers_missed (in view, not detected), decisions
    ({egoistic, empathetic}: decisions taken on incoming request signals), faults (perception
    failures and device faults survived: a device that stays broken counts once), stalls (a robot
    that meant to move made no progress and backed off: its `stalled` events), camera (camera mode:
    {resolution, detector, detector_imgsz, mirror_filter, decoder} it read the towers with; null otherwise),
    channel_model (channel mode: the model file, or the built-in placeholder), rat_sightings
    ({edges_m, in_view, spotted, unmatched}: rats in view per distance bin, those spotted, rat
    detections matching none; `swarm.sightings`), rat_sightings_model (channel mode: where its rat
    sightings curve came from), sim_time_s (simulated time: the goal's when the episode stops there,
    else the whole camera frames that fit in duration_s), wall_time_s, real_time_factor, time_share
    (share of wall time in physics, perception, render, detect, decode, agent).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from ledcomm.atomic import atomic_write_text, check_output_folder
from ledcomm.errors import ConfigError, OutputError
from swarm.config import EpisodeConfig
from swarm.episode import Episode, EpisodeResult

METRIC_KEYS: tuple[str, ...] = (
    "scenario", "seed", "policy", "mode", "robots", "rats", "arena_m", "goal_reached", "time_to_goal_s", "duration_s",
    "rats_neutralised", "grain_lost", "battery_depletions", "messages_shown", "messages_read", "messages_misread",
    "messages_undecoded", "towers_missed", "decisions", "faults", "stalls", "camera", "channel_model", "rat_sightings",
    "rat_sightings_model", "sim_time_s", "wall_time_s", "real_time_factor", "time_share",
)


def events_jsonl(results: Sequence[EpisodeResult]) -> str:
    """Every episode's events, one JSON object per line, each tagged with its policy."""
    lines = []
    for r in results:
        for ev in r.events:
            lines.append(json.dumps({"policy": r.config.policy, **ev}, sort_keys=False))
    return "\n".join(lines) + ("\n" if lines else "")


def study_json(doc: dict) -> str:
    """A study's JSON document (benchmarks over many episodes): indented, but its `runs` (episode metrics) one
    per line, so a file of hundreds of episodes stays readable and small."""
    runs = doc.get("runs", [])
    head = json.dumps({**doc, "runs": "RUNS"}, indent=2)
    body = "[\n" + ",\n".join("    " + json.dumps(m) for m in runs) + "\n  ]" if runs else "[]"
    return head.replace('"runs": "RUNS"', f'"runs": {body}', 1) + "\n"


def write_run(configs: Sequence[EpisodeConfig], out: str | Path, *, video: bool = True,
              progress: bool = False, video_size: tuple[int, int] = (360, 360)) -> list[EpisodeResult]:
    """Run each configuration and write the run folder.

    The video shows the last configuration's episode (the empathetic one when both ran),
    from the overhead camera, every second camera frame.

    Raises:
        ConfigError: `video` of a world the renderer cannot build (`EpisodeConfig.render_limit`), before any episode.
    """
    from swarm.plots import plot_trajectories
    from swarm.scene import VideoRecorder

    if not configs:
        raise ConfigError("write_run: no episode configuration given")
    if video and (problem := configs[-1].render_limit()) is not None:  # before the episodes, not after them
        raise ConfigError(f"episode.mp4: the overhead video {problem}; run without the video")
    out = check_output_folder(out, "run folder")
    results = []
    recorder = None
    for k, cfg in enumerate(configs):
        if video and k == len(configs) - 1:
            recorder = VideoRecorder(size=video_size, every=2, seed=cfg.seed)
        episode = Episode(cfg, recorder=recorder)
        try:
            results.append(episode.run(progress))
        finally:
            episode.close()
    metrics = [r.metrics for r in results]
    summary = metrics[0] if len(metrics) == 1 else {"runs": metrics}
    video_error = None
    try:
        atomic_write_text(out / "events.jsonl", events_jsonl(results))
        plot_trajectories(results, out / "trajectories.png")
        if recorder is not None and recorder.images:
            try:
                recorder.save(out / "episode.mp4", fps=2.0 * results[-1].config.camera_hz / 2)
            except OutputError as err:  # the run is whole without its video: say so after metrics.json
                video_error = err
        atomic_write_text(out / "metrics.json", json.dumps(summary, indent=2))  # last: it marks a whole run
    except OutputError as err:  # the episodes' results are not lost with the files
        raise OutputError(f"{err}; the metrics: {json.dumps(summary)}") from err
    finally:
        if recorder is not None:
            recorder.close()
    if video_error is not None:
        raise OutputError(f"{video_error} (metrics.json, events.jsonl and trajectories.png are written)")
    return results


def comparison_table(metrics: Sequence[dict]) -> str:
    """A plain-text table, one column per episode."""
    rows = [
        ("policy", lambda m: m["policy"]),
        ("mode", lambda m: m["mode"]),
        ("robots / rats", lambda m: f"{m['robots']} / {m['rats']}"),
        ("time to goal (s)", lambda m: f"{m['time_to_goal_s']:.1f}" if m["goal_reached"]
         else f"not reached (> {m['duration_s']:g})"),
        ("rats neutralised", lambda m: f"{m['rats_neutralised']} / {m['rats']}"),
        ("grain lost", lambda m: f"{m['grain_lost']:.3f}"),
        ("battery depletions", lambda m: str(m["battery_depletions"])),
        ("decisions ego / emp", lambda m: f"{m['decisions']['egoistic']} / {m['decisions']['empathetic']}"),
        ("messages shown", lambda m: str(m["messages_shown"])),
        ("read right / misread", lambda m: f"{m['messages_read']} / {m['messages_misread']}"),
        ("undecoded / missed", lambda m: f"{m['messages_undecoded']} / {m['towers_missed']}"),
        ("stalls", lambda m: str(m["stalls"])),
        ("real-time factor", lambda m: f"{m['real_time_factor']:.1f}x" if m["real_time_factor"] else "-"),
    ]
    cells = [[name] + [fn(m) for m in metrics] for name, fn in rows]
    widths = [max(len(r[c]) for r in cells) for c in range(len(cells[0]))]
    lines = []
    for i, r in enumerate(cells):
        lines.append("  ".join(v.ljust(widths[c]) for c, v in enumerate(r)).rstrip())
        if i == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)
