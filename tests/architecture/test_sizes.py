"""The house rules of docs/architecture.md: no function over 60 lines, no module over 400, outside tests."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("tamp", "skills", "search", "predicates")  # the last three install as tamp.skills, tamp.search, tamp.predicates
MAX_FUNCTION, MAX_MODULE = 60, 400
MODULES = sorted(p for d in PACKAGES for p in (ROOT / d).rglob("*.py"))


def test_the_package_is_found():
    assert len(MODULES) > 50


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_module_and_function_lengths(path):
    src = path.read_text()
    lines = len(src.splitlines())
    assert lines <= MAX_MODULE, f"{path.name}: {lines} lines; split it (limit {MAX_MODULE})"
    long = [f"{node.name} ({node.end_lineno - node.lineno + 1} lines, line {node.lineno})"
            for node in ast.walk(ast.parse(src)) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION]
    assert not long, f"{path.name}: functions over {MAX_FUNCTION} lines: {', '.join(long)}"
