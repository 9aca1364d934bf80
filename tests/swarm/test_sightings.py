"""Tests for swarm/sightings.py (the rat sightings table) and how channel and camera mode use and count it."""

import argparse
import json
import math

import numpy as np
import pytest

from detectors.types import Observation
from ledcomm.channel import default_model
from ledcomm.errors import ConfigError
from ledcomm.message import Message, SignalType
from swarm.camera import MATCH_RAD, spot_rats
from swarm.cli import add_arguments
from swarm.config import EpisodeConfig, Placement, WorldConfig
from swarm.episode import run_episode
from swarm.sensing import GeometricPerception, ReadStats
from swarm.sightings import EDGES_M, RatSightings, SightingCounts, main
from swarm.world import World2D

MSG = Message(SignalType.PATROLLING, (0.0,) * 8 + (1.0,))


def world(robots, rats):
    cfg = WorldConfig(robots=len(robots), rats=len(rats), chargers=0,
                      placement=Placement(robots=robots, rats=rats, grain=(), battery=(1.0,) * len(robots)))
    return World2D(cfg, np.random.default_rng(0))


ANY = (0.0, 180.0)  # one bearing bin


class TestCounts:
    def test_add_bins_by_distance_and_bearing_and_leaves_out_far_rats(self):
        c = SightingCounts((0.0, 1.0, 2.0), (0.0, 10.0, 30.0))
        c.add([(0, 0, 0.5, 0.0, 0.5), (0, 1, 0.7, -0.25, None), (0, 2, 1.5, 0.3, 1.5), (1, 0, 1.5, 0.9, 1.5),
               (1, 1, 2.5, 0.0, 2.5)], unmatched=3)
        assert c.in_view.tolist() == [[1, 1], [0, 2]] and c.spotted.tolist() == [[1, 0], [0, 2]]
        assert c.unmatched == 3 and c.rate() == pytest.approx(3 / 4)  # 0.9 rad lies past 30°: the last bin
        assert SightingCounts().rate() is None

    def test_total_adds_documents_and_refuses_other_bins(self):
        a, b = SightingCounts((0.0, 1.0), ANY), SightingCounts((0.0, 1.0), ANY)
        a.add([(0, 0, 0.5, 0.0, 0.5)], 1)
        b.add([(0, 0, 0.5, 0.0, None), (0, 1, 0.2, 0.0, 0.2)])
        t = SightingCounts.total([a.to_json(), b.to_json()])
        assert t.in_view.tolist() == [[3]] and t.spotted.tolist() == [[2]] and t.unmatched == 1
        with pytest.raises(ConfigError, match="different bins"):
            SightingCounts.total([a.to_json(), SightingCounts((0.0, 2.0), ANY).to_json()])

    def test_frame_pairs_give_the_persistence(self):
        c = SightingCounts((0.0, 1.0), ANY)
        frames = [[True, False], [True, False], [True, True], [False, True], [False, True], [False, True]]
        for hits in frames:  # rat 0 of robot 0 and rat 0 of robot 1, every frame
            c.add([(r, 0, 0.5, 0.0, 0.5 if h else None) for r, h in enumerate(hits)])
        c.add([])  # a frame without the rats: the next pair is not a transition
        c.add([(0, 0, 0.5, 0.0, 0.5)])
        n11, n10, n01, n00 = c.transitions[0].tolist()
        assert (n11, n10, n01, n00) == (5, 1, 1, 3)
        assert c.persistence() == pytest.approx(5 / 6 - 1 / 4)
        assert SightingCounts().persistence() == 0.0

    def test_distance_estimates_give_ratio_and_spread_per_bin(self):
        c = SightingCounts((0.0, 1.0, 2.0), ANY)
        for est in (0.4, 0.5, 0.4, 0.5, 0.4, 0.5, 0.4, 0.5, 0.4, 0.5):  # 10 spotted at 0.5 m
            c.add([(0, 0, 0.5, 0.0, est), (0, 1, 1.5, 0.0, 1.5)])
        c.add([(0, 0, 0.5, 0.0, None)])  # missed: no estimate
        ratio, sd = c.distance_error()
        assert ratio[0] == pytest.approx(math.sqrt(0.8 * 1.0)) and sd[0] == pytest.approx(math.log(1.25) / 2)
        assert ratio[1] == pytest.approx(1.0) and sd[1] == pytest.approx(0.0)
        few = SightingCounts((0.0, 1.0), ANY)
        few.add([(0, 0, 0.5, 0.0, 0.25)])
        assert few.distance_error() == ((1.0,), (0.05,))  # under MIN_RATIO_SAMPLES: the default

    def test_counts_of_the_wrong_shape_are_refused(self):
        with pytest.raises(ConfigError, match="must be 1x1 counts"):
            SightingCounts((0.0, 1.0), ANY, np.array([[1, 2]]), np.array([[0, 0]]))


class TestCurve:
    def test_probability_by_bin_and_zero_past_the_distance_edges(self):
        s = RatSightings((0.0, 0.3, 1.0, 3.0), ANY, ((0.1,), (0.9,), (0.5,)))
        d = [0.0, 0.29, 0.3, 2.99, 3.0, 5.0, -1.0]
        assert s.probability(d, np.zeros(7)).tolist() == [0.1, 0.1, 0.9, 0.5, 0.0, 0.0, 0.0]
        assert s.reach_m == 3.0

    def test_bearing_picks_the_column_and_the_sign_does_not_matter(self):
        s = RatSightings((0.0, 1.0), (0.0, 10.0, 30.0), ((0.9, 0.2),))
        b = np.radians([0.0, -5.0, 12.0, -29.0, 45.0])
        assert s.probability(np.full(5, 0.5), b).tolist() == [0.9, 0.9, 0.2, 0.2, 0.2]

    def test_geometric_rule(self):
        g = RatSightings.geometric(0.27, 1.5)
        assert g.probability([0.2, 0.27, 1.49, 1.5], [0.0, 1.0, -2.0, 0.0]).tolist() == [0.0, 1.0, 1.0, 0.0]
        assert RatSightings.geometric(0.0, 1.5).probability([0.0, 1.0], [0.0, 0.0]).tolist() == [1.0, 1.0]

    def test_from_counts_and_file_round_trip(self, tmp_path):
        c = SightingCounts((0.0, 1.0, 2.0, 3.0), ANY)
        c.add([(0, 0, 0.5, 0.0, 0.5), (1, 0, 0.5, 0.0, None), (2, 0, 1.5, 0.0, 1.5)], unmatched=2)
        s = RatSightings.from_counts(c, "test")
        assert s.p_spot == ((0.5,), (1.0,), (0.0,))
        back = RatSightings.load(s.save(tmp_path / "rat_sightings.json"))
        assert back.p_spot == s.p_spot and back.edges_m == s.edges_m and back.source == "test"
        assert back.counts.in_view.tolist() == [[2], [1], [0]] and back.counts.unmatched == 2
        assert back.persistence == s.persistence == 0.0 and back.counts.transitions.shape == (3, 4)

    def test_no_rat_in_view_is_no_table(self):
        with pytest.raises(ConfigError, match="no rat was in view"):
            RatSightings.from_counts(SightingCounts(), "x")

    @pytest.mark.parametrize(("edges", "bearings", "p", "match"), [
        ((0.0,), ANY, (), "edges_m.*increasing"),
        ((0.0, 1.0, 1.0), ANY, ((0.5,), (0.5,)), "edges_m.*increasing"),
        ((-1.0, 1.0), ANY, ((0.5,),), "edges_m.*increasing"),
        ((0.0, math.inf), ANY, ((0.5,),), "edges_m.*increasing"),
        ((0.0, 1.0), (10.0, 0.0), ((0.5,),), "bearing_edges_deg.*increasing"),
        ((0.0, 1.0), ANY, ((0.5,), (0.5,)), "needs 1 rows of 1 values"),
        ((0.0, 1.0), ANY, ((0.5, 0.5),), "needs 1 rows of 1 values"),
        ((0.0, 1.0), ANY, ((1.5,),), "probability"),
        ((0.0, 1.0), ANY, ((math.nan,),), "probability"),
    ])
    def test_bad_tables_are_refused(self, edges, bearings, p, match):
        with pytest.raises(ConfigError, match=match):
            RatSightings(edges, bearings, p)

    def test_estimated_distances_follow_the_bins_ratio(self):
        s = RatSightings((0.0, 1.0, 2.0), ANY, ((1.0,), (1.0,)), distance_ratio=(0.8, 1.0), distance_log_sd=(0.0, 0.1))
        assert s.estimate_distance([0.5, 1.5], [3.0, 0.0]).tolist() == pytest.approx([0.4, 1.5])
        assert s.estimate_distance([1.5], [1.0])[0] == pytest.approx(1.5 * math.exp(0.1))
        assert RatSightings((0.0, 1.0), ANY, ((1.0,),)).distance_ratio == (1.0,)
        with pytest.raises(ConfigError, match="distance_ratio"):
            RatSightings((0.0, 1.0), ANY, ((1.0,),), distance_ratio=(0.0,))
        with pytest.raises(ConfigError, match="distance_log_sd"):
            RatSightings((0.0, 1.0), ANY, ((1.0,),), distance_log_sd=(0.1, 0.1))

    @pytest.mark.parametrize("rho", [-0.1, 1.0, math.nan])
    def test_persistence_must_be_below_one(self, rho):
        with pytest.raises(ConfigError, match="persistence"):
            RatSightings((0.0, 1.0), ANY, ((0.5,),), persistence=rho)

    @pytest.mark.parametrize(("text", "match"), [
        ("{not json", "not JSON"),
        ("[1, 2]", "must hold a JSON object"),
        ('{"format": "ledcomm.channel", "version": 1}', "'format' must be"),
        ('{"format": "swarm.rat_sightings", "version": 9}', "version 9 unsupported"),
        ('{"format": "swarm.rat_sightings", "version": 1, "edges_m": [0, 1], "bearing_edges_deg": [0, 30]}',
         "missing field 'p_spot'"),
        ('{"format": "swarm.rat_sightings", "version": 1, "edges_m": [0, 1], "bearing_edges_deg": [0, 30],'
         ' "p_spot": [[1.0]], "persistance": 0.5}', r"rat sightings: unknown key\(s\) persistance; allowed: format, "),
        ('{"format": "swarm.rat_sightings", "version": 1, "edges_m": [0, 1], "bearing_edges_deg": [0, 30],'
         ' "p_spot": [["x"]]}', "malformed"),
        ('{"format": "swarm.rat_sightings", "version": 1, "edges_m": [0, 1], "bearing_edges_deg": [0, 30],'
         ' "p_spot": [[1.0]], "in_view": [[1]], "spotted": [[2]]}', "spotted <= in_view"),
        ('{"format": "swarm.rat_sightings", "version": 1, "edges_m": [0, 1, 2], "bearing_edges_deg": [0, 30],'
         ' "p_spot": [[0.5], [1.5]]}', r"p_spot\[1\]\[0\]=1.5: must be a probability in \[0, 1\]"),
    ])
    def test_bad_files_fail_with_a_named_reason(self, tmp_path, text, match):
        path = tmp_path / "rat_sightings.json"
        path.write_text(text)
        with pytest.raises(ConfigError, match=match) as err:
            RatSightings.load(path)
        assert str(path) in str(err.value)  # the file is named
        with pytest.raises(ConfigError, match="cannot read"):
            RatSightings.load(tmp_path / "missing.json")


class TestChannelMode:
    def perceive(self, sightings, ahead, frames=200):
        w = world(((0.3, 1.0, 0.0),), rats=((0.3 + ahead, 1.0),))
        p = GeometricPerception(w, "channel", 0.2, default_model(), sightings=sightings)
        rng = np.random.default_rng(1)
        seen, stats_rats = 0, []
        for _ in range(frames):
            percepts, stats = p.perceive([MSG], set(), rng)
            seen += any(o.kind == "rat" for o in percepts[0].observations)
            stats_rats += stats.rats
        return seen, stats_rats

    def test_rats_are_spotted_at_the_tables_rate(self):
        seen, rats = self.perceive(RatSightings((0.0, 1.0, 3.5), ANY, ((0.0,), (0.3,))), ahead=2.0)
        assert len(rats) == 200 and sum(est is not None for *_, est in rats) == seen
        assert 40 <= seen <= 80  # 0.3 of 200 frames, binomial

    def test_persistence_keeps_runs_and_the_share_spotted(self):
        _, rats = self.perceive(RatSightings((0.0, 3.5), ANY, ((0.5,),), persistence=0.9), ahead=1.0, frames=400)
        hits = np.array([est is not None for *_, est in rats])
        assert len(hits) == 400 and 0.35 < hits.mean() < 0.65
        assert (hits[1:] == hits[:-1]).mean() > 0.85  # independent draws would agree half the time
        _, rats = self.perceive(RatSightings((0.0, 3.5), ANY, ((0.5,),)), ahead=1.0, frames=400)
        hits = np.array([est is not None for *_, est in rats])
        assert 0.4 < (hits[1:] == hits[:-1]).mean() < 0.6

    def test_rats_are_taken_for_as_far_as_the_table_says(self):
        table = RatSightings((0.0, 3.5), ANY, ((1.0,),), distance_ratio=(0.5,), distance_log_sd=(0.0,))
        _, rats = self.perceive(table, ahead=1.0, frames=3)
        assert all(est == pytest.approx(d / 2) for _o, _r, d, _b, est in rats)

    def test_the_table_reaches_past_rat_range(self):
        assert WorldConfig().rat_range_m == 1.5
        seen, _ = self.perceive(RatSightings((0.0, 3.5), ANY, ((1.0,),)), ahead=2.5, frames=5)
        assert seen == 5
        seen, _ = self.perceive(None, ahead=2.5, frames=5)  # the geometric rule stops at rat_range_m
        assert seen == 0

    def test_oracle_counts_every_rat_in_view_as_spotted(self):
        m = run_episode(EpisodeConfig(mode="oracle", seed=0, duration_s=5.0)).metrics
        s = m["rat_sightings"]
        assert s["edges_m"] == list(EDGES_M) and np.sum(s["in_view"]) > 0 and s["spotted"] == s["in_view"]
        assert m["rat_sightings_model"] is None

    def test_episode_takes_the_table_it_is_given(self, tmp_path):
        path = RatSightings((0.0, 3.5), ANY, ((0.0,),), source="never").save(tmp_path / "s.json")
        m = run_episode(EpisodeConfig(mode="channel", seed=0, duration_s=5.0, sightings_path=str(path))).metrics
        assert m["rat_sightings_model"] == "never"
        assert np.sum(m["rat_sightings"]["in_view"]) > 0 and np.sum(m["rat_sightings"]["spotted"]) == 0
        assert m["rats_neutralised"] == 0


class TestCameraCounting:
    def test_nearest_rat_takes_the_nearest_detection_within_the_match_angle(self):
        in_view = [("rat", 0, 0.0, 1.0, 0.0), ("rat", 1, 0.01, 0.5, 0.0), ("robot", 2, 0.3, 1.0, 0.0),
                   ("rat", 2, 1.0, 2.0, 0.0)]
        dets = [Observation("rat", 0.012, 0.5), Observation("rat", 1.0 + 2 * MATCH_RAD, 2.0),
                Observation("robot", 1.0, 2.0)]
        stats = ReadStats([])
        spot_rats(3, in_view, dets, stats)
        assert stats.rats == [(3, 1, 0.5, 0.01, 0.5), (3, 0, 1.0, 0.0, None), (3, 2, 2.0, 1.0, None)]
        assert stats.rats_unmatched == 1


def test_measure_command_refuses_bad_arguments(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "s.json"), "--duration", "0"]) == 2
    assert "--duration" in capsys.readouterr().err and not (tmp_path / "s.json").exists()
    with pytest.raises(SystemExit):
        main(["--out", str(tmp_path / "s.json"), "--seeds", "a-b"])
    with pytest.raises(SystemExit):
        main(["--out", str(tmp_path / "s.json"), "--mirror-filter", "m.onnx", "--no-mirror-filter"])
    assert main(["--out", str(tmp_path / "s.json"), "--seeds", "0", "--mirror-filter", str(tmp_path / "m.onnx")]) == 2
    assert "mirror filter weights" in capsys.readouterr().err and not (tmp_path / "s.json").exists()
    assert main(["--out", str(tmp_path / "s.json"), "--seeds", "0", "--detector-imgsz", "300"]) == 2
    assert "detector_imgsz=300 must be a multiple of 32" in capsys.readouterr().err
    assert not (tmp_path / "s.json").exists()


def test_channel_mode_loads_the_shipped_measured_table_by_default():
    from swarm.episode import SHIPPED_SIGHTINGS, load_sightings

    s = load_sightings(None, WorldConfig())
    doc = json.loads(SHIPPED_SIGHTINGS.read_text())
    assert s.counts is not None and np.sum(doc["in_view"]) > 1000 and "camera mode" in s.source
    assert 0.3 < s.persistence < 0.9 and s.probability([0.6], [0.0])[0] > 0.8 > s.probability([0.2], [0.0])[0]


def test_run_command_takes_a_rat_sightings_file(tmp_path):
    from swarm.cli import build_config

    path = RatSightings((0.0, 3.5), ANY, ((0.0,),), source="never").save(tmp_path / "s.json")
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--mode", "channel", "--rat-sightings", str(path), "--policy", "egoistic"])
    args.seed = 0
    assert build_config(args, "egoistic").sightings_path == str(path)


def test_measure_command_counts_camera_mode_sightings(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "s.json"), "--seeds", "0", "--duration", "2"]) == 0
    assert "in view" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]  # the resume file is gone once it is written
    table = RatSightings.load(tmp_path / "s.json")
    c = table.counts
    assert c.in_view.sum() > 0 and (c.spotted <= c.in_view).all() and "seeds [0]" in table.source
    assert "mirror filter shipped" in table.source
    assert np.allclose(table.p_spot, np.where(c.in_view > 0, c.spotted / np.maximum(c.in_view, 1), 0.0))


def test_a_killed_measurement_goes_on_from_its_last_episode(tmp_path, monkeypatch):
    import swarm.episode
    from swarm.sightings import measure

    resume = tmp_path / "episodes.json"
    first = measure([0], 1.0, resume=resume)  # a run killed after its first episode leaves this file
    kept = json.loads(resume.read_text())["episodes"]
    assert list(kept) == ["0"] and SightingCounts.from_json(kept["0"]).in_view.sum() == first.counts.in_view.sum()
    ran, real = [], swarm.episode.run_episode
    monkeypatch.setattr(swarm.episode, "run_episode", lambda cfg: ran.append(cfg.seed) or real(cfg))
    again = measure([0, 1], 1.0, resume=resume)
    assert ran == [1]  # seed 0 came from the file
    episodes = json.loads(resume.read_text())["episodes"]
    assert episodes["0"] == kept["0"] and again.counts.to_json() == SightingCounts.total(
        [episodes["0"], episodes["1"]]).to_json()
    with pytest.raises(ConfigError, match="other duration_s"):
        measure([0, 1], 2.0, resume=resume)
    with pytest.raises(ConfigError, match="other detector"):  # counts of another input size are other counts
        measure([0, 1], 1.0, detector_imgsz=256, resume=resume)
    small = measure([0], 1.0, detector_imgsz=64)  # frames shrunk to 64 px: most rats in view go unseen
    assert "yolo.onnx at imgsz 64" in small.source
    def share(table: RatSightings) -> float:
        return table.counts.spotted.sum() / table.counts.in_view.sum()

    assert share(small) < share(first)
    resume.write_text('{"format": "something else"}')
    with pytest.raises(ConfigError, match="not a rat sightings resume file"):
        measure([0], 1.0, resume=resume)
