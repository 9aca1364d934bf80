"""Bench plots from the `results.json` document (matplotlib, Agg backend, PNG).

`plots/factor_<name>.png`: one per factor, every decoder, 95 % bands: message error rate,
row symbol error rate, undetected-error rate (true-box crops) and end-to-end success with
the detection recall. `plots/heatmap_<grid>.png`: message success over a two-factor grid.
`plots/temporal.png`: P(read within n frames). `plots/examples.png`: true-box crops at the
nominal point and around each factor's breaking point. `plots/overview.png`: message
success per factor in small multiples (the README figure).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

COLOURS = {"cnn": "tab:blue", "vgg16": "tab:purple", "classical": "tab:orange"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    import io

    from ledcomm.atomic import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    _plt().close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def _series(points: list[dict], getter) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v, lo, hi = [], [], []
    for p in points:
        r = getter(p["metrics"])
        v.append(np.nan if r["value"] is None else r["value"])
        lo.append(r["ci95"][0])
        hi.append(r["ci95"][1])
    return np.array(v, float), np.array(lo, float), np.array(hi, float)


def _band(ax, x, series, colour, label, style="-"):
    v, lo, hi = series
    ax.plot(x, v, style, color=colour, marker="o", ms=3, label=label)
    ax.fill_between(x, lo, hi, color=colour, alpha=0.15, lw=0)


def _log_axis(ax, x: np.ndarray) -> None:
    """Log x axis ticked at the swept values (at most 7 of them), plain number labels."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullLocator

    ax.set_xscale("log")
    ticks = np.unique(x)
    if len(ticks) > 7:
        ticks = ticks[np.linspace(0, len(ticks) - 1, 7).round().astype(int)]
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_locator(NullLocator())


def _x(sweep: dict) -> np.ndarray:
    axis = sweep["axes"][0]
    return np.array([p["coords"][axis] for p in sweep["points"]], float)


def _decoders(results: dict) -> list[str]:
    return [d["name"] for d in results["decoders"]]


def plot_factor(results: dict, name: str, path: Path) -> Path:
    """The four-panel curve plot of one factor."""
    plt = _plt()
    sweep = results["sweeps"][name]
    x = _x(sweep)
    order = np.argsort(x)
    pts = [sweep["points"][i] for i in order]
    x = x[order]
    e2e = results["config"]["end_to_end"]
    fig, axes = plt.subplots(1, 4 if e2e else 3, figsize=(15 if e2e else 11.5, 3.4), sharex=True,
                             layout="constrained")
    panels = [("message error rate", "message_error_rate"), ("row symbol error rate", "row_error_rate"),
              ("undetected-error rate", "undetected_error_rate")]
    for ax, (title, key) in zip(axes, panels, strict=False):
        for d in _decoders(results):
            _band(ax, x, _series(pts, lambda m, d=d, key=key: m["decoders"][d][key]), COLOURS.get(d, "k"), d)
        ax.set_title(title + " (true box)", fontsize=9)
        ax.set_ylim(-0.02, 1.02)
    if e2e:
        ax = axes[3]
        for d in _decoders(results):
            _band(ax, x, _series(pts, lambda m, d=d: m["end_to_end"]["decoders"][d]["message_success"]),
                  COLOURS.get(d, "k"), f"{d} success")
        _band(ax, x, _series(pts, lambda m: m["end_to_end"]["detection_recall"]), "tab:green", "tower recall", "--")
        if any(p["metrics"]["end_to_end"]["reflection_false_positive_rate"]["n"] for p in pts):
            _band(ax, x, _series(pts, lambda m: m["end_to_end"]["reflection_false_positive_rate"]), "tab:red",
                  "tower detected on the mirror image", ":")
        ax.set_title("end to end (detector + decoder)", fontsize=9)
        ax.set_ylim(-0.02, 1.02)
    for ax in axes:
        ax.set_xlabel(sweep["labels"][0], fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        if sweep["log"][0] and (x > 0).all():
            _log_axis(ax, x)
        ax.axvline(sweep["nominal"], color="0.6", lw=0.8, ls=":")
    axes[0].legend(fontsize=7)
    axes[-1].legend(fontsize=7)
    fig.suptitle(f"{name}: {sweep['help']} (n={results['config']['samples']} per point, 95 % CI)", fontsize=10)
    return _save(fig, path)


def plot_heatmap(results: dict, name: str, path: Path) -> Path:
    """Message success over a two-factor grid, one panel per decoder (end to end when the detector ran)."""
    plt = _plt()
    sweep = results["sweeps"][name]
    ax_x, ax_y = sweep["axes"]
    xs = sorted({p["coords"][ax_x] for p in sweep["points"]})
    ys = sorted({p["coords"][ax_y] for p in sweep["points"]})
    e2e = results["config"]["end_to_end"]
    decs = _decoders(results)
    fig, axes = plt.subplots(1, len(decs), figsize=(4.2 * len(decs), 3.4), squeeze=False, layout="constrained")
    for ax, d in zip(axes[0], decs, strict=True):
        grid = np.full((len(ys), len(xs)), np.nan)
        for p in sweep["points"]:
            m = p["metrics"]
            if e2e:
                v = m["end_to_end"]["decoders"][d]["message_success"]["value"]
            else:
                err = m["decoders"][d]["message_error_rate"]["value"]
                v = None if err is None else 1.0 - err
            grid[ys.index(p["coords"][ax_y]), xs.index(p["coords"][ax_x])] = np.nan if v is None else v
        im = ax.imshow(grid, origin="lower", vmin=0, vmax=1, cmap="viridis", aspect="auto")
        for (i, j), v in np.ndenumerate(grid):
            if not np.isnan(v):
                ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=7, color="w" if v < 0.6 else "k")
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], fontsize=7)
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys], fontsize=7)
        ax.set_xlabel(sweep["labels"][0], fontsize=8)
        ax.set_ylabel(sweep["labels"][1], fontsize=8)
        ax.set_title(f"{d}{' + detector' if e2e else ''}: message success", fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.85)
    return _save(fig, path)


def plot_temporal(temporal: dict, path: Path) -> Path:
    """P(read within n frames) per distance, one panel per speed, filter solid, single frame dashed."""
    plt = _plt()
    speeds = sorted({c["speed_mps"] for c in temporal["cells"]})
    distances = sorted({c["distance_m"] for c in temporal["cells"]})
    cmap = plt.get_cmap("plasma")
    fig, axes = plt.subplots(1, len(speeds), figsize=(4.2 * len(speeds), 3.4), squeeze=False, sharey=True,
                             layout="constrained")
    n = np.arange(1, temporal["max_frames"] + 1)
    for ax, v in zip(axes[0], speeds, strict=True):
        for k, d in enumerate(distances):
            cell = next(c for c in temporal["cells"] if c["speed_mps"] == v and c["distance_m"] == d)
            colour = cmap(k / max(1, len(distances) - 1) * 0.85)
            ax.step(n, cell["filtered"]["p_read_within"], where="post", color=colour, label=f"{d:g} m")
            ax.step(n, cell["single_frame"]["p_read_within"], where="post", color=colour, ls="--", alpha=0.6)
        ax.set_title(f"relative speed {v:g} m/s", fontsize=9)
        ax.set_xlabel(f"frames (at {temporal['fps']:g} fps: x {1000 / temporal['fps']:.0f} ms)", fontsize=8)
        ax.grid(alpha=0.3)
        ax.set_ylim(-0.02, 1.02)
    axes[0][0].set_ylabel("P(message read)", fontsize=8)
    axes[0][0].legend(fontsize=7, title="distance", title_fontsize=7)
    fig.suptitle(f"frames until read: {temporal['decoder']}, vote over {temporal['filter_k']} frames (solid) vs one "
                 "frame (dashed)", fontsize=10)
    return _save(fig, path)


def _breaking_index(sweep: dict, label: str) -> list[int]:
    """Indices (in value order) of the nominal point and of the first failing point on each side."""
    x = _x(sweep)
    order = list(np.argsort(x))
    bp = sweep["breaking_points"][label]
    picks = [int(np.argmin(np.abs(x - sweep["nominal"])))]
    for side in ("below", "above"):
        v = bp[side]
        if v is None:
            continue
        cand = [i for i in order if (x[i] <= v if side == "below" else x[i] >= v)]
        if cand:
            picks.append(cand[-1] if side == "below" else cand[0])
    return list(dict.fromkeys(picks))


def plot_examples(results: dict, out: Path, path: Path) -> Path | None:
    """True-box crops at each factor's nominal point and just past its breaking points."""
    import cv2

    plt = _plt()
    label = results["channel"]["decoder"]
    rows = []
    for name, sweep in results["sweeps"].items():
        if sweep["kind"] != "factor" or label not in sweep["breaking_points"]:
            continue
        for i in _breaking_index(sweep, label):
            p = sweep["points"][i]
            if p["example"] and (out / p["example"]).is_file():
                img = cv2.imread(str(out / p["example"]))[:, :, ::-1]
                v = p["coords"][sweep["axes"][0]]
                err = p["metrics"]["decoders"][label]["message_error_rate"]["value"]
                rows.append((f"{name} = {v:g}\n{label} success {1 - err:.2f}" if err is not None else name, img))
    if not rows:
        return None
    cols = 4
    nrow = math.ceil(len(rows) / cols)
    fig, axes = plt.subplots(nrow, cols, figsize=(cols * 3.0, nrow * 1.9), squeeze=False, layout="constrained")
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (title, img) in zip(axes.ravel(), rows, strict=False):
        ax.imshow(img, interpolation="nearest")
        ax.set_title(title, fontsize=7)
    fig.suptitle("example true-box crops: nominal and just past the breaking points", fontsize=10)
    return _save(fig, path)


def plot_overview(results: dict, path: Path) -> Path | None:
    """Message success per factor, all decoders, small multiples (end to end dashed)."""
    plt = _plt()
    factors = [k for k, v in results["sweeps"].items() if v["kind"] == "factor"]
    if not factors:
        return None
    cols = min(5, len(factors))
    nrow = math.ceil(len(factors) / cols)
    fig, axes = plt.subplots(nrow, cols, figsize=(cols * 3.1, nrow * 2.6), squeeze=False, sharey=True,
                             layout="constrained")
    for ax in axes.ravel()[len(factors):]:
        ax.axis("off")
    e2e = results["config"]["end_to_end"]
    for ax, name in zip(axes.ravel(), factors, strict=False):
        sweep = results["sweeps"][name]
        x = _x(sweep)
        order = np.argsort(x)
        pts = [sweep["points"][i] for i in order]
        for d in _decoders(results):
            v, lo, hi = _series(pts, lambda m, d=d: m["decoders"][d]["message_error_rate"])
            _band(ax, x[order], (1 - v, 1 - hi, 1 - lo), COLOURS.get(d, "k"), d)
            if e2e:
                s = _series(pts, lambda m, d=d: m["end_to_end"]["decoders"][d]["message_success"])
                ax.plot(x[order], s[0], "--", color=COLOURS.get(d, "k"), lw=1, label=f"{d} + detector")
        if sweep["log"][0] and (x > 0).all():
            _log_axis(ax, x)
        ax.axvline(sweep["nominal"], color="0.6", lw=0.8, ls=":")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(sweep["labels"][0], fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.set_ylim(-0.02, 1.02)
    for row in axes:
        row[0].set_ylabel("message success", fontsize=8)
    axes.ravel()[0].legend(fontsize=6)
    fig.suptitle(f"LED message success under one factor at a time (n={results['config']['samples']} per point, "
                 "95 % CI; dotted: nominal)", fontsize=10)
    return _save(fig, path)


def write_plots(results: dict, out: Path) -> list[Path]:
    """Every plot of a bench run into `out/plots/`; returns the paths written."""
    plots = Path(out) / "plots"
    files: list[Path] = []
    for name, sweep in results["sweeps"].items():
        if sweep["kind"] == "factor":
            files.append(plot_factor(results, name, plots / f"factor_{name}.png"))
        else:
            files.append(plot_heatmap(results, name, plots / f"heatmap_{name}.png"))
    temporal_png, examples_png, overview_png = BENCH_PLOTS
    if results.get("temporal"):
        files.append(plot_temporal(results["temporal"], plots / temporal_png))
    for fn, fname in ((lambda p: plot_examples(results, Path(out), p), examples_png),
                      (lambda p: plot_overview(results, p), overview_png)):
        path = fn(plots / fname)
        if path is not None:
            files.append(path)
    written = {f.name for f in files}
    for old in plots.glob("*.png"):  # a bench plot of an earlier run of other settings would pass for this run's
        if old.name not in written and (old.name.startswith(("factor_", "heatmap_")) or old.name in BENCH_PLOTS):
            old.unlink()
    return files


BENCH_PLOTS = ("temporal.png", "examples.png", "overview.png")
"""The plots of `write_plots` besides the per-sweep `factor_*` / `heatmap_*` ones."""
