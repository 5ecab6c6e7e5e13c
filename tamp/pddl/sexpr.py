"""S-expressions with line numbers: the one reader of every PDDL file (errors name the line)."""

from __future__ import annotations

import re
from dataclasses import dataclass

from tamp.pddl.model import ProblemError


@dataclass
class Tok:
    value: str
    line: int


@dataclass
class Node:
    items: list["Tok | Node"]
    line: int

    def head(self) -> str | None:
        return self.items[0].value.lower() if self.items and isinstance(self.items[0], Tok) else None


def _tokens(text: str):
    line = 1
    for m in re.finditer(r";[^\n]*|\n|[()]|[^\s()]+|\s+", text):
        t = m.group(0)
        if t == "\n":
            line += 1
        elif t.startswith(";") or t.isspace():
            continue
        else:
            yield Tok(t, line)


def parse_sexpr(text: str, path: str) -> Node:
    """The file's one top-level list, with line numbers; unbalanced parentheses name their line."""
    stack: list[Node] = []
    root: Node | None = None
    for tok in _tokens(text):
        if tok.value == "(":
            stack.append(Node([], tok.line))
        elif tok.value == ")":
            if not stack:
                raise ProblemError(f"{path}:{tok.line}: unexpected ')'")
            node = stack.pop()
            if stack:
                stack[-1].items.append(node)
            elif root is None:
                root = node
            else:
                raise ProblemError(f"{path}:{node.line}: more than one top-level form")
        else:
            if not stack:
                raise ProblemError(f"{path}:{tok.line}: token {tok.value[:40]!r} outside the (define ...) form")
            stack[-1].items.append(tok)
    if stack:
        raise ProblemError(f"{path}:{stack[-1].line}: '(' opened here is never closed")
    if root is None:
        raise ProblemError(f"{path}:1: empty file; expected (define ...)")
    return root


def directives(text: str) -> dict[str, tuple[str, int]]:
    """``; @key value`` comment lines -> {key: (value, line)}."""
    out = {}
    for n, ln in enumerate(text.splitlines(), 1):
        m = re.match(r"\s*;+\s*@(\w+)\s+(\S.*?)\s*$", ln)
        if m:
            out[m.group(1).lower()] = (m.group(2), n)
    return out


def sections(root: Node, path: str, kind: str) -> dict[str, Node]:
    """The ``(:keyword ...)`` sections of a ``(define (KIND NAME) ...)`` form, by keyword."""
    if root.head() != "define":
        raise ProblemError(f"{path}:{root.line}: expected (define ({kind} NAME) ...), got {root.head()!r}")
    out: dict[str, Node] = {}
    for item in root.items[1:]:
        if isinstance(item, Node) and item.head():
            out.setdefault(item.head(), item)
    return out


def typed(items: list, path: str, line: int) -> list[tuple[str, str]]:
    """A PDDL typed list ``a b - t c`` -> [(a, t), (b, t), (c, object)]; nested lists are refused."""
    for it in items:
        if isinstance(it, Node):
            raise ProblemError(f"{path}:{it.line}: syntax error at '(': a typed list holds names and '- TYPE' only")
    toks = [t.value for t in items]
    out, pending = [], []
    i = 0
    while i < len(toks):
        if toks[i] == "-":
            if i + 1 >= len(toks):
                raise ProblemError(f"{path}:{line}: '-' at the end of a typed list names no type")
            out += [(v, toks[i + 1]) for v in pending]
            pending = []
            i += 2
            continue
        pending.append(toks[i])
        i += 1
    return out + [(v, "object") for v in pending]


def name_of(root: Node, kind: str, path: str) -> str:
    """NAME of ``(define (KIND NAME) ...)``."""
    first = root.items[1] if len(root.items) > 1 else None
    if not (isinstance(first, Node) and first.head() == kind and len(first.items) == 2 and isinstance(first.items[1], Tok)):
        raise ProblemError(f"{path}:{root.line}: expected ({kind} NAME) after define")
    return first.items[1].value
