"""CLI of the detectors package: `train-decoder`, `train-detector`, `evaluate`, and `decode` on images.

Light at import (argparse only); torch, ultralytics and OpenCV are imported inside each command.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from ledcomm.atomic import check_output_file, output_path
from ledcomm.errors import ConfigError, OutputError
from ledcomm.values import is_real, json_safe

CROP_MAX_ASPECT = 0.6
"""An image at most this wide for its height is read as a tower crop; wider ones as camera frames."""


def _emit(args: argparse.Namespace, data: dict, text: str) -> None:
    print(json.dumps(json_safe(data), allow_nan=False) if getattr(args, "json", False) else text)


def _positive(kind):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not value > 0 or value == math.inf:  # NaN fails the first test
            raise argparse.ArgumentTypeError(f"must be {'' if kind is int else 'a finite number '}> 0, got {text}")
        return value

    return parse


# ---- train-decoder ---------------------------------------------------------------------------


def add_train_decoder_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of `ledcomm train-decoder`."""
    p.epilog = ("A killed run resumes after its last finished epoch when the same command is run again "
                "(the state is kept in .NAME.resume.safetensors beside --out), and ends with the same weights.")
    p.add_argument("--data", type=Path, required=True, nargs="+", metavar="DIR",
                   help="dataset folder(s) (ledcomm render); several are trained on together")
    p.add_argument("--out", type=output_path, required=True, metavar="PATH",
                   help="weights PATH.safetensors (config PATH.json and report PATH.train.json beside it)")
    p.add_argument("--arch", choices=("cnn", "vgg16"), default="cnn", help="network (default cnn)")
    p.add_argument("--epochs", type=_positive(int), default=30, help="most epochs (default 30; early stopping)")
    p.add_argument("--batch-size", type=_positive(int), default=64, help="crops per step (default 64)")
    p.add_argument("--lr", type=_positive(float), default=3e-3, help="peak learning rate (default 3e-3)")
    p.add_argument("--patience", type=_positive(int), default=6, help="early-stopping patience, epochs (default 6)")
    p.add_argument("--width", type=_positive(int), default=16, help="cnn first-stage channels (default 16)")
    p.add_argument("--max-train-crops", type=_positive(int), default=None,
                   help="train on at most this many crops (a reduced budget, e.g. for vgg16)")
    p.add_argument("--no-augment", action="store_true", help="turn augmentation off")
    p.add_argument("--init", type=Path, default=None, metavar="PATH.safetensors",
                   help="warm start from these weights (same arch and crop size; a narrower cnn is first widened to "
                        "--width, computing what it did)")
    p.add_argument("--crops", choices=("dataset", "default", "tapered", "corners"), default="dataset",
                   help="the crops the datasets hold (default; all must be cut the same way), or cut them again "
                        "from the images: 'default' with the default geometry, 'tapered' completing towers cut by "
                        "the frame with an aspect that falls with their width (datasets.crops.TAPERED_GEOMETRY), "
                        "'corners' also completing towers cut at a corner of the frame to their least full size "
                        "(datasets.crops.CORNER_GEOMETRY)")
    p.add_argument("--device", default=None, help="cpu, cuda, ... (default: the GPU when present)")
    p.add_argument("--export", choices=("onnx",), default=None, help="also export ONNX (checked against torch)")
    p.add_argument("--half-onnx", action="store_true",
                   help="store the ONNX weights as float16 (half the size; checked to pick the same rows)")
    p.add_argument("--half-weights", action="store_true",
                   help="store the .safetensors weights as float16 (half the size; the report counts the "
                        "validation rows they read otherwise than float32)")
    p.add_argument("--visibility-weight", type=float, default=0.0, metavar="W",
                   help="weight of an auxiliary training loss: a head on the shared features regresses each "
                        "row's visible share, so the features learn where a row is half hidden (not saved with "
                        "the network; default 0: none)")


def run_train_decoder(args: argparse.Namespace) -> int:
    """`ledcomm train-decoder`."""
    from detectors.train_decoder import TrainConfig, train_decoder

    _half_needs_export(args)
    _distinct_data(args)
    config = TrainConfig(arch=args.arch, epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                         patience=args.patience, width=args.width, augment=not args.no_augment,
                         max_train_crops=args.max_train_crops, seed=args.seed, device=args.device,
                         init=args.init, crops=args.crops, half_weights=args.half_weights,
                         visibility_weight=args.visibility_weight)
    result = train_decoder(args.data, args.out, config, export_onnx=args.export == "onnx", half_onnx=args.half_onnx)
    data = {"weights": str(result.weights), "best_epoch": result.best_epoch, "best": result.best,
            "epochs_run": len(result.history)}
    if result.onnx is not None:
        data["onnx"] = str(result.onnx)
    best = result.best
    messages = best["message_accuracy"]  # None (NaN) where no validation crop shows a whole message
    text = (f"{result.weights}: best epoch {result.best_epoch}/{len(result.history)}, "
            f"val row accuracy {best['row_accuracy']:.4f}, message accuracy "
            + (f"{messages:.4f}" if is_real(messages) else "n/a (no validation crop shows a whole message)"))
    _emit(args, data, text + (f"\nONNX: {data['onnx']}" if "onnx" in data else ""))
    return 0


def _distinct_data(args: argparse.Namespace) -> None:
    seen: set[Path] = set()
    for folder in args.data:
        key = Path(folder).expanduser().resolve()
        if key in seen:
            raise ConfigError(f"--data {folder} given twice (its images would count double)")
        seen.add(key)


def _half_needs_export(args: argparse.Namespace) -> None:
    if args.half_onnx and args.export != "onnx":
        raise ConfigError("--half-onnx stores the ONNX export's weights as float16: give --export onnx with it")


# ---- train-detector --------------------------------------------------------------------------

DETECTOR_EPOCHS = 30
"""`train-detector`'s epochs without --epochs or --hours."""


def add_train_detector_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of `ledcomm train-detector`."""
    p.epilog = ("A killed run resumes from its last epoch when the same command is run again (its folder "
                ".NAME-train/ beside --out is kept until the run finishes); a --hours run fits its epochs "
                "to the whole time budget again, so the run as a whole trains for about the time asked for.")
    p.add_argument("--data", type=Path, required=True, nargs="+", metavar="DIR",
                   help="dataset folder(s) with data.yaml; several are trained on together")
    p.add_argument("--out", type=output_path, required=True, metavar="FILE.pt",
                   help="trained weights (ultralytics .pt)")
    p.add_argument("--imgsz", type=_positive(int), default=320, help="image size, multiple of 32 (default 320)")
    p.add_argument("--epochs", type=_positive(int), default=None, help="epochs (default 30; not with --hours)")
    p.add_argument("--batch", type=_positive(int), default=32, help="batch size (default 32)")
    p.add_argument("--workers", type=int, default=None,
                   help="data-loader processes (default: 2 on a GPU, none on a CPU, where loading in the main "
                        "process is faster on 2 cores)")
    p.add_argument("--patience", type=_positive(int), default=20, help="early-stopping patience (default 20)")
    p.add_argument("--hours", type=_positive(float), default=None,
                   help="train for this many hours instead of --epochs (the schedule fits the time)")
    p.add_argument("--device", default=None, help="cpu, 0, ... (default: the GPU when present)")
    p.add_argument("--threads", type=_positive(int), default=None,
                   help="torch threads when training on the CPU (default: every core; ultralytics alone takes "
                        "one fewer)")
    p.add_argument("--export", choices=("onnx",), default=None, help="also export ONNX (checked against torch)")
    p.add_argument("--half-onnx", action="store_true", help="store the ONNX weights as float16 (half the size)")
    p.add_argument("--init", type=Path, default=None, metavar="FILE.pt",
                   help="continue from the weights of an earlier train-detector run (a second stage)")


def run_train_detector(args: argparse.Namespace) -> int:
    """`ledcomm train-detector`."""
    from detectors.detector import export_detector_onnx, train_detector

    _half_needs_export(args)
    _distinct_data(args)
    if args.workers is not None and args.workers < 0:
        raise ConfigError(f"--workers must be >= 0, got {args.workers}")
    if args.hours is not None and args.epochs is not None:
        raise ConfigError("--epochs and --hours: give one (a --hours run fits its epochs to the time)")
    epochs = DETECTOR_EPOCHS if args.epochs is None else args.epochs
    out = train_detector(args.data, args.out, imgsz=args.imgsz, epochs=epochs, batch=args.batch,
                         seed=args.seed, workers=args.workers, device=args.device, patience=args.patience,
                         time_hours=args.hours, init=args.init, threads=args.threads)
    data = {"weights": str(out)}
    if args.export == "onnx":
        data["onnx"] = str(export_detector_onnx(out, imgsz=args.imgsz, half_weights=args.half_onnx))
    _emit(args, data, "\n".join(f"{k}: {v}" for k, v in data.items()))
    return 0


# ---- evaluate ----------------------------------------------------------------------------------


# ---- train-mirror-filter --------------------------------------------------------------------


def add_train_mirror_filter_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of `ledcomm train-mirror-filter`."""
    p.epilog = ("Learns from the detector's own robot and led_tower boxes in the renders, each labelled real or "
                "mirror image from their ground truth (renders with glossy walls are needed: the hard preset). "
                "Score it with `ledcomm evaluate DATA --mirror-filter PATH`.")
    p.add_argument("--data", type=Path, required=True, nargs="+", metavar="DIR",
                   help="dataset folder(s) (ledcomm render), both splits used")
    p.add_argument("--out", type=output_path, required=True, metavar="PATH.safetensors",
                   help="filter weights (config PATH.json beside them)")
    p.add_argument("--detector-weights", type=Path, default=None, help="detector .pt or .onnx (default: shipped)")
    p.add_argument("--epochs", type=_positive(int), default=12, help="epochs (default 12)")
    p.add_argument("--tau", type=float, default=0.5,
                   help="drop boxes whose mirror-image probability is at least this (default 0.5; the shipped "
                        "filter's 0.35 was chosen on validation renders for its detector: choose again for another)")
    p.add_argument("--export", choices=("onnx",), default=None,
                   help="also export ONNX beside the weights (checked against torch; ONNX Runtime, no torch)")


def run_train_mirror_filter(args: argparse.Namespace) -> int:
    """`ledcomm train-mirror-filter`."""
    from datasets.manifest import verify_dataset
    from detectors.mirror_filter import MirrorFilterConfig, train_mirror_filter, training_boxes
    from detectors.shipped import load_default_detector

    _distinct_data(args)
    config = MirrorFilterConfig(tau=args.tau)
    check_output_file(args.out, "filter weights", (".safetensors",))  # --export onnx writes the .onnx beside it
    for folder in args.data:
        verify_dataset(folder)  # each a finished dataset as its card lists it, before the long part
    detector = load_default_detector(args.detector_weights, mirror_filter=None)  # it learns the detector's own boxes
    x, y = training_boxes(detector, args.data, config, progress=True)
    mirror, losses = train_mirror_filter(x, y, config, epochs=args.epochs, seed=args.seed)
    out = mirror.save(args.out)
    data = {"weights": str(out), "boxes": int(len(y)), "mirror_images": int(y.sum()), "losses": losses}
    text = (f"{out}: {len(y)} boxes ({int(y.sum())} mirror images), loss {losses[0]:.3f} -> "
            f"{losses[-1]:.3f} over {len(losses)} epochs")
    if args.export == "onnx":
        from detectors.mirror_filter import export_mirror_onnx

        data["onnx"] = str(export_mirror_onnx(out))
        text += f"\nONNX: {data['onnx']}"
    _emit(args, data, text)
    return 0


def add_evaluate_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of `ledcomm evaluate`."""
    from detectors.led_decoder import MIN_ROW_CONFIDENCE

    p.add_argument("data", type=Path, metavar="DATA_DIR", help="dataset folder (ledcomm render)")
    p.add_argument("--decoder", choices=("cnn", "vgg16", "classical"), default="cnn", help="decoder (default cnn)")
    p.add_argument("--weights", type=Path, default=None, help="decoder weights (default: shipped)")
    p.add_argument("--detector-weights", type=Path, default=None, help="detector .pt or .onnx (default: shipped)")
    p.add_argument("--split", choices=("all", "train", "val"), default="all", help="which split (default all)")
    p.add_argument("--no-detector", action="store_true", help="score the decoder only")
    p.add_argument("--imgsz", type=int, default=None, metavar="PX",
                   help="the detector's input size, a multiple of 32 (default: the size its weights were trained "
                        "at, 320 for the shipped ones); a larger one finds more small objects and takes longer")
    add_mirror_filter_arguments(p, "they are scored", "--detector-weights")
    p.add_argument("--min-row-confidence", type=float, default=None, metavar="P",
                   help="rows read with less confidence count as not visible when messages are decoded, "
                        "unless alone in their frame "
                        f"(default {MIN_ROW_CONFIDENCE}, as the perception pipeline; 0 keeps every row)")


def add_detector_imgsz_argument(parser: argparse.ArgumentParser, who: str) -> None:
    """`--detector-imgsz PX`, the camera detector's input size (`ledcomm run` and `ledcomm robot`)."""
    parser.add_argument("--detector-imgsz", type=int, default=None, metavar="PX",
                        help=f"{who}: the detector's input size, a multiple of 32 (default: the size its weights "
                             "were trained at, 320 for the shipped ones); larger finds more small objects, slower")


def add_mirror_filter_arguments(p: argparse.ArgumentParser, use: str, detector_flag: str) -> None:
    """`--mirror-filter PATH` / `--no-mirror-filter` (exclusive); `mirror_filter_choice` reads them.

    `use` ends "the detector's robot and tower boxes pass it before ..."; `detector_flag` names the
    option that gives other detector weights (no filter stands behind those unless named).
    """
    mirror = p.add_mutually_exclusive_group()
    mirror.add_argument("--mirror-filter", default=None, metavar="PATH",
                        help=f"the mirror-image filter (.safetensors or .onnx) the detector's robot and tower boxes "
                             f"pass before {use} (default: the shipped one behind the shipped detector, none "
                             f"behind {detector_flag}; ledcomm train-mirror-filter trains one)")
    mirror.add_argument("--no-mirror-filter", action="store_true",
                        help="the detector's boxes as they come, mirror images of robots included")


def mirror_filter_choice(args: argparse.Namespace) -> str | None:
    """The filter `add_mirror_filter_arguments` chose, as `detectors.shipped.load_default_detector` takes it."""
    from detectors.shipped import SHIPPED

    if getattr(args, "no_mirror_filter", False):
        return None
    return getattr(args, "mirror_filter", None) or SHIPPED


def _pct(x) -> str:
    return "n/a" if x is None or x != x else f"{100 * x:.2f} %"


def _bin_label(b: dict) -> str:
    lo, hi = b["height_px"]
    return f"{lo:.0f}+" if hi is None else f"{lo:.0f}-{hi:.0f}"


def _breakdown_lines(b: dict) -> list[str]:
    e = b["errors"]
    lines = [
        f"  wrong rows {e['rows']}: colour read as another {e['colour_as_other_colour']} "
        f"({e['of_which_a_neighbours_colour']} of them a neighbouring row's), colour read as not visible "
        f"{e['colour_as_not_visible']}, not visible read as a colour {e['not_visible_as_colour']}",
        "  by row visibility: " + "; ".join(
            f"{lo:.1f}-{hi:.1f} {v['errors']}/{v['rows']}" for v in b["by_visibility"] for lo, hi in [v["visibility"]]
        ),
    ]
    if "by_cut" in b:
        lines.append("  by frame-edge cut: " + "; ".join(
            f"{name.replace('_', ' ')} {v['errors']}/{v['rows']} rows ({v['crops']} crops)"
            for name, v in b["by_cut"].items()
        ))
    return lines


def run_evaluate(args: argparse.Namespace) -> int:
    """`ledcomm evaluate`."""
    from detectors.evaluate import evaluate

    if args.no_detector and (args.detector_weights is not None or args.mirror_filter is not None
                             or args.imgsz is not None):
        raise ConfigError("--no-detector scores the decoder only: drop --detector-weights / --mirror-filter / --imgsz")
    mirror = mirror_filter_choice(args)
    result = evaluate(args.data, decoder=args.decoder, weights=args.weights, detector_weights=args.detector_weights,
                      split=args.split, seed=args.seed, with_detector=not args.no_detector, progress=True,
                      min_row_confidence=args.min_row_confidence, mirror_filter=mirror, detector_imgsz=args.imgsz)
    d = result["decoder"]["details"]
    lines = [
        f"decoder {args.decoder} on {d['crops']} scored crops (tower >= {d['min_height_px']:.0f} px):",
        f"  row accuracy          {_pct(d['row_accuracy']['value'])}  CI95 "
        f"[{_pct(d['row_accuracy']['ci95'][0])}, {_pct(d['row_accuracy']['ci95'][1])}]",
        f"  message accuracy      {_pct(d['message_accuracy']['value'])}  CI95 "
        f"[{_pct(d['message_accuracy']['ci95'][0])}, {_pct(d['message_accuracy']['ci95'][1])}]"
        f"  over {d['valid_message_crops']} crops showing a whole valid message",
        f"  undetected errors     {_pct(d['undetected_error_rate']['value'])}  CI95 "
        f"[{_pct(d['undetected_error_rate']['ci95'][0])}, {_pct(d['undetected_error_rate']['ci95'][1])}]",
        f"  wrong message passing the check, per scored crop "
        f"{_pct(d['wrong_message_passing_check_per_crop']['value'])}; "
        f"{d['valid_message_partly_hidden_crops']} more crops show a valid message only in part "
        "(not scored as messages)",
        "  size bins (tower px): " + "; ".join(
            f"{_bin_label(b)} rows {_pct(b['row_accuracy']['value'])} (n={b['crops']})"
            for b in result["decoder"]["size_bins"]
        ),
        *_breakdown_lines(result["decoder"]["error_breakdown"]),
    ]
    if "detector" in result:
        det = result["detector"]
        rf = det["reflection_fp"]
        lines += [
            f"detector on {det['images']} images at imgsz {det['imgsz']}: mAP50 {det['map50']:.3f}  per class "
            + ", ".join(f"{k} {'n/a' if v is None else f'{v:.3f}'}" for k, v in det["per_class_ap50"].items()),
            f"  reflection false positives {_pct(rf['value'])}  CI95 [{_pct(rf['ci95'][0])}, {_pct(rf['ci95'][1])}]"
            f"  ({rf['fooled']} of {rf['n']} reflected robots)"
            + ("" if det["mirror_filter"] is None else
               f"; boxes through the mirror filter (tau {det['mirror_filter']['tau']})"),
        ]
    _emit(args, result, "\n".join(lines))
    return 0


# ---- decode on images --------------------------------------------------------------------------


def decode_image(path: Path, annotate: Path | None = None, decoder: str = "cnn", weights: Path | None = None,
                 detector_weights: Path | None = None, hfov_deg: float | None = None,
                 camera_height_m: float | None = None, pitch_deg: float | None = None) -> dict:
    """Read an image — a tower crop or a whole camera frame — and say what it shows.

    A tall narrow image (width ≤ 0.6 × height) is a tower crop and goes to the decoder
    alone; anything else is a camera frame and goes through the full `Perception`.

    Args:
        path: PNG / JPEG file.
        annotate: write an annotated PNG here (RGB), or None.
        decoder: `cnn`, `vgg16` or `classical`.
        weights: decoder weights (default: shipped).
        detector_weights: detector weights for camera frames (default: shipped).
        hfov_deg, camera_height_m, pitch_deg: the camera that took a frame (default: the
            robot camera, `detectors.perception.CameraModel`); bearings use the field of
            view, floor distances of rats, grain and chargers the height and pitch.

    Returns:
        JSON-ready dict: `kind` (`crop` or `frame`), `towers` (per tower: `box`, `letters`,
        `symbols`, `row_confidence`, `message` or null, `error` or null), `objects` (frames:
        rats, grain, chargers, robots without a tower), and `text` (one human line per tower).

    Raises:
        ImageError: the file is not a readable RGB image.
    """
    from datasets.io import encode_png, read_png
    from detectors.annotate import annotate_crop, annotate_frame
    from detectors.shipped import load_decoder
    from detectors.types import ImageError
    from ledcomm.codec import decode
    from ledcomm.errors import DecodeError

    path = Path(path)
    if annotate is not None:
        check_output_file(annotate, "--annotate", (".png",))
        if Path(annotate).exists() and Path(annotate).samefile(path):
            raise OutputError(f"--annotate {annotate} is the image being decoded; give another file")
    try:
        image = read_png(path)
    except OSError as err:  # its message names the file and, where it can, why
        raise ImageError(str(err) if str(path) in str(err) else f"{path}: not a readable image") from None
    h, w = image.shape[:2]
    grey = bool((image[..., 0] == image[..., 1]).all() and (image[..., 1] == image[..., 2]).all())
    dec = load_decoder(decoder, weights)
    if w <= CROP_MAX_ASPECT * h:
        from ledcomm.frame import LedFrame

        out = dec.decode(image)
        frame = LedFrame(tuple(int(s) for s in out.read()[0]))  # unsure rows read as not visible, as in Perception
        try:
            message, error = decode(frame), None
        except DecodeError as err:
            message, error = None, str(err)
        tower = {"box": None, "letters": frame.letters, "symbols": list(frame.symbols),
                 "row_confidence": [float(v) for v in out.row_confidence[0]],
                 "message": None if message is None else message.to_json(), "error": error}
        result = {"kind": "crop", "towers": [tower], "objects": [],
                  "text": f"{frame.letters}  {message if message is not None else 'decode failed: ' + error}"}
        if annotate is not None:
            picture = annotate_crop(image, frame, str(message) if message is not None else f"failed: {error}")
    else:
        from detectors.detector import MIN_FRAME_PX
        from detectors.perception import CameraModel, Perception

        if min(h, w) < MIN_FRAME_PX:  # a camera frame (not a tall crop): said before the detector loads
            raise ImageError(f"{path}: {w}x{h} is too small for a camera frame (at least {MIN_FRAME_PX} px each "
                             "way) and too wide for a tower crop")
        given = {"hfov_deg": hfov_deg, "mount_height_m": camera_height_m, "pitch_deg": pitch_deg}
        camera = CameraModel(width=w, height=h, **{k: v for k, v in given.items() if v is not None})
        perception = Perception(detector=detector_weights, decoder=dec, camera=camera)
        observations = perception.perceive(image)[0]
        towers, objects, text = [], [], []
        for ob in observations:
            if ob.kind == "robot" and ob.frame is not None:
                towers.append({"box": list(ob.box), "letters": ob.frame.letters, "symbols": list(ob.frame.symbols),
                               "row_confidence": list(ob.row_confidence or ()),
                               "message": None if ob.message is None else ob.message.to_json(),
                               "error": ob.decode_error, "bearing_rad": ob.bearing_rad, "distance_m": ob.distance_m,
                               "confidence": ob.confidence})
                text.append(f"robot at {ob.distance_m:.2f} m, bearing {ob.bearing_rad:+.2f} rad: {ob.frame.letters}  "
                            + (str(ob.message) if ob.message is not None else f"decode failed: {ob.decode_error}"))
            else:
                objects.append({"kind": ob.kind, "box": None if ob.box is None else list(ob.box),
                                "bearing_rad": ob.bearing_rad, "distance_m": ob.distance_m,
                                "confidence": ob.confidence, "error": ob.decode_error})
                text.append(f"{ob.kind} at {ob.distance_m:.2f} m, bearing {ob.bearing_rad:+.2f} rad"
                            + (f" ({ob.decode_error})" if ob.decode_error else ""))
        result = {"kind": "frame", "towers": towers, "objects": objects,
                  "text": "\n".join(text) if text else "nothing detected"}
        if annotate is not None:
            picture = annotate_frame(image, observations)
    if annotate is not None:
        from datasets.io import atomic_write_bytes

        annotate = Path(annotate)
        atomic_write_bytes(annotate, encode_png(picture))
        result["annotated"] = str(annotate)
    if grey:
        result["warning"] = f"{path} is a grey image: LED colours cannot be told apart in it"
    return result

