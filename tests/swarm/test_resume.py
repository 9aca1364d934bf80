"""Tests of swarm/resume.py: the finished episodes a killed study goes on from."""

import json

import pytest

from ledcomm.errors import ConfigError
from swarm.resume import EpisodeStore, code_identity, resume_path


def test_resume_path_sits_beside_the_output_hidden():
    assert resume_path("results/x.json").as_posix() == "results/.x.json.episodes.json"


def test_episodes_come_back_from_the_file_as_it_holds_them(tmp_path):
    path = tmp_path / ".x.episodes.json"
    store = EpisodeStore(path, {"seeds": (0, 1), "code": "abc"})
    assert len(store) == 0 and store.get("a") is None and not path.exists()
    assert store.put("a", {"arena_m": (3.0, 3.0), "t": 0.1 + 0.2}) == {"arena_m": [3.0, 3.0], "t": 0.1 + 0.2}
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # written whole, no temp file left
    again = EpisodeStore(path, {"seeds": [0, 1], "code": "abc"})  # a tuple is stored as the list JSON makes of it
    assert again.get("a") == {"arena_m": [3.0, 3.0], "t": 0.30000000000000004} and again.resumed(["a", "b"]) == 1
    again.close()
    assert not path.exists()
    again.close()  # closing twice is no error


@pytest.mark.parametrize("settings, named", [({"code": "xyz", "seeds": [0, 1]}, "code"),
                                             ({"code": "abc"}, "seeds"),
                                             ({"code": "abc", "seeds": [0, 1], "mode": "camera"}, "mode")])
def test_a_file_of_other_settings_is_refused_with_them_named(tmp_path, settings, named):
    path = tmp_path / "r.json"
    EpisodeStore(path, {"code": "abc", "seeds": [0, 1]}).put("a", {"x": 1})
    with pytest.raises(ConfigError, match=rf"r.json holds episodes run with other {named}; remove it to start afresh"):
        EpisodeStore(path, settings)
    assert json.loads(path.read_text())["episodes"] == {"a": {"x": 1}}  # and it is left as it was


@pytest.mark.parametrize("text, message", [('{"format": "other"}', "not a bench_x resume file"),
                                           ('{"format": "swarm.episodes", "episodes": []}', "not a bench_x resume"),
                                           ("{cut", "not JSON"), ("[1]", "must hold a JSON object")])
def test_a_foreign_or_broken_file_is_refused(tmp_path, text, message):
    path = tmp_path / "r.json"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        EpisodeStore(path, {}, what="bench_x")


def test_code_identity_is_a_stable_digest():
    assert code_identity() == code_identity() and len(code_identity()) == 64


def test_run_gives_an_earlier_result_or_runs_and_keeps_the_episode(tmp_path):
    path, ran = tmp_path / "r.json", []

    def episode(seed: int) -> dict:
        ran.append(seed)
        return {"seed": seed}

    assert EpisodeStore(path, {}).run("a", episode, 1) == {"seed": 1}
    assert EpisodeStore(path, {}).run("a", episode, 2) == {"seed": 1} and ran == [1]  # kept: not run again


def test_a_scripts_store_it_may_not_use_is_its_usage_error(tmp_path, capsys):
    import argparse

    from swarm.resume import study_store

    resume_path(tmp_path / "out.json").write_text('{"format": "other"}')
    with pytest.raises(SystemExit) as exit_:
        study_store(argparse.ArgumentParser(prog="bench_x"), tmp_path / "out.json", {}, "bench_x")
    assert exit_.value.code == 2 and "not a bench_x resume file; remove it" in capsys.readouterr().err


def test_settings_with_nan_resume_and_int_keys_are_found_again(tmp_path):
    """NaN never equals itself, so a file of NaN settings was refused forever; an int key was a string after a
    reload and its episode ran again."""
    path = tmp_path / ".out.episodes.json"
    settings = {"threshold": float("nan"), "seeds": (0, 1)}
    first = EpisodeStore(path, settings)
    first.put(3, {"t": 1.5})
    again = EpisodeStore(path, settings)
    assert again.get(3) == {"t": 1.5} and len(again) == 1
    assert json.loads(path.read_text())["settings"] == {"threshold": None, "seeds": [0, 1]}


@pytest.mark.parametrize("out", ["", ".", "/"])
def test_an_output_that_names_no_file_is_refused(out):
    with pytest.raises(ConfigError, match="names no file"):
        resume_path(out)
