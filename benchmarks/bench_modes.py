"""Channel and oracle mode against camera mode on the same seeds: how far the fast modes' results differ.

Runs the default warehouse (5 robots, 4 rats, until the goal or `--duration`) for every
seed and policy in each mode, then pairs episodes by (seed, policy) and reports, per
figure (`swarm.mode_gap.FIGURES`), both modes' means and the mean paired difference with
a 95 % bootstrap interval over the pairs. The read rates are per tower in view, so they
also check the channel model (`detectors/weights/channel.json`, measured by `ledcomm
bench`) against the detector and decoder it stands in for. Oracle variants with a
narrower view and a shorter rat range (`VARIANTS`) stay as references. Also reported:
empathetic − egoistic on the same seed in each mode. Writes the JSON (every episode's
metrics, the gaps, the policy effects) and a scatter plot, one point per episode pair.

    OMP_NUM_THREADS=2 python benchmarks/bench_modes.py --seeds 8 --out benchmarks/results/bench_modes.json \\
        --plot docs/images/mode_gap.png
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

from cli_checks import at_least, reports_errors  # beside the script

VARIANTS: dict[str, dict] = {
    "oracle_view60": {"fov_deg": 60.0},
    "oracle_rats0.8m": {"rat_range_m": 0.8},
    "oracle_view60_rats0.8m": {"fov_deg": 60.0, "rat_range_m": 0.8},
}
"""Oracle mode with one fixed 60° view instead of 240°, and / or rats seen to 0.8 m instead of 1.5 m.
They were tried as explanations of camera mode's slower swarms and explain little (the camera's
blind zone does, BENCHMARKS.md); they stay as references for what the view alone does."""


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from ledcomm.atomic import output_path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=at_least(1), default=8,
                        help="episodes per mode and policy: seeds 0..N-1 (default 8)")
    parser.add_argument("--modes", nargs="+", default=["camera", "channel", "oracle"],
                        help="modes to run; the first is the base the others are compared with")
    parser.add_argument("--policies", nargs="+", default=["egoistic", "empathetic"])
    parser.add_argument("--robots", type=int, default=5)
    parser.add_argument("--rats", type=int, default=4)
    parser.add_argument("--duration", type=float, default=180.0, help="simulated seconds at most (default 180)")
    parser.add_argument("--no-variants", action="store_true",
                        help="skip the oracle variants with camera mode's narrower view (60°) and rat range (0.8 m)")
    parser.add_argument("--out", type=output_path, default="benchmarks/results/bench_modes.json")
    parser.add_argument("--plot", type=output_path, default="benchmarks/results/bench_modes.png")
    parser.add_argument("--reuse", nargs="+", default=[], metavar="MODE",
                        help="take these modes' episodes from --out (a run with the same settings) instead of "
                             "running them again, e.g. --reuse camera after a change to channel mode only")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing: report and plot the episodes stored in --out by an earlier run")
    args = parser.parse_args(argv)

    from tqdm import tqdm

    from ledcomm.atomic import atomic_write_text, check_output_file
    from ledcomm.errors import document_fields
    from swarm.config import EpisodeConfig, with_overrides
    from swarm.episode import run_episode
    from swarm.mode_gap import plot_gaps
    from swarm.report import study_json
    from swarm.resume import code_identity, study_store

    command = " ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])])
    out = Path(args.out)
    stored = None
    if args.report_only or args.reuse:
        stored = stored_run(out, "--report-only" if args.report_only else "--reuse")
    if args.report_only:
        check_output_file(out, "--out", (".json",))
        check_output_file(args.plot, "--plot", (".png",))
        with document_fields(f"--out {out}"):
            result = report(stored["runs"], stored["base"], list(stored["gaps"]))
            result |= {k: stored[k] for k in ("command", "machine", "wall_s")} | {"settings": stored.get("settings")}
    else:
        modes = [(mode, mode, {}) for mode in args.modes]
        if not args.no_variants:
            modes += [(label, "oracle", world) for label, world in VARIANTS.items()]
        settings = {"seeds": args.seeds, "policies": args.policies, "robots": args.robots, "rats": args.rats,
                    "duration_s": args.duration}
        runs = []
        if args.reuse:
            if stored.get("settings") != settings:
                parser.error(f"--reuse: {out} was run with {stored.get('settings')}, not {settings}")
            with document_fields(f"--out {out}"):
                runs = [m for m in stored["runs"] if m["mode"] in args.reuse]
            if {m["mode"] for m in runs} != set(args.reuse):
                parser.error(f"--reuse: {out} has no episodes of {sorted(set(args.reuse) - {m['mode'] for m in runs})}")

        def episode(mode: str, world: dict, seed: int, policy: str) -> EpisodeConfig:
            cfg = with_overrides(EpisodeConfig(policy=policy), robots=args.robots, rats=args.rats, mode=mode,
                                 seed=seed, duration_s=args.duration)
            return replace(cfg, world=replace(cfg.world, **world))

        jobs = [(f"{label}/{seed}/{policy}", episode(mode, world, seed, policy), label)  # checked before any episode
                for label, mode, world in modes if label not in args.reuse
                for seed in range(args.seeds) for policy in args.policies]
        check_output_file(out, "--out", (".json",))
        check_output_file(args.plot, "--plot", (".png",))
        store = study_store(parser, out, {**settings, "code": code_identity()}, "bench_modes")

        def labelled_metrics(cfg: EpisodeConfig, label: str) -> dict:
            return run_episode(cfg).metrics | {"mode": label}

        resumed = store.resumed([key for key, _, _ in jobs])
        t0 = time.perf_counter()
        for key, cfg, label in tqdm(jobs, desc="episodes", unit="ep"):
            runs.append(store.run(key, labelled_metrics, cfg, label))
        order = {label: k for k, (label, _, _) in enumerate(modes)}
        runs.sort(key=lambda m: order[m["mode"]])
        result = report(runs, args.modes[0], [label for label, _, _ in modes[1:]])
        result |= {"command": command, "wall_s": round(time.perf_counter() - t0, 1),
                   "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                               "platform": platform.platform()},
                   "settings": settings, "resumed_episodes": resumed}
    atomic_write_text(out, study_json({"benchmark": "bench_modes", **result}))
    if not args.report_only:
        store.close()
    plot_gaps(result["runs"], args.plot, modes=[m for m in args.modes[1:] if m in result["gaps"]], base=result["base"])
    print(f"wrote {out} and {args.plot}")
    return 0


def stored_run(out: Path, option: str) -> dict:
    """The JSON an earlier run wrote to `out`, which `option` (`--report-only`, `--reuse`) reads.

    Raises:
        ConfigError: `out` is missing, a folder, not JSON or not a JSON object.
    """
    from ledcomm.errors import ConfigError, require_file

    path = require_file(out, f"{option}: --out (an earlier run's results)", ConfigError)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ConfigError(f"{option}: --out {path} is not valid JSON ({err})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{option}: --out {path} is not a JSON object")
    return doc


def report(runs: list[dict], base: str, others: list[str]) -> dict:
    """Print the gap tables and the policy effects; the JSON-ready result (without run details)."""
    from swarm.mode_gap import gap_table, paired_gaps, policy_effects

    gaps = {label: paired_gaps(runs, label, base) for label in others}
    for label, g in gaps.items():
        pairs = g["time_to_goal_s"]["pairs"]
        print(f"\n{label} vs {base} mode ({pairs} episode pairs, same seed and policy):")
        print(gap_table(g, label, base))
    effects = policy_effects(runs)
    print("\nempathetic - egoistic on the same seed (mean, 95 % CI over seeds):")
    for label, figures in effects.items():
        cells = [f"{name} {f['difference']:+.3f} [{f['ci95'][0]:+.3f}, {f['ci95'][1]:+.3f}]"
                 for name, f in figures.items() if f["difference"] is not None]
        print(f"  {label:24s} " + "; ".join(cells))
    return {"base": base, "gaps": gaps, "policy_effects": effects, "runs": runs}


if __name__ == "__main__":
    raise SystemExit(main())
