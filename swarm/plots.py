"""Figures of an episode: every agent's path with numbered time marks (matplotlib, Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ledcomm.atomic import atomic_path
from swarm.config import ANOMALY_KINDS
from swarm.episode import EpisodeResult


def save_figure(fig, path: Path, **kwargs) -> Path:
    """`fig.savefig` to `path` atomically (a temp file beside it, then renamed), in the format its ending names
    (PNG for a path with none, as `savefig` itself takes it; the temporary name's ending would decide otherwise)."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix[1:].lower() or "png")
    with atomic_path(path, suffix=f".tmp{path.suffix}") as tmp:
        fig.savefig(tmp, **kwargs)
    return path


def plot_trajectories(results: EpisodeResult | Sequence[EpisodeResult], path: str | Path, marks: int = 5) -> Path:
    """Draw robots' (solid) and rats' (dotted) paths over the arena, with `marks` numbered time points.

    One panel per episode, side by side (e.g. egoistic | empathetic on the same seed).
    Zones are dashed rectangles, grain stacks brown discs (red edge when discoloured),
    chargers green squares, catches black crosses. Numbered points show where every agent
    was at evenly spaced times (listed in the legend).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = [results] if isinstance(results, EpisodeResult) else list(results)
    fig, axes = plt.subplots(1, len(results), figsize=(6.4 * len(results), 6.6), dpi=110, squeeze=False)
    for ax, result in zip(axes[0], results, strict=True):
        _panel(ax, result, marks)
    fig.tight_layout()
    out = save_figure(fig, path, bbox_inches="tight")
    plt.close(fig)
    return out


def _panel(ax, result: EpisodeResult, marks: int) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    w = result.world
    tr = result.trajectories
    t = np.asarray(tr.t)
    robots = np.stack(tr.robots) if tr.robots else np.zeros((0, w.config.robots, 3))
    rats = np.stack(tr.rats) if tr.rats and len(tr.rats[0]) else np.zeros((len(t), 0, 2))
    active = np.stack(tr.rat_active) if tr.rat_active and len(tr.rat_active[0]) else np.zeros((len(t), 0), bool)
    W, H = w.config.width_m, w.config.height_m
    ax.add_patch(Rectangle((0, 0), W, H, fill=False, lw=2, ec="black"))
    for z in w.map.zones:
        ax.add_patch(Rectangle((z.x0, z.y0), z.x1 - z.x0, z.y1 - z.y0, fill=False, ls="--", lw=0.8, ec="0.6"))
        ax.text(z.x0 + 0.05, z.y1 - 0.12, f"zone {z.id}", fontsize=7, color="0.5")
    for g, (x, y, r) in enumerate(w.grain):
        bad = w.anomaly[g] >= 0 and ANOMALY_KINDS[w.anomaly[g]] != "false_alarm"
        ax.add_patch(Circle((x, y), r, fc="#c8a165", ec="red" if bad else "#7a5a2a", lw=2 if bad else 1))
    for cx, cy in w.chargers:
        ax.add_patch(Rectangle((cx - 0.08, cy - 0.08), 0.16, 0.16, fc="#6fcf6f", ec="darkgreen"))
    colours = plt.get_cmap("tab10")
    for i in range(robots.shape[1]):
        ax.plot(robots[:, i, 0], robots[:, i, 1], "-", color=colours(i % 10), lw=1.4, label=f"robot {i}")
        ax.plot(robots[0, i, 0], robots[0, i, 1], "o", color=colours(i % 10), ms=5)
    caught = ~w.rat_active  # the final world: which rats ended neutralised
    for j in range(rats.shape[1]):
        live = active[:, j] if active.size else np.ones(len(t), bool)
        end = max(int(np.argmin(live)) if not live.all() else len(t), 1)
        ax.plot(rats[:end, j, 0], rats[:end, j, 1], ":", color="#8b4513", lw=1.6, label="rats" if j == 0 else None)
        if len(t):  # where it started (a path of one sample draws no line)
            ax.plot(rats[0, j, 0], rats[0, j, 1], "o", color="#8b4513", ms=4)
        if caught[j]:
            x, y = w.rat_pos[j]
            ax.plot(x, y, "x", color="black", ms=9, mew=2, label="neutralised" if j == int(np.argmax(caught)) else None)
    if len(t) > 1 and marks > 0:
        idx = np.linspace(0, len(t) - 1, marks + 1).round().astype(int)[1:]
        for k, i in enumerate(idx, start=1):
            for r in range(robots.shape[1]):
                ax.annotate(str(k), robots[i, r, :2], fontsize=8, ha="center", va="center", color="white",
                            bbox={"boxstyle": "circle,pad=0.15", "fc": colours(r % 10), "ec": "none"})
            for j in range(rats.shape[1]):
                if active.size == 0 or active[i, j]:
                    ax.annotate(str(k), rats[i, j], fontsize=7, ha="center", va="center", color="white",
                                bbox={"boxstyle": "circle,pad=0.12", "fc": "#8b4513", "ec": "none"})
        ax.plot([], [], " ", label="marks: " + ", ".join(f"{k}={t[i]:.3g}s" for k, i in enumerate(idx, start=1)))
    m = result.metrics
    goal = f"goal at {m['time_to_goal_s']:.1f} s" if m["goal_reached"] else "goal not reached"
    ax.set_title(f"{m['scenario']}: {m['policy']}, {m['mode']} mode, seed {m['seed']} ({goal})", fontsize=9)
    ax.set_xlim(-0.05, W + 0.05)
    ax.set_ylim(-0.05, H + 0.05)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=4, fontsize=6, framealpha=0.85)
