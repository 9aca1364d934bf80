"""`ledcomm run`: one warehouse episode per policy on the same seed, side by side.

Light at import time: everything heavy is imported inside `run`.
"""

from __future__ import annotations

import argparse
from contextlib import contextmanager

from detectors.cli import add_detector_imgsz_argument, add_mirror_filter_arguments
from ledcomm.atomic import output_path

DEFAULT_MODE = "camera"
"""The mode `ledcomm run` uses without `--mode` (camera in the loop, the shipped weights);
while the weights have not shipped yet it falls back to `oracle` and says so on stderr."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `ledcomm run` (the lead adds --seed and --json)."""
    parser.set_defaults(seed=None)  # None: the config file's or scenario's seed (0 when neither sets one)
    parser.add_argument("--robots", type=int, default=None, help="number of robots (default 5)")
    parser.add_argument("--rats", type=int, default=None, help="number of rats (default 4)")
    parser.add_argument("--mode", choices=("camera", "channel", "oracle"), default=None,
                        help=f"perception mode (default: the config file's, else {DEFAULT_MODE}; oracle while no "
                             "detector weights ship)")
    parser.add_argument("--policy", choices=("both", "egoistic", "empathetic"), default=None,
                        help="which policies to run on the same seed (default: the config file's, else both)")
    parser.add_argument("--config", default=None,
                        help="episode configuration YAML; what it sets is used (seed, mode and policy included) "
                             "unless a flag is given")
    parser.add_argument("--scenario", default=None,
                        help="a named scenario: solitary_pursuit, pursuit_handover, collaboration, "
                             "grain_color_change, grain_color_uncertainty, weak_battery, zone_exchange")
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated seconds at most, run in whole camera frames (default: the scenario's or config "
                             "file's, else 180)")
    parser.add_argument("--camera-hz", type=float, default=None, help="camera / control rate, Hz (default 4)")
    parser.add_argument("--resolution", default=None, help="robot camera WIDTHxHEIGHT in camera mode (default 320x240)")
    parser.add_argument("--channel", default=None,
                        help="channel.json for channel mode (default: the shipped one measured by ledcomm bench)")
    parser.add_argument("--rat-sightings", default=None,
                        help="rat_sightings.json for channel mode (default: the shipped one measured in camera mode "
                             "by make sightings)")
    parser.add_argument("--detector", default=None, help="YOLO weights for camera mode (default: the shipped ones)")
    add_detector_imgsz_argument(parser, "camera mode")
    add_mirror_filter_arguments(parser, "camera mode reads them", "--detector")
    parser.add_argument("--decoder", default=None, help="camera mode decoder: cnn, classical or a weights file")
    parser.add_argument("--render-workers", type=int, default=None,
                        help="camera mode: processes rendering the robots' views (default: one per core, "
                             "at most 8; 0 renders in the main process). Speed only: results are the same")
    parser.add_argument("--out", type=output_path, default=None, help="output folder (default runs/<time>/)")
    parser.add_argument("--no-video", action="store_true", help="skip episode.mp4 (faster)")


def _resolution(text: str | None) -> tuple[int, int] | None:
    from ledcomm.errors import ConfigError

    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--resolution {text!r}: expected WIDTHxHEIGHT, e.g. 320x240") from None
    return (w, h)


MODE_OPTIONS = {
    "camera": ("resolution", "detector", "detector_imgsz", "mirror_filter", "no_mirror_filter", "decoder",
               "render_workers"),
    "channel": ("channel", "rat_sightings"),
}
"""Options only one perception mode reads (attribute names; the flag is `--` plus dashes)."""


def check_mode_options(args: argparse.Namespace, mode: str, flag: str = "--mode") -> None:
    """Refuse an option the perception `mode` would silently ignore (e.g. --detector in channel mode).

    `flag` is the option that chooses the mode (`ledcomm robot` calls it --perception).
    """
    from ledcomm.errors import ConfigError

    for owner, names in MODE_OPTIONS.items():
        given = ["--" + n.replace("_", "-") for n in names if getattr(args, n, None) not in (None, False)]
        if given and mode != owner:
            raise ConfigError(f"{', '.join(given)}: only {owner} mode reads {'it' if len(given) == 1 else 'them'}, "
                              f"this run is in {mode} mode (give {flag} {owner} or drop the option)")


def base_config(args: argparse.Namespace):
    """The configuration the flags start from (`--config`, `--scenario` or the defaults) and the top-level
    keys a config file set (empty otherwise)."""
    from ledcomm.errors import ConfigError
    from swarm.config import EpisodeConfig, read_episode_config
    from swarm.scenarios import scenario

    if args.scenario and args.config:
        raise ConfigError("--scenario and --config: give one of them")
    if args.config:
        return read_episode_config(args.config)
    return (scenario(args.scenario).config if args.scenario else EpisodeConfig()), frozenset()


def build_config(args: argparse.Namespace, policy: str, base=None):
    """The `EpisodeConfig` the arguments ask for (validated: a bad value raises `ConfigError`), from `base`
    (default: `base_config`'s)."""
    from dataclasses import replace

    base = base_config(args)[0] if base is None else base
    with _named_by_flag(args):
        config = _overridden(args, replace(base, policy=policy))
    check_mode_options(args, config.mode)
    return replace(config, mirror_filter=None) if getattr(args, "no_mirror_filter", False) else config


FLAG_FIELDS = {"world.robots": "robots", "world.rats": "rats", "episode.duration_s": "duration",
               "episode.camera_hz": "camera_hz", "episode.resolution": "resolution",
               "episode.detector_imgsz": "detector_imgsz", "episode.render_workers": "render_workers"}
"""Config fields that a flag sets (the flag is `--` plus the attribute with dashes)."""


@contextmanager
def _named_by_flag(args: argparse.Namespace):
    """A bad value a flag gave is named by the flag first: `--duration: episode.duration_s=0.0 out of range ...`
    (the config file and scenario were valid, so a field the flags changed is the flag's)."""
    from ledcomm.errors import ConfigError

    try:
        yield
    except ConfigError as err:
        text = str(err)
        for field_name, attr in FLAG_FIELDS.items():
            if text.startswith(field_name) and getattr(args, attr, None) is not None:
                raise ConfigError(f"--{attr.replace('_', '-')}: {text}") from None
        raise


def _overridden(args: argparse.Namespace, base):
    from swarm.config import with_overrides

    return with_overrides(
        base,
        robots=args.robots,
        rats=args.rats,
        mode=args.mode,
        seed=getattr(args, "seed", None),
        duration_s=args.duration,
        camera_hz=args.camera_hz,
        resolution=_resolution(args.resolution),
        channel_path=args.channel,
        sightings_path=args.rat_sightings,
        detector=args.detector,
        detector_imgsz=getattr(args, "detector_imgsz", None),
        mirror_filter=getattr(args, "mirror_filter", None),
        decoder=args.decoder,
        render_workers=getattr(args, "render_workers", None),
    )


def fill_choices(args: argparse.Namespace, base, given: frozenset[str]) -> None:
    """Fill in `--mode` and `--policy` where they were left out: what the config file (`base`, which set the
    keys `given`) chose, else `DEFAULT_MODE` (oracle while no weights ship) and both policies."""
    import sys

    from swarm.robot_sim import shipped_weights_present

    if args.mode is None and "mode" not in given:
        args.mode = DEFAULT_MODE if shipped_weights_present() or args.detector else "oracle"
        if args.mode != DEFAULT_MODE:
            print("note: no shipped detector weights yet (detectors/weights/); running in oracle mode", file=sys.stderr)
    if args.policy is None:
        args.policy = base.policy if "policy" in given else "both"


def run(args: argparse.Namespace) -> int:
    """Run the episode(s), print the table (or JSON), write the run folder."""
    import json
    import sys
    import time
    from pathlib import Path

    from ledcomm.atomic import claim_folder, output_folder, refuse_others_files
    from ledcomm.errors import OutputError
    from swarm.report import comparison_table, write_run

    base, given = base_config(args)
    fill_choices(args, base, given)
    policies = ("egoistic", "empathetic") if args.policy == "both" else (args.policy,)
    configs = [build_config(args, p, base) for p in policies]  # every config validated before anything runs
    if not args.no_video and (problem := configs[-1].render_limit()) is not None:
        print(f"ledcomm run: warning: no episode.mp4: the overhead video {problem}", file=sys.stderr)
        args.no_video = True
    if args.out is not None:
        out = Path(args.out)
        if (out / "metrics.json").exists():
            raise OutputError(f"--out {out} holds an earlier run (metrics.json); give another folder or remove it")
        refuse_others_files(out, "--out")
    else:
        out = claim_folder(Path("runs"), time.strftime("%Y%m%d-%H%M%S"), "runs/<time>")
    with output_folder(out, "--out", claimed=args.out is None):  # a failed run leaves no empty folder
        results = write_run(configs, out, video=not args.no_video, progress=True)
    metrics = [r.metrics for r in results]
    if getattr(args, "json", False):
        print(json.dumps(metrics[0] if len(metrics) == 1 else {"runs": metrics}))
    else:
        print(comparison_table(metrics))
        print(f"wrote {out}/", file=sys.stderr)
    return 0
