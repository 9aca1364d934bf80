"""Tests for swarm/report.py's study JSON (the run folder and the table are tested in test_cli.py)."""

import json

from swarm.report import study_json


def test_study_json_reads_back_with_one_run_per_line():
    doc = {"benchmark": "x", "settings": {"seeds": 2}, "runs": [{"seed": 0, "t": [1, 2]}, {"seed": 1, "t": None}]}
    text = study_json(doc)
    assert json.loads(text) == doc
    lines = text.splitlines()
    assert sum(line.strip().startswith('{"seed"') for line in lines) == 2
    assert json.loads(study_json({"runs": []})) == {"runs": []}
