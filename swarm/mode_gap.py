"""How far `channel` (and `oracle`) episodes differ from `camera` episodes on the same seeds.

DESIGN.md makes this gap a reported figure: channel mode stands in for the cameras when
statistics need many episodes, so its results are only as good as their agreement with
camera mode. `episode_figures` turns one episode's metrics into the compared figures;
`paired_gaps` pairs episodes of two modes by (seed, policy) and gives each figure's mean
in both modes and the mean paired difference with a bootstrap interval over the pairs.

Read rates are per tower in view (a lit tower that passes the geometric visibility test,
or any tower a camera decoded): read right, misread (decoded to another message), failed
the check, missed (not found). Rats spotted is per rat in view (`swarm.sightings`; None in
episodes stored before it was counted). Time to goal is censored at the episode's duration when
the goal was not reached.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from detectors.scoring import bootstrap_interval
from swarm.sightings import SightingCounts

FIGURES: tuple[str, ...] = (
    "goal_reached", "time_to_goal_s", "grain_lost", "battery_depletions", "read_rate", "misread_rate",
    "undecoded_rate", "missed_rate", "rats_spotted", "rats_unmatched", "empathetic_decisions", "egoistic_decisions",
)
"""The compared figures, in report order."""

LABELS = {
    "goal_reached": "goal reached (share)", "time_to_goal_s": "time to goal (s, censored)", "grain_lost": "grain lost",
    "battery_depletions": "battery depletions", "read_rate": "read right (per tower in view)",
    "misread_rate": "misread (per tower in view)", "undecoded_rate": "failed the check (per tower in view)",
    "missed_rate": "missed (per tower in view)", "rats_spotted": "rats spotted (per rat in view)",
    "rats_unmatched": "rat detections matching no rat in view", "empathetic_decisions": "empathetic decisions",
    "egoistic_decisions": "egoistic decisions",
}

_READS = {"read_rate": "messages_read", "misread_rate": "messages_misread",
          "undecoded_rate": "messages_undecoded", "missed_rate": "towers_missed"}


def episode_figures(metrics: dict) -> dict[str, float | None]:
    """The compared figures of one episode (`swarm.report` metrics); a read rate is None with no tower in view."""
    towers = sum(metrics[k] for k in _READS.values())
    t = metrics["time_to_goal_s"]
    out: dict[str, float | None] = {
        "goal_reached": float(metrics["goal_reached"]),
        "time_to_goal_s": float(metrics["duration_s"] if t is None else t),
        "grain_lost": float(metrics["grain_lost"]),
        "battery_depletions": float(metrics["battery_depletions"]),
        "empathetic_decisions": float(metrics["decisions"]["empathetic"]),
        "egoistic_decisions": float(metrics["decisions"]["egoistic"]),
    }
    for name, key in _READS.items():
        out[name] = metrics[key] / towers if towers else None
    rats = metrics.get("rat_sightings")
    counts = SightingCounts.from_json(rats) if rats else None
    out["rats_spotted"] = None if counts is None else counts.rate()
    out["rats_unmatched"] = None if counts is None else float(counts.unmatched)
    return out


def figures_by_mode(runs: Sequence[dict]) -> dict[str, dict[tuple, dict]]:
    """`episode_figures` of every episode, by mode and (seed, policy).

    Raises:
        ValueError: a (seed, policy) appears twice in one mode.
    """
    out: dict[str, dict[tuple, dict]] = {}
    for m in runs:
        eps = out.setdefault(m["mode"], {})
        key = (m["seed"], m["policy"])
        if key in eps:
            raise ValueError(f"{m['mode']} mode has two episodes for seed {key[0]}, policy {key[1]}")
        eps[key] = episode_figures(m)
    return out


def _pairs(by_mode: dict[str, dict[tuple, dict]], base: str, mode: str, name: str) -> np.ndarray:
    """(K, 2) float: `name` of `base` and `mode` for every (seed, policy) both ran and both have a value for."""
    a, b = by_mode.get(base, {}), by_mode.get(mode, {})
    pairs = [(a[k][name], b[k][name]) for k in sorted(set(a) & set(b))]
    return np.array([p for p in pairs if None not in p], dtype=np.float64).reshape(-1, 2)


def paired_gaps(runs: Sequence[dict], mode: str, base: str = "camera", rng: np.random.Generator | None = None,
                n_boot: int = 2000) -> dict[str, dict]:
    """Per figure: both modes' means over the paired episodes and `mode` − `base` with a 95 % bootstrap CI.

    Args:
        runs: episode metrics of several modes; episodes pair up by (seed, policy).
        mode, base: the two modes compared.
        rng: draws the bootstrap resamples (default: seeded with 0, so the report is reproducible).

    Returns:
        {figure: {"pairs", base, mode, "difference", "ci95"}}; a figure with no pair has
        None for its values.

    Raises:
        ValueError: a (seed, policy) appears twice in one mode.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    by_mode = figures_by_mode(runs)
    out = {}
    for name in FIGURES:
        pairs = _pairs(by_mode, base, mode, name)
        if not len(pairs):
            out[name] = {"pairs": 0, base: None, mode: None, "difference": None, "ci95": None}
            continue
        diff = pairs[:, 1] - pairs[:, 0]
        lo, hi = bootstrap_interval(diff[:, None], rng, n_boot=n_boot)
        out[name] = {"pairs": len(pairs), base: float(pairs[:, 0].mean()), mode: float(pairs[:, 1].mean()),
                     "difference": float(diff.mean()), "ci95": [lo, hi]}
    return out


def policy_effects(runs: Sequence[dict], figures: Sequence[str] = ("time_to_goal_s", "grain_lost"),
                   rng: np.random.Generator | None = None, n_boot: int = 2000) -> dict[str, dict[str, dict]]:
    """Per mode and figure: empathetic − egoistic on the same seed, mean and 95 % bootstrap CI over seeds.

    What a study with a fast mode wants to carry over to camera mode is the policies'
    difference more than either policy's absolute figures.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    out: dict[str, dict[str, dict]] = {}
    for mode, eps in figures_by_mode(runs).items():
        seeds = sorted({s for s, p in eps if p == "empathetic"} & {s for s, p in eps if p == "egoistic"})
        out[mode] = {}
        for name in figures:
            diff = np.array([eps[(s, "empathetic")][name] - eps[(s, "egoistic")][name] for s in seeds])
            if not len(diff):
                out[mode][name] = {"seeds": 0, "difference": None, "ci95": None}
                continue
            lo, hi = bootstrap_interval(diff[:, None], rng, n_boot=n_boot)
            out[mode][name] = {"seeds": len(diff), "difference": float(diff.mean()), "ci95": [lo, hi]}
    return out


def gap_table(gaps: dict[str, dict], mode: str, base: str = "camera") -> str:
    """A plain-text table of `paired_gaps`."""
    head = ("figure", "pairs", base, mode, f"{mode} - {base}", "95 % CI")
    rows = [head]
    for name, g in gaps.items():
        if g["difference"] is None:
            rows.append((name, "0", "-", "-", "-", "-"))
            continue
        lo, hi = g["ci95"]
        rows.append((name, str(g["pairs"]), f"{g[base]:.3f}", f"{g[mode]:.3f}", f"{g['difference']:+.3f}",
                     f"[{lo:+.3f}, {hi:+.3f}]"))
    widths = [max(len(r[c]) for r in rows) for c in range(len(head))]
    lines = ["  ".join(v.ljust(widths[c]) for c, v in enumerate(r)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def plot_gaps(runs: Sequence[dict], path, modes: Sequence[str] = ("channel", "oracle"), base: str = "camera",
              figures: Sequence[str] = ("time_to_goal_s", "grain_lost", "read_rate", "misread_rate",
                                        "empathetic_decisions")):
    """One panel per figure: each episode pair as a point, `base` on x and the other modes on y, with y = x."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from swarm.plots import save_figure

    fig, axes = plt.subplots(1, len(figures), figsize=(3.2 * len(figures), 3.4))
    axes = np.atleast_1d(axes)
    by_mode = figures_by_mode(runs)
    for ax, name in zip(axes, figures, strict=True):
        lo, hi = np.inf, -np.inf
        for mode, marker in zip(modes, ("o", "s", "^"), strict=False):
            pts = _pairs(by_mode, base, mode, name)
            if len(pts):
                ax.scatter(pts[:, 0], pts[:, 1], marker=marker, alpha=0.7, label=mode)
                lo, hi = min(lo, pts.min()), max(hi, pts.max())
        if np.isfinite(lo):
            pad = 0.05 * (hi - lo or 1.0)
            ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="grey", lw=0.8, ls="--")
        ax.set_title(LABELS[name], fontsize=9)
        ax.set_xlabel(base, fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("other mode", fontsize=8)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"the same seeds in {' / '.join(modes)} vs {base} mode (one point per seed and policy)", fontsize=9)
    fig.tight_layout()
    out = save_figure(fig, path, dpi=110)
    plt.close(fig)
    return out
