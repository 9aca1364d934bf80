"""The package layout of DESIGN.md: imports run one way only, tests mirror the packages."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = ("ledcomm", "agent", "sim_render", "datasets", "detectors", "firmware", "swarm")
ALLOWED = {
    "ledcomm": {"ledcomm"},
    "agent": {"agent", "ledcomm"},
    "sim_render": {"sim_render", "ledcomm"},
    "datasets": {"datasets", "sim_render", "ledcomm"},
    "detectors": {"detectors", "datasets", "sim_render", "ledcomm"},
    "firmware": {"firmware", "detectors", "agent", "ledcomm"},
    "swarm": set(OURS),
}


def imported_packages(path: Path) -> set[str]:
    """Top-level names of our packages that a file imports (anywhere in the file)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names & set(OURS)


SOURCES = [p for pkg in OURS for p in sorted((ROOT / pkg).rglob("*.py"))]


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_run_one_way(path):
    package = path.relative_to(ROOT).parts[0]
    if path == ROOT / "ledcomm" / "cli.py":
        return  # the one exception: the CLI dispatches to every package, lazily
    forbidden = imported_packages(path) - ALLOWED[package]
    assert not forbidden, f"{path.relative_to(ROOT)} imports {sorted(forbidden)} against DESIGN.md's order"


def test_cli_imports_other_packages_only_lazily():
    tree = ast.parse((ROOT / "ledcomm" / "cli.py").read_text())
    top = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module:
            top.add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            top.update(a.name.split(".")[0] for a in node.names)
    assert top & set(OURS) <= {"ledcomm"}


def test_test_folders_have_no_init():
    assert not list((ROOT / "tests").rglob("__init__.py"))
