"""Tests of ledcomm/errors.py's shared rules: unknown keys, files and folders named, errors given their file."""

import pytest

from ledcomm.errors import (
    ConfigError,
    DatasetError,
    WeightsError,
    in_file,
    reject_unknown,
    require_file,
    require_folder,
)


def test_unknown_keys_are_named_sorted_with_the_allowed_ones_in_their_order():
    reject_unknown({"b": 1}, ["b", "a"], "thing")
    with pytest.raises(ConfigError, match=r"^thing: unknown key\(s\) 3, x, y; allowed: b, a$"):
        reject_unknown({"y": 1, "x": 2, 3: 0, "b": 1}, ["b", "a"], "thing")
    with pytest.raises(WeightsError, match="unknown key"):
        reject_unknown(["z"], [], "weights config", WeightsError)


def test_a_file_or_folder_in_the_wrong_place_is_said_to_be_one(tmp_path):
    (tmp_path / "f.txt").write_text("x")
    assert require_file(tmp_path / "f.txt", "weights") == tmp_path / "f.txt"
    assert require_folder(str(tmp_path), "dataset folder") == tmp_path
    with pytest.raises(WeightsError, match=r"^detector weights /.* is a folder$"):
        require_file(tmp_path, "detector weights")
    with pytest.raises(ConfigError, match=r"^config .*none.yaml not found$"):
        require_file(tmp_path / "none.yaml", "config", ConfigError)
    with pytest.raises(DatasetError, match=r"^dataset folder .*f.txt is a file, not a folder$"):
        require_folder(tmp_path / "f.txt", "dataset folder")
    with pytest.raises(DatasetError, match=r"^dataset folder .*gone not found$"):
        require_folder(tmp_path / "gone", "dataset folder")


def test_an_error_met_in_a_file_names_it_first_and_keeps_its_type():
    with pytest.raises(WeightsError, match=r"^w.json: bad width$"), in_file("w.json"):
        raise WeightsError("bad width")
    with pytest.raises(ConfigError, match=r"^w.json is broken$"), in_file("w.json"):  # named already: as it was
        raise ConfigError("w.json is broken")
    with pytest.raises(KeyError), in_file("w.json"):  # not ours: untouched
        raise KeyError("x")


def test_json_safe_turns_figures_over_nothing_into_null():
    import json
    import math

    from ledcomm.values import json_safe

    doc = json_safe({"a": [1.0, math.nan, (math.inf, "x")], "b": {"c": -math.inf, "d": 2}})
    assert doc == {"a": [1.0, None, [None, "x"]], "b": {"c": None, "d": 2}}
    assert json.dumps(doc, allow_nan=False)


def test_an_int_too_large_for_a_float_is_no_finite_real():
    from ledcomm.values import is_real

    assert not is_real(10**400) and is_real(10**300) and not is_real(True)  # 10**400 raised OverflowError
