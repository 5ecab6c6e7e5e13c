"""The package's import graph follows the layer order documented in docs/architecture.md: no module imports a higher layer."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = {"tamp": "tamp", "tamp.predicates": "predicates", "tamp.skills": "skills", "tamp.search": "search"}


def documented_layers() -> list[list[str]]:
    """The ``layers`` block of docs/architecture.md: one layer a line, lowest first, ``name: module, module``."""
    text = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"```text layers\n(.*?)```", text, re.S)
    assert block, "docs/architecture.md has no ```text layers block"
    return [[m.strip() for m in line.split(":", 1)[1].split(",")] for line in block.group(1).strip().splitlines()]


def module_of(path: Path) -> str:
    for pkg, folder in sorted(FOLDERS.items(), key=lambda kv: -len(kv[1])):
        try:
            rel = path.relative_to(ROOT / folder)
        except ValueError:
            continue
        parts = list(rel.with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        return ".".join([pkg, *parts])
    raise AssertionError(path)


def layer_of(module: str, layers: list[list[str]]) -> int:
    """The layer of the longest documented prefix of ``module``."""
    best, depth = None, -1
    for k, members in enumerate(layers):
        for m in members:
            if (module == m or module.startswith(m + ".")) and m.count(".") > depth:
                best, depth = k, m.count(".")
    assert best is not None, f"{module} is in no documented layer (docs/architecture.md)"
    return best


def imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and node.module.split(".")[0] == "tamp":
            yield node.module, node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "tamp":
                    yield a.name, node.lineno


def test_no_module_imports_a_higher_layer():
    layers = documented_layers()
    bad = []
    for folder in FOLDERS.values():
        for f in sorted((ROOT / folder).rglob("*.py")):
            src = module_of(f)
            for target, line in imports(f):
                if layer_of(target, layers) > layer_of(src, layers):
                    bad.append(f"{f.relative_to(ROOT)}:{line}: {src} ({layers[layer_of(src, layers)][0]}) imports {target}")
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def test_every_module_has_a_layer():
    layers = documented_layers()
    for folder in FOLDERS.values():
        for f in (ROOT / folder).rglob("*.py"):
            layer_of(module_of(f), layers)
