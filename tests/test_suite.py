"""The suite itself: a fast path (``python -m pytest -m "not slow"``) that leaves out the
long simulations and still has tests in every test module."""

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).parent
# Modules whose every test is a long simulation (the fast path runs none of them).
ALL_SLOW = {"test_table2_regression.py"}


def _tests(path: Path) -> dict[str, bool]:
    """Each test function of a module, and whether it is marked slow."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    module_slow = any(
        isinstance(node, ast.Assign)
        and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in node.targets)
        and "slow" in ast.unparse(node.value)
        for node in tree.body
    )
    return {
        node.name: module_slow
        or any(ast.unparse(d) == "pytest.mark.slow" for d in node.decorator_list)
        for node in tree.body
        if isinstance(node, ast.FunctionDef) and node.name.startswith("test_")
    }


MODULES = sorted(TESTS.glob("test_*.py"))


def test_the_fast_path_leaves_the_long_simulations_out():
    marked = [n for path in MODULES for n, slow in _tests(path).items() if slow]
    assert len(marked) >= 50


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_every_test_module_keeps_a_test_on_the_fast_path(path):
    tests = _tests(path)
    fast = [name for name, slow in tests.items() if not slow]
    if path.name in ALL_SLOW:
        assert not fast, f"{path.name} is listed as all slow but has fast tests"
    else:
        assert fast, f"{path.name}: every test is marked slow; keep a short one on the fast path"
