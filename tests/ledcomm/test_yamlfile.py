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
