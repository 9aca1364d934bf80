"""Swarm speed of this checkout against another one (e.g. the previous release), side by side.

Runs the same episode (seed 0, 4 rats, empathetic robots, a fixed simulated time; camera mode at
320×240 and 4 Hz) for each robot count, alternating between the checkouts for `--repeats`
rounds, and reports the best real-time factor of each (the machine is shared: the best of a few
runs is the least disturbed) and their ratio. Off camera mode each run first simulates one
second of another episode, so that what a process does once (lazy imports, first calls) is
not timed. In camera mode this checkout runs twice: with its default render workers and with
none (`render_workers=0`, everything in one process). Each checkout uses its own shipped weights.

    git worktree add /tmp/ledcomm_prev <commit>
    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_speed_sbs.py --baseline /tmp/ledcomm_prev
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_speed_sbs.py --baseline /tmp/ledcomm_prev --mode channel
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from cli_checks import at_least, reports_errors  # beside the script

from ledcomm.atomic import atomic_write_text, check_output_file, output_path
from ledcomm.errors import LedcommError

EPISODE = """
import json, sys
from swarm.config import EpisodeConfig, WorldConfig
from swarm.episode import run_episode
mode, robots, sim_s, workers = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
extra = {} if workers == "-" else {"render_workers": int(workers)}
cfg = EpisodeConfig(world=WorldConfig(robots=robots, rats=4), mode=mode, policy="empathetic", seed=0,
                    duration_s=sim_s, stop_at_goal=False, **extra)
if mode != "camera":  # one simulated second first: lazy imports and first calls done before the clock runs
    run_episode(EpisodeConfig(world=cfg.world, mode=mode, seed=1, duration_s=1.0))
m = run_episode(cfg).metrics
print(json.dumps({"rtf": m["real_time_factor"], "share": m["time_share"], "reads": m["messages_read"],
                  "workers": getattr(cfg, "workers", 0) if mode == "camera" else None}))
"""


class EpisodeFailed(LedcommError):
    """An episode a checkout ran in its own process failed; the message ends with the last lines it wrote on stderr."""


STDERR_TAIL_LINES = 5
"""Lines of a failed episode's stderr the error shows (a traceback ends with the error and its message)."""


def run_episode_in(path: Path, name: str, mode: str, robots: int, sim_s: float, workers: str) -> dict:
    """One episode of `EPISODE` run by the checkout at `path` in a process of its own: the row it printed.

    Raises:
        EpisodeFailed: the process failed (or printed no row), naming the checkout, the episode and its stderr's tail.
    """
    done = subprocess.run([sys.executable, "-c", EPISODE, mode, str(robots), str(sim_s), workers],
                          cwd=path, capture_output=True, text=True, env=dict(os.environ))
    lines = done.stdout.strip().splitlines()
    if done.returncode == 0 and lines:
        try:
            return json.loads(lines[-1])
        except json.JSONDecodeError:
            pass
    tail = "\n".join("  " + line for line in done.stderr.strip().splitlines()[-STDERR_TAIL_LINES:])
    raise EpisodeFailed(f"the {name} checkout ({path}) failed its episode ({mode} mode, {robots} robots, "
                        f"exit {done.returncode}); its stderr ends:\n{tail or '  (nothing)'}")


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from swarm.config import EpisodeConfig, WorldConfig

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, type=Path, help="the other checkout (its own shipped weights)")
    parser.add_argument("--mode", choices=("camera", "channel", "oracle"), default="camera")
    parser.add_argument("--robots", type=at_least(1), nargs="+", default=[5, 10])
    parser.add_argument("--sim-s", type=float, default=None,
                        help="simulated seconds an episode (default: 10 in camera mode, 120 otherwise)")
    parser.add_argument("--repeats", type=at_least(1), default=2)
    parser.add_argument("--out", type=output_path, default=None,
                        help="JSON (default: benchmarks/results/bench_speed_sbs_MODE.json)")
    args = parser.parse_args(argv)
    if not (args.baseline / "swarm" / "episode.py").is_file():
        parser.error(f"--baseline {args.baseline}: not a ledcomm checkout (no swarm/episode.py)")
    sim_s = args.sim_s if args.sim_s is not None else (10.0 if args.mode == "camera" else 120.0)
    for robots in args.robots:  # the episodes as this checkout checks them, before any runs
        EpisodeConfig(world=WorldConfig(robots=robots, rats=4), mode=args.mode, policy="empathetic", seed=0,
                      duration_s=sim_s, stop_at_goal=False)
    out = check_output_file(args.out or f"benchmarks/results/bench_speed_sbs_{args.mode}.json", "--out", (".json",))
    here = Path(__file__).resolve().parent.parent
    variants = [("baseline", args.baseline, "-"), ("this", here, "-")]
    if args.mode == "camera":
        variants.append(("this, no render workers", here, "0"))
    runs: dict[str, list[dict]] = {}
    for rep in range(args.repeats):
        for robots in args.robots:
            for name, path, workers in variants:
                row = run_episode_in(path, name, args.mode, robots, sim_s, workers)
                runs.setdefault(f"{name} | {robots} robots", []).append(row)
                print(rep, robots, name, row["rtf"], {k: v for k, v in row["share"].items() if v}, flush=True)
    best = {k: max(r["rtf"] for r in v) for k, v in runs.items()}
    ratio = {}
    for robots in args.robots:
        b, t = best[f"baseline | {robots} robots"], best[f"this | {robots} robots"]
        ratio[f"{robots} robots"] = round(t / b, 3)
        print(f"{args.mode} mode, {robots} robots: baseline {b}x, this {t}x real time -> {t / b:.2f}x faster")
    atomic_write_text(out, json.dumps({"baseline": str(args.baseline), "mode": args.mode, "sim_s": sim_s,
                                       "best_real_time_factor": best, "this_over_baseline": ratio, "runs": runs},
                                      indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
