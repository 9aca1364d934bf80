"""Tests for swarm/mode_gap.py: channel / oracle episodes paired with camera episodes on the same seeds."""

import numpy as np
import pytest

from swarm.config import EpisodeConfig, with_overrides
from swarm.episode import run_episode
from swarm.mode_gap import FIGURES, episode_figures, gap_table, paired_gaps, plot_gaps, policy_effects


def metrics(mode, seed, policy="empathetic", t=20.0, read=8, misread=1, undecoded=1, missed=0, **kw):
    return {"mode": mode, "seed": seed, "policy": policy, "goal_reached": t is not None, "time_to_goal_s": t,
            "duration_s": 60.0, "grain_lost": 0.1, "battery_depletions": 0, "messages_read": read,
            "messages_misread": misread, "messages_undecoded": undecoded, "towers_missed": missed,
            "decisions": {"egoistic": 1, "empathetic": 2}, **kw}


def test_figures_are_per_tower_in_view_and_censor_the_time():
    f = episode_figures(metrics("camera", 0, t=None, read=6, misread=1, undecoded=1, missed=2))
    assert f["time_to_goal_s"] == 60.0 and f["goal_reached"] == 0.0
    assert (f["read_rate"], f["misread_rate"], f["undecoded_rate"], f["missed_rate"]) == (0.6, 0.1, 0.1, 0.2)
    nothing = episode_figures(metrics("camera", 0, read=0, misread=0, undecoded=0))
    assert nothing["read_rate"] is None and set(nothing) == set(FIGURES)


def test_pairs_by_seed_and_policy():
    runs = [metrics("camera", s, t=20.0 + s) for s in range(4)]
    runs += [metrics("channel", s, t=18.0 + s, read=7, misread=2) for s in range(4)]
    runs.append(metrics("channel", 9, t=1.0))  # no camera episode to pair with: left out
    g = paired_gaps(runs, "channel")
    t = g["time_to_goal_s"]
    assert t["pairs"] == 4 and t["camera"] == pytest.approx(21.5) and t["channel"] == pytest.approx(19.5)
    assert t["difference"] == pytest.approx(-2.0) and t["ci95"] == pytest.approx([-2.0, -2.0])
    assert g["misread_rate"]["difference"] == pytest.approx(0.1)
    table = gap_table(g, "channel")
    assert "time_to_goal_s" in table and "-2.000" in table
    with pytest.raises(ValueError, match="two episodes for seed 0"):
        paired_gaps(runs + [metrics("camera", 0)], "channel")


def test_real_episodes_channel_vs_oracle(tmp_path):
    runs = [run_episode(with_overrides(EpisodeConfig(policy="empathetic"), mode=mode, seed=seed, duration_s=20.0,
                                       robots=3, rats=1)).metrics
            for mode in ("oracle", "channel") for seed in (0, 1)]
    g = paired_gaps(runs, "channel", base="oracle", rng=np.random.default_rng(1))
    assert g["read_rate"]["pairs"] == 2 and g["read_rate"]["oracle"] == 1.0  # the oracle reads every tower right
    assert g["read_rate"]["channel"] < 1.0 and g["read_rate"]["difference"] < 0  # the channel model does not
    lo, hi = g["read_rate"]["ci95"]
    assert lo <= g["read_rate"]["difference"] <= hi
    out = plot_gaps(runs, tmp_path / "gap.png", modes=("channel",), base="oracle")
    assert out.stat().st_size > 10_000


def test_policy_effects_pair_the_policies_on_each_seed():
    runs = [metrics("channel", s, "egoistic", t=10.0 + s) for s in range(3)]
    runs += [metrics("channel", s, "empathetic", t=13.0 + s) for s in range(3)]
    runs.append(metrics("channel", 7, "empathetic", t=99.0))  # no egoistic episode on seed 7: left out
    e = policy_effects(runs)["channel"]["time_to_goal_s"]
    assert e["seeds"] == 3 and e["difference"] == pytest.approx(3.0) and e["ci95"] == pytest.approx([3.0, 3.0])
