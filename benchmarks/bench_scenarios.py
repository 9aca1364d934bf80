"""Scenario stories by perception mode: how often each scripted story happens, seed after seed.

Each named scenario (`swarm.scenarios`) is written with its story's events in order, and
the tests hold every story in `oracle` mode (ground-truth perception, the whole 240° turret
every frame). With the cameras' limits the story may not happen: `channel` mode sees one 60°
turret view a frame and reads towers and spots rats as the shipped detector and decoder do
(`channel.json`, `rat_sightings.json`); `camera` mode renders and detects. Per scenario and mode
this runs the scenario's own configuration on `--seeds` seeds (`--camera-seeds` in camera
mode, which is slow) and reports how many stories held, whether the goal was reached, and
for the others the first story event that did not come (and how often).

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_scenarios.py --out benchmarks/results/bench_scenarios.json
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from cli_checks import at_least, reports_errors  # beside the script

if TYPE_CHECKING:
    from swarm.config import EpisodeConfig


def story_config(name: str, mode: str, seed: int, render_workers: int | None = None) -> EpisodeConfig:
    """The `EpisodeConfig` of one scenario episode (built, so checked: a bad setting fails before any episode)."""
    from swarm.scenarios import scenario

    extra = {"render_workers": render_workers} if mode == "camera" else {}
    return replace(scenario(name).config, seed=seed, mode=mode, **extra)


def run_story(name: str, mode: str, seed: int, render_workers: int | None = None) -> dict:
    """One scenario episode: did its story happen, and if not, which event did not come."""
    from swarm.episode import run_episode
    from swarm.scenarios import first_missing, scenario

    sc = scenario(name)
    result = run_episode(story_config(name, mode, seed, render_workers))
    missing = first_missing(result.events, sc.expected)
    return {"scenario": name, "mode": mode, "seed": seed, "story": missing is None,
            "missing": None if missing is None else str(missing),
            "goal_reached": result.metrics["goal_reached"], "time_to_goal_s": result.metrics["time_to_goal_s"],
            "messages_misread": result.metrics["messages_misread"]}


def summarise(runs: list[dict]) -> list[dict]:
    """Per (scenario, mode): stories held, goals reached and the missing events, most frequent first."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in runs:
        groups.setdefault((r["scenario"], r["mode"]), []).append(r)
    out = []
    for (name, mode), rs in groups.items():
        missing = Counter(r["missing"] for r in rs if r["missing"] is not None)
        out.append({"scenario": name, "mode": mode, "seeds": [r["seed"] for r in rs],
                    "stories": sum(r["story"] for r in rs), "goals": sum(bool(r["goal_reached"]) for r in rs),
                    "runs": len(rs), "missing": [{"event": e, "runs": n} for e, n in missing.most_common()]})
    return out


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from ledcomm.atomic import output_path
    from swarm.scenarios import SCENARIOS

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS, metavar="NAME",
                   help="scenarios to run (default: all seven)")
    modes = ("oracle", "channel", "camera")
    p.add_argument("--modes", nargs="+", default=list(modes), choices=modes, help="perception modes (default: all)")
    p.add_argument("--seeds", type=at_least(1), default=8, help="seeds 0..N-1 in oracle and channel mode (default 8)")
    p.add_argument("--camera-seeds", type=at_least(1), default=2, help="seeds 0..N-1 in camera mode (default 2)")
    p.add_argument("--render-workers", type=at_least(0), default=None, help="camera mode render processes "
                   "(default: the machine's choice; the results are the same for any number)")
    p.add_argument("--out", type=output_path, default=Path("benchmarks/results/bench_scenarios.json"))
    args = p.parse_args(argv)
    from tqdm import tqdm

    from ledcomm.atomic import atomic_write_bytes, check_output_file
    from swarm.resume import code_identity, study_store

    jobs = [(name, mode, seed) for mode in args.modes for name in args.scenarios
            for seed in range(args.camera_seeds if mode == "camera" else args.seeds)]
    for name, mode, seed in jobs:  # everything before the first episode, not after it
        story_config(name, mode, seed, args.render_workers)
    check_output_file(args.out, "--out", (".json",))
    store = study_store(p, args.out, {"code": code_identity()}, "bench_scenarios")
    resumed = store.resumed([f"{name}/{mode}/{seed}" for name, mode, seed in jobs])
    runs = [store.run(f"{name}/{mode}/{seed}", run_story, name, mode, seed, args.render_workers)
            for name, mode, seed in tqdm(jobs, desc="scenarios", unit="episode", file=sys.stderr)]
    rows = summarise(runs)
    print(f"{'scenario':26s} {'mode':8s} {'story held':>11s} {'goal':>6s}  first event missing (runs)")
    for r in rows:
        missing = "; ".join(f"{m['event']} ({m['runs']})" for m in r["missing"][:2])
        print(f"{r['scenario']:26s} {r['mode']:8s} {r['stories']:>5d} of {r['runs']:<3d} "
              f"{r['goals']:>3d}/{r['runs']:<2d}  {missing}")
    doc = {"benchmark": "bench_scenarios",
           "command": " ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])]),
           "rows": rows, "runs": runs, "resumed_episodes": resumed}
    atomic_write_bytes(args.out, (json.dumps(doc, indent=2) + "\n").encode())
    store.close()
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
