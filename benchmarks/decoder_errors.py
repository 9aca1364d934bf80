"""Why the decoder reads rows wrong: each wrong row of the scored crops put down to one cause.

The decoder reads a dataset's labelled tower crops as `benchmarks/decoder_compare.py` does (cut the way
it was trained; scored crops: tower >= 24 px), so the row accuracy is the one it reports. Every image
with a scored crop is then rendered again from the dataset's own config and seed (`render_sample`,
`sample_seed`) to measure what the labels do not store, per row: the lit share of its light towards the
camera (`TowerState.lit_fraction`: under 0.5 the label reads not visible), what hides the part that is
hidden (the frame edge, another robot's tower, a robot body, rat, grain stack, charger, anything else,
the tower's own robot: the label's `row_visibility` computed again with that occluder's pixels taken out
of the depth buffer, so the shares add up with the label's to 1), and, for towers the frame cuts, how
far the crop completion (`complete_clipped_box` with the decoder's geometry) puts each row from where
it really is (`tower_view` of the unclipped tower), in row pitches.

Reported per dataset: row accuracy; rows and errors by visible share (< 30 %, 30–70 %, >= 70 %) and
errors by what mainly hides the row; rows of uncut towers that show a colour fully visible and lit;
rows of towers cut by the left or right edge only at 45–55 % visible (the label's line); the cause
table (each wrong row gets the first cause that fits, in the order of `CAUSES`; counts and shares
over the errors outside the 30–70 % band and over all); rows that show a colour, are at least half
visible and have a dead LED facing the camera, by lit share; rows of frame-cut towers by how far the
completion misplaces them; the true aspect (width / height) of towers cut by the left or right edge
only, and by the top or bottom only, against the one the completion assumes.

The evaluation sets were rendered before the renderer fix that made an image independent of what its
process rendered before, so a few images re-render a pixel or so off (8 of 3,322 nominal, 4 of 3,524
hard); their labels do not change. The script compares the re-rendered labels (rows and visible
shares), not pixels, and reports how many crops differ (0 expected); the stored labels are used.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/decoder_errors.py \\
        --data data/eval_nominal_big data/eval_hard_big --out benchmarks/results/decoder_errors.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from itertools import pairwise
from pathlib import Path

import numpy as np
from cli_checks import check_datasets, check_weights, reports_errors  # beside the script

BANDS = (("<30 %", 0.0, 0.3), ("30-70 %", 0.3, 0.7), (">=70 %", 0.7, 1.01))
"""Visible-share bands [low, high) the errors are split by; the middle one is where the label turns."""

HIDERS = ("frame", "robot", "tower", "rat", "grain", "charger", "other", "own")
"""What hides a row's hidden part: the frame edge, another robot's body, another robot's LED tower, a rat,
a grain stack, a charger, anything else (walls), the tower's own robot. A row's main hider is the largest;
ties go to the first."""
FRAME, ROBOT, TOWER, RAT, GRAIN, CHARGER, OTHER, OWN = range(len(HIDERS))

CAUSES = (
    ("dead_leds_some", "dead LEDs: shown colour, >= half visible, lit share in (0, 0.5), labelled not visible"),
    ("dead_leds_all", "dead LEDs: shown colour, >= half visible, all facing LEDs dead"),
    ("band_frame", "30-70 % visible, hidden mainly by the frame edge"),
    ("band_object", "30-70 % visible, hidden mainly by an object"),
    ("cut_misplaced", "tower cut by the frame, row >= 0.5 pitch from where the completion puts it"),
    ("low_tower", "< 30 % visible, hidden mainly behind another robot's tower"),
    ("low_frame", "< 30 % visible, hidden mainly by the frame edge"),
    ("low_other", "< 30 % visible, hidden mainly by another occluder"),
    ("cut_placed", "tower cut by the frame, row well placed"),
    ("off_read_colour", "row off, read as a colour"),
    ("colour_read_nv", "visible colour read as not visible"),
    ("colour_confusion", "visible colour read as another colour"),
)
"""Causes of a wrong row, first match wins (`causes`)."""

LIT_EDGES = (0.0, 1e-9, 0.1, 0.2, 0.3, 0.4, 0.45, 0.5, 0.55, 0.6, 0.7, 0.8, 0.9, 1.0)
"""Lit-share bins [low, high) of the dead-LED rows; the first holds exactly 0 (all facing LEDs dead)."""

SHIFT_EDGES = (0.0, 0.1, 0.25, 0.5, 1.0, float("inf"))
"""Bins of |where the completion puts a row - where it is|, row pitches."""

MISPLACED_PITCH = 0.5
"""A cut tower's row this many pitches or more from where the completion puts it counts as misplaced."""


def _hider_map(world, render) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) body id and `HIDERS` index of what each pixel shows (OWN is set per tower)."""
    from sim_render.classes import CHARGER as CHARGER_CLASS
    from sim_render.classes import GRAIN as GRAIN_CLASS
    from sim_render.classes import RAT as RAT_CLASS
    from sim_render.classes import ROBOT as ROBOT_CLASS

    body, link = render.seg & 0xFFFFFF, render.seg >> 24  # seg = body | (link + 1) << 24; LED rows: links 0..7
    ids, inverse = np.unique(body, return_inverse=True)
    cls = np.array([world.classes.get(int(b), -1) for b in ids])[inverse.reshape(body.shape)]
    hider = np.full(body.shape, OTHER, np.int64)
    for c, h in ((ROBOT_CLASS, ROBOT), (RAT_CLASS, RAT), (GRAIN_CLASS, GRAIN), (CHARGER_CLASS, CHARGER)):
        hider[cls == c] = h
    hider[(cls == ROBOT_CLASS) & (link >= 1) & (link <= 8)] = TOWER
    return body, hider


def _hidden_shares(state, camera, depth: np.ndarray, body: np.ndarray, hider: np.ndarray,
                   visible: np.ndarray) -> np.ndarray:
    """(8, len(HIDERS)) share of each row's camera-facing surface each hider hides (`row_visibility` weights)."""
    from sim_render.towers import row_visibility

    out = np.zeros((8, len(HIDERS)))
    if visible.min() >= 1.0:
        return out
    out[:, FRAME] = 1.0 - row_visibility(state, camera, np.full_like(depth, np.inf))
    hider = np.where(body == state.body, OWN, hider)
    for h in np.unique(hider):
        out[:, h] = row_visibility(state, camera, np.where(hider == h, np.inf, depth)) - visible
    return out


def rerender_facts(folder: Path, records: list[dict], scored: np.ndarray, geometry) -> dict:
    """Per-row facts of the scored crops from the dataset's images rendered again (NaN for other crops).

    Returns:
        lit: (N, 8) lit share. hidden: (N, 8, len(HIDERS)) hidden shares. shift: (N, 8) where the
        completion puts each row minus where it is, row pitches. full_box: (N, 4) the unclipped tower box.
        images, label_mismatches: images rendered, scored crops whose labels came out otherwise.
    """
    from tqdm import tqdm

    from datasets.crops import complete_clipped_box
    from datasets.manifest import frame_size, load_manifest
    from datasets.seeds import sample_seed
    from datasets.writer import cropped_towers
    from sim_render.config import RenderConfig
    from sim_render.sample import render_sample, shared_world
    from sim_render.towers import tower_view

    spec = load_manifest(folder)["spec"]
    config = RenderConfig.from_dict(spec["config"])
    width, height = frame_size(folder)
    world, kept = shared_world(config), {}
    annotate = world.annotate

    def keep_render(render):  # render_sample annotates its render once: keep it for the depth and seg buffers
        kept["render"] = render
        return annotate(render)

    world.annotate = keep_render
    n = len(records)
    facts = {"lit": np.full((n, 8), np.nan), "hidden": np.full((n, 8, len(HIDERS)), np.nan),
             "shift": np.full((n, 8), np.nan), "full_box": np.full((n, 4), np.nan)}
    by_image: dict[str, list[int]] = {}
    for i in np.flatnonzero(scored):
        by_image.setdefault(records[i]["image"], []).append(int(i))
    mismatches = 0
    try:
        for image, crops in tqdm(sorted(by_image.items()), desc=folder.name, unit="image", file=sys.stderr):
            sample = render_sample(sample_seed(spec["seed"], int(Path(image).stem)), config)
            render = kept["render"]
            towers = cropped_towers(sample)
            states = {s.index: s for s in render.towers}
            body, hider = _hider_map(world, render)
            for i in crops:
                r = records[i]
                label = towers[r["tower"]]
                if label.robot_index != r["robot_index"]:
                    raise RuntimeError(f"{folder}/{image}: tower {r['tower']} is another robot when rendered again")
                mismatches += int(list(label.rows) != list(r["rows"])
                                  or not np.allclose(label.row_visibility, r["row_visibility"], atol=1e-6))
                state = states[label.robot_index]
                visible = np.asarray(label.row_visibility)
                facts["lit"][i] = state.lit_fraction(render.camera.position)
                facts["hidden"][i] = _hidden_shares(state, render.camera, render.depth, body, hider, visible)
                full = tower_view(state, render.camera).box
                done = complete_clipped_box(r["box"], width, height, geometry)
                centres = (np.arange(8) + 0.5) / 8  # of the band's height, top row first
                placed, actual = done[1] + centres * (done[3] - done[1]), full[1] + centres * (full[3] - full[1])
                facts["shift"][i] = (placed - actual) / ((full[3] - full[1]) / 8)
                facts["full_box"][i] = full
    finally:
        del world.annotate  # the class's method again
    facts.update(images=len(by_image), label_mismatches=mismatches)
    return facts


def causes(pred: np.ndarray, truth: np.ndarray, frame: np.ndarray, visible: np.ndarray, lit: np.ndarray,
           main: np.ndarray, cut: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """(N, 8) index into `CAUSES` of each row (meaningful where the row is read wrong).

    Args:
        pred, truth, frame: (N, 8) read, labelled and shown symbols. visible, lit: (N, 8) shares.
        main: (N, 8) main hider (`HIDERS`; -1 when nothing hides the row). cut: (N,) some frame edge cuts
        the tower. shift: (N, 8) |completion's row place - true place|, pitches.
    """
    from ledcomm.palette import NOT_VISIBLE

    shown, labelled_nv, cut = frame != NOT_VISIBLE, truth == NOT_VISIBLE, cut[:, None]
    dead = shown & (visible >= 0.5) & labelled_nv
    band, low = (visible >= 0.3) & (visible < 0.7), visible < 0.3
    checks = {
        "dead_leds_some": dead & (lit > 0) & (lit < 0.5), "dead_leds_all": dead & (lit == 0),
        "band_frame": band & (main == FRAME), "band_object": band, "cut_misplaced": cut & (shift >= MISPLACED_PITCH),
        "low_tower": low & (main == TOWER), "low_frame": low & (main == FRAME), "low_other": low,
        "cut_placed": cut, "off_read_colour": labelled_nv & ~shown, "colour_read_nv": pred == NOT_VISIBLE,
        "colour_confusion": np.ones_like(shown),
    }
    return np.select([checks[name] for name, _ in CAUSES], list(range(len(CAUSES))))


def _spread(values) -> dict:
    """Count, median and 10-90 % range of `values`."""
    v = np.asarray(values, float)
    if not len(v):
        return {"n": 0, "median": None, "q10_q90": None}
    return {"n": len(v), "median": float(np.median(v)), "q10_q90": [float(np.quantile(v, q)) for q in (0.1, 0.9)]}


def analyse(folder: Path, decoder) -> dict:
    """The figures of the module docstring for one dataset."""
    from datasets.manifest import frame_size
    from datasets.records import crop_records
    from detectors.evaluate import load_split_crops
    from detectors.scoring import SCORED_MIN_HEIGHT_PX
    from ledcomm.palette import NOT_VISIBLE

    crops = load_split_crops(folder, "all", decoder.geometry)
    records = [r for s in ("train", "val") for r in crop_records(folder, s)]
    if [r["crop"] for r in records] != crops.names:
        raise RuntimeError(f"{folder}: crop records and crops are in different orders")
    pred, truth, visible = decoder.decode(crops.images).symbols, crops.rows, crops.visibility
    scored = crops.heights_px >= SCORED_MIN_HEIGHT_PX
    facts = rerender_facts(folder, records, scored, decoder.geometry)
    frame = np.array([r["frame"] for r in records], np.int64).reshape(-1, 8)
    rows = np.broadcast_to(scored[:, None], truth.shape)
    wrong = rows & (pred != truth)
    lit, shift, hidden = facts["lit"], np.abs(facts["shift"]), np.nan_to_num(facts["hidden"])
    main = np.where(hidden.sum(axis=-1) > 1e-9, hidden.argmax(axis=-1), -1)
    cut = crops.cut.any(axis=1)
    cause = causes(pred, truth, frame, visible, lit, main, cut, shift)
    band = (visible >= 0.3) & (visible < 0.7)

    def tally(mask: np.ndarray, **more: np.ndarray) -> dict:
        out = {"rows": int(mask.sum()), "errors": int((wrong & mask).sum())}
        return out | {k: int((wrong & mask & m).sum()) for k, m in more.items()}

    errors, outside = int(wrong.sum()), int((wrong & ~band).sum())
    out = {"data": str(folder), "scored_crops": int(scored.sum()), "scored_rows": int(rows.sum()), "errors": errors,
           "row_accuracy": 1.0 - errors / int(rows.sum()), "images_rendered": facts["images"],
           "crops_relabelled_otherwise": facts["label_mismatches"]}
    out["by_visibility"] = [{"band": name, **tally(rows & (visible >= lo) & (visible < hi), mainly_frame=main == FRAME)}
                            for name, lo, hi in BANDS]
    out["errors_by_main_hider"] = {"nothing": int((wrong & (main < 0)).sum())}
    out["errors_by_main_hider"] |= {h: int((wrong & (main == k)).sum()) for k, h in enumerate(HIDERS)}
    out["causes"] = []
    for k, (name, text) in enumerate(CAUSES):
        a, b = int((wrong & ~band & (cause == k)).sum()), int((wrong & (cause == k)).sum())
        out["causes"].append({"cause": name, "description": text,
                              "outside_band": {"errors": a, "share": a / max(outside, 1)},
                              "all": {"errors": b, "share": b / max(errors, 1)}})
    dead = rows & (frame != NOT_VISIBLE) & (visible >= 0.5) & (lit < 1.0)
    out["dead_leds"] = {**tally(dead), "labelled_not_visible": tally(dead & (lit < 0.5)), "by_lit_share": [
        {"lit": [lo, hi], **tally(dead & (lit >= lo) & (lit < hi))} for lo, hi in pairwise(LIT_EDGES)]}
    in_view = rows & cut[:, None] & (visible > 0)
    out["registration"] = {**tally(in_view), "misplaced": tally(in_view & (shift >= MISPLACED_PITCH)), "by_shift": [
        {"pitches": [lo, None if np.isinf(hi) else hi],
         **tally(in_view & (shift >= lo) & (shift < hi), outside_band=~band)} for lo, hi in pairwise(SHIFT_EDGES)]}
    top, bottom, left, right = crops.cut.T
    frame_height = frame_size(folder)[1]
    box, full = np.array([r["box"] for r in records], float), facts["full_box"]
    true_aspect = (full[:, 2] - full[:, 0]) / (full[:, 3] - full[:, 1])
    side, end = scored & (left ^ right) & ~top & ~bottom, scored & (top ^ bottom) & ~left & ~right
    out["clean"] = tally(rows & ~cut[:, None] & (frame != NOT_VISIBLE) & (visible >= 0.999) & (lit >= 0.999))
    out["side_cut_at_the_line"] = tally(rows & side[:, None] & (visible >= 0.45) & (visible < 0.55))
    g = decoder.geometry
    out["aspect"] = {
        "cut_left_right": {"true": _spread(true_aspect[side]), "completion": _spread(
            [g.tower_width(h, frame_height) / h for h in box[side, 3] - box[side, 1]])},
        "cut_top_bottom": {"true": _spread(true_aspect[end]), "completion": _spread(
            [w / g.tower_height(w, frame_height) for w in box[end, 2] - box[end, 0]])},
        "uncut": {"true": _spread(true_aspect[scored & ~cut])}}
    return out


def _lit_bin(lo: float, hi: float) -> str:
    return "0" if hi <= LIT_EDGES[1] else f"(0,{hi:g})" if lo <= LIT_EDGES[1] else f"[{lo:g},{hi:g})"


def print_report(r: dict) -> None:
    """One dataset's figures as plain-text tables."""
    print(f"\n{r['data']}: {r['scored_crops']} scored crops, {r['scored_rows']} rows, {r['errors']} wrong: "
          f"row accuracy {100 * r['row_accuracy']:.2f} % ({r['images_rendered']} images rendered again, "
          f"{r['crops_relabelled_otherwise']} crops labelled otherwise)")
    print(f"  {'visible':10s} {'rows':>7s} {'errors':>7s} {'accuracy':>9s} {'errors mainly frame':>20s}")
    for b in r["by_visibility"]:
        acc = 100 * (1 - b["errors"] / max(b["rows"], 1))
        print(f"  {b['band']:10s} {b['rows']:7d} {b['errors']:7d} {acc:8.2f}% {b['mainly_frame']:20d}")
    n = max(r["errors"], 1)
    print("  errors by main hider: " + ", ".join(
        f"{k} {v} ({100 * v / n:.1f} %)" for k, v in r["errors_by_main_hider"].items() if v))
    print(f"  {'cause of a wrong row (first match)':84s} {'outside 30-70 %':>16s} {'all errors':>16s}")
    for c in r["causes"]:
        a, b = c["outside_band"], c["all"]
        print(f"  {c['description']:84s} {a['errors']:6d} {100 * a['share']:6.1f} %"
              f" {b['errors']:6d} {100 * b['share']:6.1f} %")
    print(f"  {'total':84s} {sum(c['outside_band']['errors'] for c in r['causes']):6d} {'':8s}"
          f" {sum(c['all']['errors'] for c in r['causes']):6d}")
    d, nv = r["dead_leds"], r["dead_leds"]["labelled_not_visible"]
    print(f"  rows showing a colour, >= half visible, with a facing LED dead: {d['rows']} rows, {d['errors']} wrong; "
          f"lit share < 0.5 (labelled not visible): {nv['rows']} rows, {nv['errors']} wrong")
    print("    by lit share (wrong/rows): " + "  ".join(
        f"{_lit_bin(*b['lit'])} {b['errors']}/{b['rows']}" for b in d["by_lit_share"]))
    c, e = r["clean"], r["side_cut_at_the_line"]
    print(f"  uncut towers, rows showing a colour fully visible and lit: {c['rows']} rows, {c['errors']} wrong; "
          f"towers cut by the left or right edge only, rows 45-55 % visible: {e['rows']} rows, {e['errors']} wrong")
    g, m = r["registration"], r["registration"]["misplaced"]
    print(f"  frame-cut towers, rows partly in view: {g['rows']} rows, {g['errors']} wrong; >= {MISPLACED_PITCH} pitch "
          f"from where the completion puts them: {m['rows']} rows, {m['errors']} wrong")
    for b in g["by_shift"]:
        lo, hi = b["pitches"]
        span = f"{lo:g}-{hi:g}" if hi is not None else f">={lo:g}"
        print(f"    {span:8s} pitch: {b['rows']:6d} rows {b['errors']:5d} wrong "
              f"({100 * b['errors'] / max(b['rows'], 1):4.1f} %), {b['outside_band']} of them outside 30-70 %")
    for name, a in r["aspect"].items():
        t = a["true"]
        line = f"  aspect w/h, {name:15s} {t['n']:5d} towers: true median {t['median']:.3f}"
        line += f" (10-90 % {t['q10_q90'][0]:.3f}-{t['q10_q90'][1]:.3f})"
        if "completion" in a:
            line += f", the completion's {a['completion']['median']:.3f}"
        print(line)


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from detectors.shipped import CNN_WEIGHTS
    from ledcomm.atomic import atomic_write_text, check_output_file, output_path

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, nargs="+", required=True, metavar="DIR", help="labelled dataset folders")
    p.add_argument("--weights", type=Path, default=CNN_WEIGHTS, help="decoder .safetensors (default: the shipped cnn)")
    p.add_argument("--out", type=output_path, default=Path("benchmarks/results/decoder_errors.json"),
                   help="JSON figures")
    args = p.parse_args(argv)
    import torch

    from detectors.network_decoder import TorchDecoder

    check_datasets(args.data, "--data", holding="crops")  # everything before the work, not after it
    check_weights(args.weights, "--weights")
    check_output_file(args.out, "--out", (".json",))
    torch.set_num_threads(1)
    start = time.perf_counter()
    decoder = TorchDecoder.load(args.weights)
    result = {"weights": str(args.weights), "datasets": []}
    for folder in args.data:
        result["datasets"].append(analyse(folder, decoder))
        print_report(result["datasets"][-1])
    result["seconds"] = time.perf_counter() - start
    atomic_write_text(args.out, json.dumps(result, indent=1) + "\n")
    print(f"\nwrote {args.out} ({result['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
