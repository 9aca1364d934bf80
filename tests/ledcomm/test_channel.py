"""Tests for ledcomm/channel.py: the channel model file, its probabilities and its sampler."""

import json
import re
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ledcomm.channel import FORMAT, VERSION, ChannelModel, Conditions, Outcome, conditions_array, default_model
from ledcomm.codec import decode, encode, random_message
from ledcomm.errors import ConfigError, DecodeError
from ledcomm.frame import LedFrame


class TestConditions:
    def test_defaults_are_nominal(self):
        c = Conditions()
        assert (c.distance_m, c.occlusion, c.reflection) == (1.0, 0.0, 0.0)

    def test_bad_value_names_field(self):
        with pytest.raises(ConfigError, match="occlusion=1.5 out of range"):
            Conditions(occlusion=1.5)
        with pytest.raises(ConfigError, match=r"distance_m=0.0 out of range \(0, inf\]"):
            Conditions(distance_m=0.0)
        with pytest.raises(ConfigError, match=r"occlusion=inf out of range"):
            Conditions(occlusion=10**400)  # an int beyond any float: OverflowError before


class TestProbabilities:
    def test_nominal_gives_nominal(self):
        m = default_model()
        pc, pdw, puw, pm = m.probabilities(m.nominal_conditions)
        assert pm == pytest.approx(1 - m.nominal_detect)
        assert pc == pytest.approx(m.nominal_detect * m.nominal_outcomes[0])
        assert pdw + puw == pytest.approx(m.nominal_detect * (1 - m.nominal_outcomes[0]))

    def test_far_is_worse_than_near(self):
        m = default_model()
        near = m.probabilities(Conditions(distance_m=0.4))
        far = m.probabilities(Conditions(distance_m=4.5))
        assert far[0] < near[0] and far[3] > near[3]

    @settings(max_examples=60, deadline=None)
    @given(
        d=st.floats(0.01, 20.0),
        b=st.floats(-180, 180),
        amb=st.floats(0.0, 50.0),
        occ=st.floats(0.0, 1.0),
        refl=st.sampled_from([0.0, 1.0]),
    )
    def test_sum_to_one(self, d, b, amb, occ, refl):
        p = default_model().probabilities(Conditions(d, b, 0.0, amb, occ, refl))
        assert sum(p) == pytest.approx(1.0)
        assert all(0.0 <= v <= 1.0 for v in p)

    def test_many_takes_a_list_of_conditions(self):
        m = default_model()
        conds = [Conditions(), Conditions(distance_m=3.0)]
        np.testing.assert_array_equal(m.probabilities_many(conds), m.probabilities_many(conditions_array(conds)))
        assert m.probabilities_many([]).shape == (0, 4)

    @pytest.mark.parametrize("shape", [(3, 4), (6,), (2, 5), (1, 6, 1)])
    def test_many_needs_k_by_6(self, shape):
        match = r"shape \(K, 6\) with columns distance_m, bearing_deg, .*; got " + re.escape(str(shape))
        with pytest.raises(ConfigError, match=match):
            default_model().probabilities_many(np.ones(shape))

    @pytest.mark.parametrize("row, match", [
        ([np.nan, 0, 0, 1, 0, 0], r"distance_m=nan \(row 0\) out of range"),
        ([-5.0, 0, 0, 1, 0, 0], r"distance_m=-5.0 \(row 0\) out of range"),
        ([1.0, 0, 0, 1, 0, np.inf], r"reflection=inf \(row 0\) out of range \[0.0, 1.0\]"),
        ([1.0, 0, np.nan, 1, 0, 0], r"elevation_deg=nan"),
    ])
    def test_many_refuses_out_of_range(self, row, match):
        with pytest.raises(ConfigError, match=match):
            default_model().probabilities_many(np.array([row]))

    def test_many_accepts_what_conditions_accepts(self):
        m = default_model()
        c = Conditions(ambient=np.inf)
        assert m.probabilities_many(np.array([[1.0, 0, 0, np.inf, 0, 0]]))[0].tolist() == list(m.probabilities(c))


class TestSample:
    def test_outcomes_behave_as_named(self):
        m = default_model()
        rng = np.random.default_rng(0)
        seen = set()
        for _ in range(1500):
            msg = random_message(rng)
            s = m.sample(Conditions(distance_m=3.2, occlusion=0.2), encode(msg), rng)
            seen.add(s.outcome)
            if s.outcome == Outcome.MISSED:
                assert s.frame is None
            elif s.outcome == Outcome.CORRECT:
                assert decode(s.frame) == msg
            elif s.outcome == Outcome.DETECTED_WRONG:
                with pytest.raises(DecodeError):
                    decode(s.frame)
            else:
                assert decode(s.frame) != msg
        assert seen == set(Outcome)

    def test_rates_match_probabilities(self):
        m = default_model()
        cond = Conditions(distance_m=2.7)
        rng = np.random.default_rng(1)
        frame = encode(random_message(rng))
        n = 4000
        counts = np.bincount([m.sample(cond, frame, rng).outcome for _ in range(n)], minlength=4) / n
        np.testing.assert_allclose(counts, m.probabilities(cond), atol=0.03)

    def test_tuple_frame_taken_as_led_frame(self):
        """Every outcome works on a plain tuple, as on the `LedFrame` it stands for (it crashed on wrong draws)."""
        m = default_model()
        frame = encode(random_message(np.random.default_rng(4)))
        for seed in range(40):
            a = m.sample(Conditions(distance_m=5.5), tuple(frame.symbols), np.random.default_rng(seed))
            assert a == m.sample(Conditions(distance_m=5.5), frame, np.random.default_rng(seed))
            assert a.frame is None or isinstance(a.frame, LedFrame)

    @pytest.mark.parametrize("rng", [0, None, np.random.RandomState(0)])
    def test_rng_must_be_a_generator(self, rng):
        with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
            default_model().sample(Conditions(), encode(random_message(np.random.default_rng(0))), rng)

    def test_one_frame_per_condition_row_is_checked_before_any_draw(self):
        rng = np.random.default_rng(0)
        frame = encode(random_message(np.random.default_rng(1)))
        with pytest.raises(ConfigError, match="sample_many: 2 condition rows for 1 frames"):
            default_model().sample_many([Conditions(), Conditions()], [frame], rng)
        assert rng.random() == np.random.default_rng(0).random()  # the generator was not advanced

    def test_deterministic_for_seed(self):
        m = default_model()
        frame = encode(random_message(np.random.default_rng(5)))
        a = [m.sample(Conditions(distance_m=3), frame, np.random.default_rng(9)) for _ in range(3)]
        b = [m.sample(Conditions(distance_m=3), frame, np.random.default_rng(9)) for _ in range(3)]
        assert a == b


class TestFile:
    def test_round_trip(self, tmp_path):
        m = default_model()
        path = m.save(tmp_path / "sub" / "channel.json")
        assert ChannelModel.load(path) == m
        data = json.loads(path.read_text())
        assert data["format"] == FORMAT and data["version"] == VERSION and data["placeholder"] is True
        assert not list(path.parent.glob("*.tmp"))

    def test_default_says_placeholder(self):
        m = default_model()
        assert m.placeholder and "placeholder" in m.source

    def test_missing_file(self, tmp_path):
        with pytest.raises(ConfigError, match="cannot read"):
            ChannelModel.load(tmp_path / "none.json")

    def test_not_json(self, tmp_path):
        p = tmp_path / "c.json"
        p.write_text("{nope")
        with pytest.raises(ConfigError, match="not JSON"):
            ChannelModel.load(p)

    @pytest.mark.parametrize("value", ["2", True, None])
    def test_a_condition_that_is_no_number_is_named(self, value):
        with pytest.raises(ConfigError, match=r"channel condition distance_m=.* must be a number"):
            Conditions(distance_m=value)

    def test_a_bad_file_is_named(self, tmp_path):
        path = tmp_path / "c.json"
        path.write_text(json.dumps(default_model().to_json() | {"version": 99}))
        with pytest.raises(ConfigError, match=r"c.json: channel model: version 99 unsupported"):
            ChannelModel.load(path)

    def test_wrong_version(self):
        data = default_model().to_json() | {"version": 99}
        with pytest.raises(ConfigError, match="version 99 unsupported"):
            ChannelModel.from_json(data)

    @pytest.mark.parametrize("version", [True, 1.0, "1"])
    def test_a_version_that_only_equals_1_is_refused(self, version):
        with pytest.raises(ConfigError, match="unsupported"):
            ChannelModel.from_json(default_model().to_json() | {"version": version})

    @pytest.mark.parametrize("path, value, message", [
        (("nominal", "detect"), "0.9", r"nominal.detect='0.9': expected a number"),
        (("nominal", "detect"), True, r"nominal.detect=True: expected a number"),
        (("nominal", "detect"), 10**400, r"nominal.detect: the number is too large"),
        (("nominal", "outcomes"), 0.9, r"nominal.outcomes=0.9: expected a list of numbers"),
        (("axes", "distance_m", "edges"), ["0", "0.5", "1"], r"axes.distance_m.edges\[0\]='0': expected a number"),
        (("axes", "distance_m", "outcomes"), 5, r"axes.distance_m.outcomes=5: expected a list of lists"),
        (("row_confusion",), [["0.5"] * 7] * 7, r"row_confusion\[0\]\[0\]='0.5': expected a number"),
    ])
    def test_a_number_that_is_a_string_or_bool_is_named(self, path, value, message):
        """float() took "0.9" and True, so such a file loaded and ran."""
        data = default_model().to_json()
        part = data
        for key in path[:-1]:
            part = part[key]
        part[path[-1]] = value
        with pytest.raises(ConfigError, match=message):
            ChannelModel.from_json(data)

    def test_missing_field(self):
        data = default_model().to_json()
        del data["row_confusion"]
        with pytest.raises(ConfigError, match="missing field 'row_confusion'"):
            ChannelModel.from_json(data)

    def test_bad_outcomes_named(self):
        data = default_model().to_json()
        data["axes"]["distance_m"]["outcomes"][0] = [0.5, 0.1, 0.1]
        with pytest.raises(ConfigError, match="axes.distance_m.outcomes"):
            ChannelModel.from_json(data)

    @pytest.mark.parametrize("where, message", [
        ((), r"channel model: unknown key\(s\) extra; allowed: format, version, "),
        (("nominal",), r"channel model nominal: unknown key\(s\) extra; allowed: conditions, detect, outcomes"),
        (("nominal", "conditions"), r"nominal.conditions: unknown key\(s\) extra; allowed: distance_m, "),
        (("axes", "distance_m"), r"channel model axes.distance_m: unknown key\(s\) extra; allowed: edges, "),
    ])
    def test_unknown_keys_are_named(self, where, message):
        data = default_model().to_json()
        part = data
        for key in where:
            part = part[key]
        part["extra"] = 1
        with pytest.raises(ConfigError, match=message):
            ChannelModel.from_json(data)

    def test_unknown_axis(self):
        data = default_model().to_json()
        data["axes"]["humidity"] = data["axes"]["distance_m"]
        with pytest.raises(ConfigError, match="axis 'humidity' unknown"):
            ChannelModel.from_json(data)

    @pytest.mark.parametrize("edges", [[0.0, 0.5, 0.4, 0.6, 1.0], [0.0, float("nan"), 0.4, 0.6, 1.0]])
    def test_bad_edges(self, edges):
        data = default_model().to_json()
        data["axes"]["occlusion"]["edges"] = edges
        with pytest.raises(ConfigError, match=r"axes.occlusion.edges must be finite and increase, got \[0.0, "):
            ChannelModel.from_json(data)

    @pytest.mark.parametrize("change, message", [
        ({"axes": []}, "'axes' must be an object, got list"),
        ({"nominal": None}, "'nominal' must be an object, got NoneType"),
        ({"axes": {"distance_m": [1]}}, "'axes.distance_m' must be an object, got list"),
    ])
    def test_parts_of_the_wrong_kind_are_named(self, change, message):
        with pytest.raises(ConfigError, match=message):
            ChannelModel.from_json(default_model().to_json() | change)

    @pytest.mark.parametrize("value", ["false", 0, None])
    def test_placeholder_must_be_bool(self, value):
        data = default_model().to_json() | {"placeholder": value}
        with pytest.raises(ConfigError, match=f"'placeholder' must be true or false, got {value!r}"):
            ChannelModel.from_json(data)

    def test_source_must_be_a_string(self):
        with pytest.raises(ConfigError, match="'source' must be a string, got 5"):
            ChannelModel.from_json(default_model().to_json() | {"source": 5})

    @pytest.mark.parametrize("counts", [[1.7, 2.2], [True, False], [3, -1], ["3", "4"]])
    def test_counts_must_be_integers(self, counts):
        data = default_model().to_json()
        data["axes"]["reflection"]["counts"] = counts
        with pytest.raises(ConfigError, match=r"axes.reflection.counts must be 2 integers >= 0"):
            ChannelModel.from_json(data)

    def test_integer_counts_round_trip(self):
        data = default_model().to_json()
        data["axes"]["reflection"]["counts"] = [120, 80]
        assert ChannelModel.from_json(data).axes["reflection"].counts == (120, 80)

    def test_edges_and_detect_values_disagree(self):
        data = default_model().to_json()
        data["axes"]["distance_m"]["detect"] = data["axes"]["distance_m"]["detect"][:-1]
        n = len(data["axes"]["distance_m"]["edges"])
        with pytest.raises(ConfigError, match=f"axes.distance_m: {n} edges need {n - 1} detect values .one a bin., "
                                              f"got {n - 2}"):
            ChannelModel.from_json(data)


class TestVectorised:
    def test_many_equals_one_by_one(self):
        m = default_model()
        conds = [Conditions(distance_m=d, bearing_deg=b, occlusion=o) for d, b, o in
                 [(0.3, 0.0, 0.0), (2.2, 70.0, 0.2), (5.0, -150.0, 0.6), (1.0, 0.0, 0.0)]]
        many = m.probabilities_many(conditions_array(conds))
        for row, c in zip(many, conds, strict=True):
            np.testing.assert_allclose(row, m.probabilities(c))

    def test_each_value_falls_in_its_curves_bin(self):
        """Edges belong to the bin above them; values past the ends use the end bins (`AxisCurve.bin`)."""
        m = default_model()
        nominal = m.nominal_conditions
        for name, (lo, hi) in {"distance_m": (1e-9, np.inf), "ambient": (0.0, np.inf), "occlusion": (0.0, 1.0)}.items():
            curve = m.axes[name]
            e = np.array(curve.edges)
            values = np.concatenate([e, np.nextafter(e, -np.inf), np.nextafter(e, np.inf), [e[-1] * 2 + 1]])
            values = values[(values >= lo) & (values <= hi)]  # what `Conditions` accepts
            i0 = curve.bin(getattr(nominal, name))
            for v in values:
                p = m.probabilities(replace(nominal, **{name: float(v)}))
                expected = min(m.nominal_detect * curve.detect[curve.bin(v)] / curve.detect[i0], 1.0)
                assert 1.0 - p[3] == pytest.approx(expected, abs=1e-12), (name, v)

    def test_wrong_reads_follow_the_row_confusions(self):
        """A row read wrong takes the symbol the confusion matrix gives it; without confusions, any other."""
        conf = np.eye(7) * 0.9
        for shown in range(7):
            conf[shown, (shown + 2) % 7] = 0.1
        conf[6] = np.eye(7)[6]  # never misread: the draw falls back to a uniform other symbol
        m = replace(default_model(), row_confusion=tuple(map(tuple, conf)))
        rng = np.random.default_rng(3)
        others = set()
        for _ in range(300):
            for shown in range(6):
                assert m._wrong_symbol(shown, rng) == (shown + 2) % 7
            got = m._wrong_symbol(6, rng)
            assert got != 6
            others.add(got)
        assert others == set(range(6))

    def test_sample_many_seeded(self):
        m = default_model()
        frames = [encode(random_message(np.random.default_rng(i))) for i in range(50)]
        cond = conditions_array([Conditions(distance_m=3.0)] * 50)
        a = m.sample_many(cond, frames, np.random.default_rng(2))
        b = m.sample_many(cond, frames, np.random.default_rng(2))
        assert a == b and len(a) == 50
