"""The `ledcomm` command line.

Every command gets `--help`, `--seed` and `--json`. User errors (bad arguments, configs,
missing or corrupt input) print one line and exit with 2; failures inside exit with 1.
Commands of other packages are registered by name and imported only when used (their
light `cli` module supplies the arguments), so `ledcomm encode` never pays for torch or
pybullet.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import json
import os
import re
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ledcomm.errors import LedcommError, StateError
from ledcomm.message import STATE_PARAMS, SignalType

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2
EXIT_SIGPIPE = 141
"""What a shell shows for a process a SIGPIPE ended (128 + 13): stdout's reader had gone."""

PATH_ERRNOS = frozenset({errno.ENAMETOOLONG, errno.ELOOP})
"""OS errors that say a path the user named cannot name a file at all (a user error, wherever it is met)."""

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"}


class UsageError(LedcommError):
    """Bad command-line arguments."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit code 2, without the usage dump."""

    def error(self, message: str) -> None:  # noqa: D102 - argparse hook
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see --help)\n")


@dataclass(frozen=True)
class Command:
    """A registered subcommand.

    Attributes:
        name: the subcommand, e.g. `render`.
        help: one line for `ledcomm --help`.
        module: module holding the argument and run functions (imported lazily).
        add: name of `add(parser)` in `module`.
        run: name of `run(args) -> int` in `module`.
        seed_help: the help of its `--seed`.
    """

    name: str
    help: str
    module: str
    add: str = "add_arguments"
    run: str = "run"
    seed_help: str = "seed of every random draw (default: 0)"


COMMANDS: tuple[Command, ...] = (
    Command("encode", "message -> LED row colours", "ledcomm.cli", "add_encode_arguments", "run_encode"),
    Command("decode", "LED row colours, a tower crop or a camera image -> message", "ledcomm.cli",
            "add_decode_arguments", "run_decode"),
    Command("render", "generate a dataset (detection images + LED tower crops)", "datasets.cli"),
    Command("train-decoder", "train the CNN LED decoder", "detectors.cli",
            "add_train_decoder_arguments", "run_train_decoder"),
    Command("train-detector", "train the YOLO object detector", "detectors.cli",
            "add_train_detector_arguments", "run_train_detector"),
    Command("train-mirror-filter", "train a filter that drops the detector's mirror images of robots",
            "detectors.cli", "add_train_mirror_filter_arguments", "run_train_mirror_filter"),
    Command("evaluate", "score decoders and detector on a dataset", "detectors.cli",
            "add_evaluate_arguments", "run_evaluate"),
    Command("bench", "signal robustness sweeps, plots, report, channel model", "detectors.bench_cli"),
    Command("run", "one warehouse episode, egoistic vs empathetic (the main job)", "swarm.cli",
            seed_help="seed of every random draw (default: the config file's or scenario's, else 0)"),
    Command("robot", "the robot runtime against the simulator (hardware backends: a later release)", "firmware.cli"),
)


def _load(command: Command, attr: str) -> Callable | None:
    """The function `attr` of the command's module, or None while that package has no CLI yet."""
    try:
        module = importlib.import_module(command.module)
    except ModuleNotFoundError as err:
        if err.name and command.module.startswith(err.name):
            return None
        raise
    return getattr(module, attr, None)


DESCRIPTION = """\
ledcomm: swarm robots that talk with light. Each robot shows its state on an LED tower
(8 rows x 3 RGB LEDs); neighbours read it through a camera (a YOLO detector finds the
tower, a CNN decodes the row colours) and a fuzzy empathy agent decides whether to keep
its own task or help."""

WORKFLOWS = """\
workflows:
  ledcomm run                                              the main job: both policies, 5 robots, camera mode
  ledcomm run --mode channel --robots 10 --duration 600    a fast episode, perception from the channel model
  ledcomm render --out data/mine --images 2000             a dataset: renders, labels, tower crops
  ledcomm train-decoder --data data/mine --out runs/cnn.safetensors
  ledcomm evaluate data/mine --weights runs/cnn.safetensors
  ledcomm bench --out runs/bench --quick                   robustness sweeps, plots, a channel model
  ledcomm encode --signal call_for_help --state a=0.5,n=1,c=1
  ledcomm decode g,y,r,b,g,y,r,m                           (or a tower crop or camera image)

Each command has --help, --seed and --json. User errors print one line and exit 2."""

MAX_SEED = 2**63 - 1
"""Largest `--seed` (numpy takes any integer >= 0, torch's generator one that fits 64 bits)."""


def seed_value(text: str) -> int:
    """`--seed`'s type: an integer in [0, `MAX_SEED`]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be in [0, 2**63 - 1], got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The full `ledcomm` parser with every available subcommand."""
    parser = _Parser(prog="ledcomm", description=DESCRIPTION, epilog=WORKFLOWS,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for command in COMMANDS:
        add = _load(command, command.add)
        if add is None or _load(command, command.run) is None:
            continue
        p = sub.add_parser(command.name, help=command.help, description=command.help,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        p.add_argument("--seed", type=seed_value, default=0, help=command.seed_help)
        p.add_argument("--json", action="store_true", help="print machine-readable JSON on stdout")
        add(p)
        p.set_defaults(_command=command, _parser=p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `ledcomm` console script; returns the exit code."""
    parser = build_parser()
    args, extra = parser.parse_known_args(_frames_as_values(list(sys.argv[1:] if argv is None else argv)))
    if extra:  # named by the command that did not take them, not by `ledcomm`
        getattr(args, "_parser", parser).error(f"unrecognized arguments: {' '.join(extra)}")
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    command: Command = args._command
    try:
        return int(_load(command, command.run)(args) or EXIT_OK)
    except LedcommError as err:
        print(f"ledcomm {command.name}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"ledcomm {command.name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`ledcomm ... | head`): stop quietly, as a SIGPIPE would
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the interpreter's last flush at exit has nowhere to fail now
        return EXIT_SIGPIPE
    except Exception as err:  # a failure inside: say so, keep the traceback for the report
        if isinstance(err, OSError) and err.errno in PATH_ERRNOS:  # no file can have the name the user gave
            print(f"ledcomm {command.name}: error: {err.strerror}: {err.filename}", file=sys.stderr)
            return EXIT_USAGE
        traceback.print_exc()
        print(f"ledcomm {command.name}: internal failure: {type(err).__name__}: {err}", file=sys.stderr)
        return EXIT_FAILURE


def _frames_as_values(argv: list[str]) -> list[str]:
    """`decode -,-,r,...`: a frame whose first row is off would read as an option; mark it a value (`--`)."""
    if argv[:1] != ["decode"] or "--" in argv:
        return argv
    for k, arg in enumerate(argv[1:], start=1):
        if arg.startswith("-") and _ROW_LETTERS.fullmatch(arg):
            return [*argv[:k], *argv[k + 1:], "--", arg]
    return argv


_ROW_LETTERS = re.compile(r"[-rgbycm](,[-rgbycm]){7}|[-rgbycm]{8}", re.IGNORECASE)


def _emit(args: argparse.Namespace, data: dict, text: str) -> None:
    print(json.dumps(data) if args.json else text)


# ---- encode / decode: the protocol commands, pure ledcomm ---------------------------------


def add_encode_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of `ledcomm encode`."""
    state_signals = ", ".join(s.cli_name for s in SignalType if s.carries_state)
    arg_signals = ", ".join(f"{s.cli_name} (0..{s.arg_count - 1})" for s in SignalType if not s.carries_state)
    p.epilog = (f"state signals (take --state): {state_signals}\n"
                f"argument signals (take --arg): {arg_signals}\n\n"
                "example: ledcomm encode --signal call_for_help --state a=0.5,n=1,c=1,f=0.5")
    p.add_argument("--signal", required=True, metavar="NAME", help="signal type, snake_case (listed below)")
    p.add_argument("--state", default=None, metavar="K=V,...",
                   help=f"broadcast state, parameters {','.join(STATE_PARAMS)}, values in [0, 1] on the levels "
                        "0, 0.5, 1; missing parameters are 0")
    p.add_argument("--arg", type=int, default=None, help="integer argument of an argument signal")
    p.add_argument("--quantize", action="store_true", help="round state values to the nearest level instead of "
                                                            "rejecting values off the levels")


def _parse_state(text: str, quantize: bool) -> tuple[float, ...]:
    from ledcomm.message import state_from_mapping

    mapping = {}
    for item in filter(None, (x.strip() for x in text.split(","))):
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise StateError(f"state item {item!r} must look like name=value")
        if key in mapping:
            raise StateError(f"state parameter {key} given twice")
        try:
            mapping[key] = float(value)
        except ValueError:
            raise StateError(f"state {key}={value!r}: not a number") from None
    return state_from_mapping(mapping, default=0.0, quantize=quantize)


def run_encode(args: argparse.Namespace) -> int:
    """`ledcomm encode`: print the row colours of a message."""
    from ledcomm.codec import encode
    from ledcomm.message import Message

    signal = SignalType.from_name(args.signal)
    if signal.carries_state:
        if args.arg is not None:
            raise UsageError(f"{signal.cli_name} carries a state: use --state, not --arg")
        message = Message(signal, _parse_state(args.state or "", args.quantize))
    else:
        if args.state is not None or args.quantize:
            flag = "--state" if args.state is not None else "--quantize"
            raise UsageError(f"{signal.cli_name} carries an argument: use --arg, not {flag}")
        if args.arg is None:
            raise UsageError(f"{signal.cli_name} needs --arg in 0..{signal.arg_count - 1}")
        message = Message(signal, arg=args.arg)
    frame = encode(message)
    data = {"symbols": list(frame.symbols), "colours": frame.colour_names, "letters": frame.letters,
            "message": message.to_json()}
    _emit(args, data, f"{frame.letters}\n{' '.join(frame.colour_names)}\n{message}")
    return EXIT_OK


def add_decode_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of `ledcomm decode`."""
    p.epilog = ("FRAME is 8 row letters r g b y c m (- for off / not visible), top row first, e.g. "
                "r,g,b,y,c,m,r,g; or the path of a tower crop or a camera image (decoded with the shipped "
                "detector and decoder).")
    p.add_argument("frame", metavar="FRAME|IMAGE", help="row letters or an image path")
    p.add_argument("--annotate", type=Path, default=None, metavar="OUT.png",
                   help="for images: write the image with boxes and what was read")
    p.add_argument("--decoder", default="cnn", choices=("cnn", "vgg16", "classical"), help="for images (default cnn)")
    p.add_argument("--weights", type=Path, default=None, help="for images: decoder weights (default: shipped)")
    p.add_argument("--hfov", type=float, default=None, metavar="DEG",
                   help="for camera frames: horizontal field of view (default 60, the robot camera)")
    p.add_argument("--camera-height", type=float, default=None, metavar="M",
                   help="for camera frames: optical centre above the floor, metres (default 0.154, the robot "
                        "camera); floor distances of rats, grain and chargers scale with it")
    p.add_argument("--pitch", type=float, default=None, metavar="DEG",
                   help="for camera frames: camera tilt, positive up (default 0)")


def _exists(path: Path) -> bool:
    """`path.exists()`, False for a name no file can have (too long: many row letters are no path)."""
    try:
        return path.exists()
    except OSError:
        return False


def run_decode(args: argparse.Namespace) -> int:
    """`ledcomm decode`: print the message a frame, crop or camera image shows."""
    path = Path(args.frame)
    if not args.frame.strip():
        raise UsageError("give row letters (e.g. r,g,b,y,c,m,r,g) or the path of an image")
    if path.suffix.lower() in IMAGE_SUFFIXES or _exists(path):
        if path.is_dir():
            raise UsageError(f"{path} is a folder; give row letters or the path of an image")
        if not path.is_file():
            raise UsageError(f"image {path} does not exist")
        from detectors.cli import decode_image

        result = decode_image(path, annotate=args.annotate, decoder=args.decoder, weights=args.weights,
                              hfov_deg=args.hfov, camera_height_m=args.camera_height, pitch_deg=args.pitch)
        if "warning" in result:
            print(f"ledcomm decode: warning: {result['warning']}", file=sys.stderr)
        _emit(args, result, result.get("text", json.dumps(result)))
        return EXIT_OK
    from ledcomm.codec import decode
    from ledcomm.frame import LedFrame

    for option, value in (("--annotate", args.annotate), ("--weights", args.weights), ("--hfov", args.hfov),
                          ("--camera-height", args.camera_height), ("--pitch", args.pitch)):
        if value is not None:
            raise UsageError(f"{option} is for images; {args.frame!r} was read as row letters")
    frame = LedFrame.from_letters(args.frame)
    message = decode(frame)
    data = {"symbols": list(frame.symbols), "letters": frame.letters, "message": message.to_json()}
    _emit(args, data, str(message))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
