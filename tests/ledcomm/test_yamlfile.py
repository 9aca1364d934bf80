"""Tests of ledcomm/yamlfile.py: one reader for every YAML configuration file."""

import pytest

from ledcomm.errors import ConfigError, DatasetError
from ledcomm.yamlfile import load_yaml_mapping


def test_reads_a_mapping(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("a: 1\nb: [x, y]\n")
    assert load_yaml_mapping(path, "test config") == {"a": 1, "b": ["x", "y"]}


@pytest.mark.parametrize("text, match", [
    ("- a list\n", "test config .*: must hold a mapping, got list"),
    ("a: [unclosed\n", "not valid YAML"),
    ("", "must hold a mapping, got NoneType"),
    ("!!python/object/apply:os.system ['true']\n", "not valid YAML"),  # safe_load constructs no objects
])
def test_bad_files(tmp_path, text, match):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as err:
        load_yaml_mapping(path, "test config")
    assert "\n" not in str(err.value)  # a one-line error


def test_a_yaml_error_says_where(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("robots: 3\nrats: [1\n")
    with pytest.raises(ConfigError, match=r"not valid YAML \(expected ',' or '\]'.* at line 3, column 1\)$"):
        load_yaml_mapping(path, "test config")


def test_missing_file_empty_ok_and_error_class(tmp_path):
    with pytest.raises(DatasetError, match="cannot read"):
        load_yaml_mapping(tmp_path / "missing.yaml", "data file", error=DatasetError)
    (tmp_path / "empty.yaml").write_text("")
    assert load_yaml_mapping(tmp_path / "empty.yaml", "x", empty_ok=True) == {}


def test_a_key_given_twice_is_named(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("world:\n  robots: 3\n  robots: 64\n")
    with pytest.raises(ConfigError, match=r"duplicate key 'robots' at line 3, column 3"):
        load_yaml_mapping(path, "test config")
    path.write_text("base: &b {x: 1, y: 2}\nc:\n  <<: *b\n  y: 3\n")  # a merged key may be overridden
    assert load_yaml_mapping(path, "test config")["c"] == {"x": 1, "y": 3}


def test_short_exponents_are_numbers(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("a: 1e-3\nb: 1e3\nc: -2E+4\nd: 1.5e3\ne: 1_000\nf: 2e5x\ng: e3\n")
    assert load_yaml_mapping(path, "test config") == {"a": 0.001, "b": 1000.0, "c": -20000.0, "d": 1500.0,
                                                      "e": 1000, "f": "2e5x", "g": "e3"}


@pytest.mark.parametrize("suffix, text, match", [
    (".yaml", "a: " + "9" * 5000 + "\n", r"not valid YAML \(an integer with too many digits\)"),
    (".yaml", "a: " + "[" * 5000 + "]" * 5000 + "\n", r"not valid YAML \(nested too deeply\)"),
    (".json", '{"a": ' + "9" * 5000 + "}", r"not JSON \(an integer with too many digits\)"),
    (".json", '{"a": ' + "[" * 100000 + "]" * 100000 + "}", r"not JSON \(nested too deeply\)"),
    (".json", '{"version": 2, "version": 1}', r"not JSON \(duplicate key 'version'\)"),
])
def test_hostile_or_ambiguous_documents_are_one_line_errors(tmp_path, suffix, text, match):
    """Python's limit on integer digits and its recursion limit escaped the loaders as tracebacks; JSON kept the
    last of two equal keys silently."""
    from ledcomm.yamlfile import load_json_mapping

    path = tmp_path / f"c{suffix}"
    path.write_text(text)
    load = load_yaml_mapping if suffix == ".yaml" else load_json_mapping
    with pytest.raises(ConfigError, match=match) as err:
        load(path, "test config")
    assert "\n" not in str(err.value)
