"""Bench outputs from the stored points: `results.json`, `summary.md`, `channel.json`, and the plots.

Breaking point of a curve: walking away from the sweep's nominal value in each direction,
the value where message success first falls below `BREAK_LEVEL` (0.5), interpolated
linearly between the two points around the crossing (in log space on log axes); None
when it never falls below within the swept range. "Message success" is 1 − message error
rate on true-box crops, and, end to end, the detected-and-read-right share.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from detectors.bench_channel import check_channel, fit_channel
from detectors.bench_metrics import point_metrics
from detectors.bench_store import atomic_write_json, identity_hash
from detectors.bench_sweeps import FACTORS, GRIDS, ScenePoint, SweepEntry
from ledcomm.atomic import atomic_write_text

RESULTS_FORMAT = "ledcomm.bench.results"
RESULTS_VERSION = 1
BREAK_LEVEL = 0.5


def finite(data):
    """Replace NaN and infinities by None, recursively (JSON has no NaN)."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: finite(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [finite(v) for v in data]
    if isinstance(data, np.generic):
        return finite(data.item())
    return data


def breaking_points(values: Sequence[float], success: Sequence[float], nominal: float, log: bool,
                    level: float = BREAK_LEVEL) -> dict:
    """Where a curve first falls below `level` on each side of `nominal`.

    Args:
        values: swept values (any order); success: the curve at them (NaN allowed: skipped).
        nominal: the sweep's centre.
        log: interpolate in log space.
        level: the breaking level.

    Returns:
        `{"below": value | None, "above": value | None, "at_nominal": success there}`:
        `below` for the side of smaller values, `above` for larger ones.
    """
    pts = sorted((float(v), float(s)) for v, s in zip(values, success, strict=True) if not math.isnan(float(s)))
    xs = [v for v, _ in pts]
    ys = [s for _, s in pts]
    out: dict = {"below": None, "above": None, "at_nominal": None}
    if not pts:
        return out
    centre = int(np.argmin([abs(x - nominal) for x in xs]))
    out["at_nominal"] = ys[centre]

    def scale(x: float) -> float:
        return math.log(x) if log and x > 0 else x

    def cross(i: int, j: int) -> float:
        a, b = scale(xs[i]), scale(xs[j])
        t = (ys[i] - level) / (ys[i] - ys[j]) if ys[i] != ys[j] else 0.0
        x = a + t * (b - a)
        return math.exp(x) if log and xs[i] > 0 and xs[j] > 0 else x

    if ys[centre] < level:
        out["below"] = out["above"] = xs[centre]
        return out
    for side, step in (("below", -1), ("above", 1)):
        i = centre
        while 0 <= i + step < len(xs):
            if ys[i + step] < level:
                out[side] = cross(i, i + step)
                break
            i += step
    return out


def _success_curves(sweep: dict, decoders: Sequence[str], end_to_end: bool) -> dict[str, list[float]]:
    curves: dict[str, list[float]] = {}
    for name in decoders:
        curves[name] = [1.0 - p["metrics"]["decoders"][name]["message_error_rate"]["value"] for p in sweep["points"]]
        if end_to_end:
            curves[f"{name}+detector"] = [p["metrics"]["end_to_end"]["decoders"][name]["message_success"]["value"]
                                          for p in sweep["points"]]
    return curves


def build_sweeps(config, entries: Sequence[SweepEntry], docs: Mapping[ScenePoint, dict], decoders: Sequence[str],
                 rng: np.random.Generator) -> dict:
    """Per sweep: its axes and every point with its figures."""
    metrics = {p: point_metrics(d["samples"], decoders, config.end_to_end, rng) for p, d in docs.items()}
    sweeps: dict = {}
    for e in entries:
        if e.sweep not in sweeps:
            if e.sweep in FACTORS:
                f = FACTORS[e.sweep]
                sweeps[e.sweep] = {"kind": "factor", "axes": [f.field], "labels": [f.label], "log": [f.log],
                                   "layout": f.layout, "nominal": f.nominal_value(), "help": f.help, "points": []}
            else:
                g = GRIDS[e.sweep]
                sweeps[e.sweep] = {"kind": "grid", "axes": [g.x, g.y], "labels": [g.x_label, g.y_label],
                                   "log": [g.x_log, g.y_log], "help": g.help, "points": []}
        doc = docs[e.point]
        sweeps[e.sweep]["points"].append({"coords": e.coords, "point": e.point.to_json(), "hash": doc["hash"],
                                          "example": doc.get("example"), "metrics": metrics[e.point]})
    for sweep in sweeps.values():
        if sweep["kind"] != "factor":
            continue
        values = [p["coords"][sweep["axes"][0]] for p in sweep["points"]]
        sweep["breaking_points"] = {
            label: breaking_points(values, curve, sweep["nominal"], sweep["log"][0])
            for label, curve in _success_curves(sweep, decoders, config.end_to_end).items()
        }
    return sweeps


def _fmt(v: float | None, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    return f"{v:.{digits}g}"


def summary_markdown(results: dict) -> str:
    """The report a person reads first: where each decoder breaks down, then the channel check and timing."""
    cfg = results["config"]
    lines = [
        "# LED signal robustness bench",
        "",
        f"Decoders: {', '.join(cfg['decoders'])}; detector: {'yes' if cfg['end_to_end'] else 'no (true boxes)'}; "
        f"{cfg['samples']} samples per point; seed {cfg['seed']}; {'quick' if cfg['quick'] else 'full'} sweeps.",
        "",
        f"## Where reading breaks down (message success < {BREAK_LEVEL:g})",
        "",
        "Each cell: the value below the nominal / above the nominal where success first drops under "
        f"{BREAK_LEVEL:g} (– : holds over the swept range). Success at the nominal point in brackets.",
        "",
    ]
    factor_sweeps = {k: v for k, v in results["sweeps"].items() if v["kind"] == "factor"}
    if factor_sweeps:
        labels = list(next(iter(factor_sweeps.values()))["breaking_points"])
        lines.append("| factor (nominal) | " + " | ".join(labels) + " |")
        lines.append("|---" * (len(labels) + 1) + "|")
        for name, sweep in factor_sweeps.items():
            cells = []
            for label in labels:
                bp = sweep["breaking_points"][label]
                cells.append(f"{_fmt(bp['below'])} / {_fmt(bp['above'])} ({_fmt(bp['at_nominal'], 2)})")
            lines.append(f"| {name} ({_fmt(sweep['nominal'])}) | " + " | ".join(cells) + " |")
        lines.append("")
    refl = results["sweeps"].get("reflection")
    if refl and cfg["end_to_end"]:
        lines += ["Tower detections on the target's mirror image (reflection false positives, per sample with the "
                  "mirror image in view): " + ", ".join(
                      f"reflectance {p['coords']['reflectance']:g}: "
                      f"{_fmt(p['metrics']['end_to_end']['reflection_false_positive_rate']['value'], 2)}"
                      for p in refl["points"]), ""]
    ch = results.get("channel")
    if ch:
        check = ch["check"]
        lines += [
            "## Channel model",
            "",
            f"`channel.json` describes decoder `{ch['decoder']}`"
            f"{' behind the detector' if cfg['end_to_end'] else ' on true boxes'}. Sampling it reproduces the "
            f"measured message error rate inside the 95 % interval at {check['covered_within']} of "
            f"{check['covered_points']} covered points ({'PASS' if check['passed'] else 'FAIL'}); at "
            f"{check['grid_within']} of {check['grid_points']} distance × ambient cells, which test the "
            "independence assumption.",
            "",
        ]
    t = results.get("temporal")
    if t:
        lines += [
            f"## Frames until read ({t['decoder']}, filter k={t['filter_k']}, {t['fps']:g} fps, "
            f"exposure {t['exposure_ms']:g} ms)",
            "",
            "| distance (m) | speed (m/s) | read (filter) | median / p90 frames | p90 s | fps for "
            f"{t['latency_s']:g} s | median / p90 frames without filter |",
            "|---|---|---|---|---|---|---|",
        ]
        for c in t["cells"]:
            f, s = c["filtered"], c["single_frame"]
            lines.append(f"| {c['distance_m']:g} | {c['speed_mps']:g} | {f['read']}/{f['trials']} | "
                         f"{_fmt(f['median_frames'])} / {_fmt(f['p90_frames'])} | {_fmt(f['p90_seconds'])} | "
                         f"{_fmt(f['fps_for_latency'])} | {_fmt(s['median_frames'])} / {_fmt(s['p90_frames'])} |")
        lines.append("")
    tm = results["timing"]
    lines += [
        "## Cost",
        "",
        f"{tm['points']} points ({tm['points_rendered']} rendered by this call, {tm['points_reused']} reused), "
        f"{tm['workers']} worker(s), this call {_fmt(tm['total_seconds'], 4)} s. Rendering and reading cost, "
        f"summed over every point as stored: {_fmt(tm['sum_point_seconds'], 4)} s of one worker, "
        f"{_fmt(tm['mean_point_seconds'])} s per point, {_fmt(tm['mean_sample_seconds'])} s per sample"
        + (f"; temporal sweep {_fmt(t['sum_cell_seconds'], 4)} s of one worker." if t else "."),
        "",
        "Files: `results.json` (every point, every figure, CIs), `channel.json`, `plots/`.",
        "",
    ]
    return "\n".join(lines)


def _mirror_note(detector, detector_sha: str) -> str:
    """" through the mirror-image filter (sha256 ...)" when one stands behind the detector, else ""."""
    if detector is None or detector.mirror is None:
        return ""
    return f" through the mirror-image filter (sha256 {detector_sha.partition('+mirror:')[2][:16]})"


def write_outputs(config, entries: Sequence[SweepEntry], docs: Mapping[ScenePoint, dict], decoders, detector,
                  detector_sha: str, timing: dict, temporal: dict | None) -> tuple[dict, list[Path]]:
    """Compute every figure and write results, summary, channel model and plots into `config.out`."""
    from detectors.bench import generator_versions

    names = [d.name for d in decoders]
    rng = np.random.default_rng(config.seed)
    sweeps = build_sweeps(config, entries, docs, names, rng)
    samples_of = {p: d["samples"] for p, d in docs.items()}
    out = config.out
    files: list[Path] = []
    channel_name = config.channel_name
    sha = next(d.sha256 for d in decoders if d.name == channel_name)
    source = (f"ledcomm bench ({'quick' if config.quick else 'full'}, {config.n_samples} samples/point, seed "
              f"{config.seed}); decoder {channel_name}{f' (weights sha256 {sha[:16]})' if sha else ''}"
              f"{f' behind the detector (sha256 {detector_sha[:16]})' if config.end_to_end else ''}"
              f"{'' if config.detector_imgsz is None else f' at imgsz {config.detector_imgsz}'}"
              f"{_mirror_note(detector, detector_sha)}"
              f"{'' if config.end_to_end else ' on true boxes (no detector: P(detect)=1 in view)'}"
              f"; versions {generator_versions()}")
    model = fit_channel(entries, samples_of, channel_name, config.end_to_end, source)
    files.append(model.save(out / "channel.json"))
    check = check_channel(model, entries, samples_of, channel_name, config.end_to_end,
                          np.random.default_rng(config.seed + 1), draws=config.check_draws)
    results = finite({
        "format": RESULTS_FORMAT,
        "version": RESULTS_VERSION,
        "config": config.to_json(),
        "versions": generator_versions(),
        "decoders": [d.to_json() for d in decoders],
        "detector": {"weights": None if detector is None else str(detector.weights),
                     "mirror_filter": None if detector is None or detector.mirror is None else str(detector.mirror),
                     "imgsz": None if detector is None else detector.imgsz,  # None: the size it was trained at
                     "sha256": detector_sha or None},
        "sweeps": sweeps,
        "channel": {"decoder": channel_name, "file": "channel.json", "check": check.to_json()},
        "temporal": temporal,
        "timing": timing,
        "run_id": identity_hash({"config": config.to_json(), "points": sorted(d["hash"] for d in docs.values())}),
    })
    files.append(atomic_write_json(out / "results.json", results))
    files.append(atomic_write_text(out / "summary.md", summary_markdown(results)))
    from detectors.bench_plots import write_plots

    files.extend(write_plots(results, out))
    return results, files
