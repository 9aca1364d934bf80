"""Egoistic against empathetic swarms over many seeds: the source model's comparison, with statistics.

The source model ran 10 episodes per cell with random placement and reported means only
(DESIGN.md: 5 robots egoistic 84.1 s vs empathetic 81.6 s, 10 robots 148.5 s vs 137.3 s).
Here every seed runs both policies on the same layout, so the policies' difference is
paired: per robot count, each policy's share of goals reached and mean time to goal (95 %
bootstrap interval over seeds; an episode that misses the goal counts at its duration),
grain lost, stalls (times a robot backed off from a dead end) per episode, and empathetic −
egoistic on the same seed with its interval, beside the reference's relative difference.
`channel` mode by default: it is the mode for statistics, and `benchmarks/bench_modes.py`
measures how far it sits from camera mode (5 robots). Writes the JSON (every episode's
metrics and the summary) and a plot of the time-to-goal distributions.

    OMP_NUM_THREADS=2 python benchmarks/bench_policies.py --seeds 100 --out benchmarks/results/bench_policies.json \\
        --plot docs/images/policies.png
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from cli_checks import at_least, reports_errors  # beside the script

POLICIES = ("egoistic", "empathetic")

REFERENCE_S: dict[int, dict[str, float]] = {5: {"egoistic": 84.1, "empathetic": 81.6},
                                            10: {"egoistic": 148.5, "empathetic": 137.3}}
"""The source model's mean times to goal (CoppeliaSim, 4 rats, 10 runs per cell; DESIGN.md)."""


LEFT_OUT = ("rat_sightings", "time_share", "channel_model", "rat_sightings_model")
"""Episode metrics the JSON leaves out: per-bin rat counts and time shares (bench_modes keeps them), provenance."""


def summarise(runs: list[dict], rng: np.random.Generator) -> dict:
    """Per robot count: each policy's figures and the paired empathetic − egoistic difference."""
    from detectors.scoring import bootstrap_interval
    from swarm.mode_gap import episode_figures, policy_effects

    out = {}
    for robots in sorted({m["robots"] for m in runs}):
        group = [m for m in runs if m["robots"] == robots]
        cell: dict = {}
        for policy in POLICIES:
            figs = [episode_figures(m) for m in group if m["policy"] == policy]
            t = np.array([f["time_to_goal_s"] for f in figs])
            lo, hi = bootstrap_interval(t[:, None], rng)
            cell[policy] = {"episodes": len(figs), "goal_reached": float(np.mean([f["goal_reached"] for f in figs])),
                            "time_to_goal_s": float(t.mean()), "ci95": [lo, hi],
                            "median_s": float(np.median(t)),
                            "grain_lost": float(np.mean([f["grain_lost"] for f in figs])),
                            "stalls": float(np.mean([m["stalls"] for m in group if m["policy"] == policy]))}
        effect = policy_effects([m | {"mode": "all"} for m in group], rng=rng)["all"]
        ego = cell["egoistic"]["time_to_goal_s"]
        cell["empathetic_minus_egoistic"] = effect | {
            "relative": effect["time_to_goal_s"]["difference"] / ego if ego else None}
        ref = REFERENCE_S.get(robots)
        cell["reference"] = None if ref is None else ref | {
            "relative": (ref["empathetic"] - ref["egoistic"]) / ref["egoistic"]}
        out[str(robots)] = cell
    return out


def report(summary: dict, mode: str, arena_m: float | None = None) -> None:
    """Print the summary as a table."""
    where = "" if arena_m is None else f", {arena_m:g} m arena"
    print(f"\n{mode} mode, 4 rats{where}; time to goal censored at the duration (mean, 95 % CI over seeds)")
    print(f"{'robots':>6}  {'policy':10}  {'episodes':>8}  {'goal':>5}  {'time to goal (s)':>24}  {'median':>6}  "
          f"{'grain lost':>10}  {'stalls':>6}  {'reference (s)':>13}")
    for robots, cell in summary.items():
        for policy in POLICIES:
            c = cell[policy]
            ref = cell["reference"][policy] if cell["reference"] else float("nan")
            print(f"{robots:>6}  {policy:10}  {c['episodes']:8d}  {c['goal_reached']:5.2f}  "
                  f"{c['time_to_goal_s']:8.2f} [{c['ci95'][0]:6.2f}, {c['ci95'][1]:6.2f}]  {c['median_s']:6.2f}  "
                  f"{c['grain_lost']:10.3f}  {c['stalls']:6.2f}  {ref:13.1f}")
        e = cell["empathetic_minus_egoistic"]
        t, g = e["time_to_goal_s"], e["grain_lost"]
        ref = cell["reference"]
        ref_text = f"; reference {ref['relative']:+.1%}" if ref else ""
        print(f"{robots:>6}  empathetic - egoistic, same seed: time {t['difference']:+.2f} s "
              f"[{t['ci95'][0]:+.2f}, {t['ci95'][1]:+.2f}] ({e['relative']:+.1%}{ref_text}); "
              f"grain lost {g['difference']:+.3f} [{g['ci95'][0]:+.3f}, {g['ci95'][1]:+.3f}]")


def plot(runs: list[dict], summary: dict, path: str | Path, mode: str, arena_m: float | None = None) -> Path:
    """Per robot count, the empirical distribution of time to goal of both policies (episodes that missed the
    goal stay off the curve, so it ends below 1)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ledcomm.atomic import atomic_path

    counts = sorted({m["robots"] for m in runs})
    fig, axes = plt.subplots(1, len(counts), figsize=(5.2 * len(counts), 3.8), squeeze=False)
    for ax, robots in zip(axes[0], counts, strict=True):
        for policy, colour in zip(POLICIES, ("tab:orange", "tab:blue"), strict=True):
            eps = [m for m in runs if m["robots"] == robots and m["policy"] == policy]
            t = np.sort([m["time_to_goal_s"] for m in eps if m["time_to_goal_s"] is not None])
            c = summary[str(robots)][policy]
            ax.step(np.concatenate([[0.0], t]), np.arange(len(t) + 1) / len(eps), where="post", color=colour,
                    label=f"{policy}: mean {c['time_to_goal_s']:.1f} s [{c['ci95'][0]:.1f}, {c['ci95'][1]:.1f}]")
        e = summary[str(robots)]["empathetic_minus_egoistic"]["time_to_goal_s"]
        where = "" if arena_m is None else f", {arena_m:g} m arena"
        ax.set_title(f"{robots} robots, 4 rats{where} ({mode}): empathetic − egoistic {e['difference']:+.1f} s "
                     f"[{e['ci95'][0]:+.1f}, {e['ci95'][1]:+.1f}]", fontsize=9)
        ax.set_xlabel("time to goal (s)")
        ax.set_ylabel("share of episodes at the goal")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    with atomic_path(path, suffix=".tmp.png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from ledcomm.atomic import output_path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100, help="episodes per policy and robot count: seeds 0..N-1")
    parser.add_argument("--first-seed", type=int, default=0,
                        help="start the seeds here (default 0): --first-seed 100 --seeds 200 runs seeds 100..299")
    parser.add_argument("--robots", type=at_least(1), nargs="+", default=[5, 10], help="robot counts (default 5 10)")
    parser.add_argument("--mode", choices=("channel", "oracle", "camera"), default="channel",
                        help="perception mode (default channel; camera takes about a minute per episode)")
    parser.add_argument("--duration", type=float, default=180.0, help="simulated seconds at most (default 180)")
    parser.add_argument("--arena", type=float, default=None, metavar="M",
                        help="square arena side, m (default: the warehouse's, 3 m up to 5 robots, 4 m above)")
    parser.add_argument("--keep-chase", action="store_true",
                        help="empathetic chasers keep chasing a rat that runs into a neighbour's zone "
                             "(runtime.keep_chase; default: leave it to that zone's robot, as scenario collaboration "
                             "has it)")
    parser.add_argument("--out", type=output_path, default="benchmarks/results/bench_policies.json")
    parser.add_argument("--plot", type=output_path, default="benchmarks/results/bench_policies.png")
    args = parser.parse_args(argv)
    if args.first_seed < 0:
        parser.error("--first-seed: a seed is at least 0")
    if args.seeds < 2:
        parser.error("--seeds: at least 2 (the intervals are over seeds)")
    if args.arena is not None and not 1.0 <= args.arena <= 50.0:
        parser.error("--arena: a side in [1, 50] m")

    from tqdm import tqdm

    from ledcomm.atomic import atomic_write_text, check_output_file
    from swarm.config import EpisodeConfig, with_overrides
    from swarm.episode import run_episode
    from swarm.report import study_json
    from swarm.resume import code_identity, study_store

    def episode(robots: int, seed: int, policy: str) -> EpisodeConfig:
        cfg = with_overrides(EpisodeConfig(policy=policy), robots=robots, rats=4, mode=args.mode, seed=seed,
                             duration_s=args.duration)
        if args.arena is not None:
            cfg = replace(cfg, world=replace(cfg.world, width_m=args.arena, height_m=args.arena))
        if args.keep_chase:
            cfg = replace(cfg, runtime=replace(cfg.runtime, keep_chase=True))
        return cfg

    command = " ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])])
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    jobs = [(f"{robots}/{seed}/{policy}", episode(robots, seed, policy))  # built, so checked, before any episode
            for robots in args.robots for seed in seeds for policy in POLICIES]
    check_output_file(args.out, "--out", (".json",))
    check_output_file(args.plot, "--plot", (".png",))
    settings = {"mode": args.mode, "duration_s": args.duration, "arena_m": args.arena, "keep_chase": args.keep_chase,
                "code": code_identity()}
    store = study_store(parser, args.out, settings, "bench_policies")

    def kept_metrics(cfg: EpisodeConfig) -> dict:
        return {k: v for k, v in run_episode(cfg).metrics.items() if k not in LEFT_OUT}

    resumed = store.resumed([key for key, _ in jobs])
    runs = []
    t0 = time.perf_counter()
    for key, cfg in tqdm(jobs, desc="episodes", unit="ep"):
        runs.append(store.run(key, kept_metrics, cfg))
    summary = summarise(runs, np.random.default_rng(0))
    report(summary, args.mode, args.arena)
    result = {"benchmark": "bench_policies", "command": command, "wall_s": round(time.perf_counter() - t0, 1),
              "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()},
              "settings": {"seeds": args.seeds, "first_seed": args.first_seed, "robots": args.robots, "rats": 4,
                           "mode": args.mode, "duration_s": args.duration, "arena_m": args.arena,
                           "keep_chase": args.keep_chase},
              "resumed_episodes": resumed, "summary": summary, "runs": runs}
    atomic_write_text(args.out, study_json(result))
    store.close()
    plot(runs, summary, args.plot, args.mode, args.arena)
    print(f"wrote {args.out} and {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
