"""Camera-mode speed of this checkout against another one (e.g. the previous release), side by side.

Runs the same camera-mode episode (seed 0, 10 simulated seconds, 320×240 at 4 Hz, 4 rats) for
5 and 10 robots, alternating between the checkouts for `--repeats` rounds, and reports the best
real-time factor of each (the machine is shared: the best of a few runs is the least disturbed).
This checkout runs twice: with its default render workers and with none (`render_workers=0`,
everything in one process). Each checkout uses its own shipped weights.

    git worktree add /tmp/ledcomm_prev <commit>
    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_camera_sbs.py --baseline /tmp/ledcomm_prev
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

EPISODE = """
import json, sys
from swarm.config import EpisodeConfig, WorldConfig
from swarm.episode import run_episode
extra = {} if sys.argv[2] == "-" else {"render_workers": int(sys.argv[2])}
cfg = EpisodeConfig(world=WorldConfig(robots=int(sys.argv[1]), rats=4), mode="camera", seed=0, duration_s=10,
                    stop_at_goal=False, **extra)
m = run_episode(cfg).metrics
print(json.dumps({"rtf": m["real_time_factor"], "share": m["time_share"], "reads": m["messages_read"],
                  "workers": getattr(cfg, "workers", 0)}))
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, type=Path, help="the other checkout (its own shipped weights)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", default="benchmarks/results/bench_camera_sbs.json")
    args = parser.parse_args(argv)
    here = Path(__file__).resolve().parent.parent
    variants = [("baseline", args.baseline, "-"), ("this", here, "-"), ("this, no render workers", here, "0")]
    runs: dict[str, list[dict]] = {}
    for rep in range(args.repeats):
        for robots in (5, 10):
            for name, path, threads in variants:
                done = subprocess.run([sys.executable, "-c", EPISODE, str(robots), threads], cwd=path,
                                      capture_output=True, text=True, env=dict(os.environ), check=True)
                row = json.loads(done.stdout.strip().splitlines()[-1])
                runs.setdefault(f"{name} | {robots} robots", []).append(row)
                print(rep, robots, name, row["rtf"], {k: v for k, v in row["share"].items() if v}, flush=True)
    best = {k: max(r["rtf"] for r in v) for k, v in runs.items()}
    for robots in (5, 10):
        b, t = best[f"baseline | {robots} robots"], best[f"this | {robots} robots"]
        print(f"{robots} robots: baseline {b}x, this {t}x real time -> {t / b:.2f}x faster")
    Path(args.out).write_text(json.dumps({"baseline": str(args.baseline), "best_real_time_factor": best,
                                          "runs": runs}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
