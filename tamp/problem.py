"""Domain and problem files: PDDL read with the ``pddl`` library, checked against the skills and the model.

A domain (``domains/<name>/domain.pddl``) declares types (``movable`` and
``fixture``, both ``segment``), the predicates (the relation vocabulary plus
``movable``) and one action per registered skill with one typed object
parameter. Effects are learned, so actions carry none; the reader supplies the
empty ``:precondition`` and ``:effect`` the library insists on, and the empty
``(:init)`` of a problem (the initial state is perceived, never written).

Directives ride in comments, so the files stay plain PDDL::

    ; @checkpoint erdt-shelf            (domain: default shipped checkpoint)
    ; @scene ../scenes/two_boards.yaml  (problem: scene file, relative to the problem)

Every error names the file, the line and the offending token.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from tamp.predicates import GroundAtom

MOVABLE_TYPE, FIXTURE_TYPE, SEGMENT_TYPE = "movable", "fixture", "segment"


class ProblemError(ValueError):
    """A domain or problem file that cannot be used; the message is ``file:line: what``."""


@dataclass
class Tok:
    value: str
    line: int


@dataclass
class Node:
    items: list["Tok | Node"]
    line: int
    start: int = 0  # character offset of "("
    end: int = 0  # character offset of the matching ")"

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
            yield Tok(t, line), m.start()


def parse_sexpr(text: str, path: str) -> Node:
    """The file's one top-level list, with line numbers; unbalanced parentheses name their line."""
    stack: list[Node] = []
    root: Node | None = None
    for tok, pos in _tokens(text):
        if tok.value == "(":
            stack.append(Node([], tok.line, start=pos))
        elif tok.value == ")":
            if not stack:
                raise ProblemError(f"{path}:{tok.line}: unexpected ')'")
            node = stack.pop()
            node.end = pos
            if stack:
                stack[-1].items.append(node)
            elif root is None:
                root = node
            else:
                raise ProblemError(f"{path}:{node.line}: more than one top-level form")
        else:
            if not stack:
                raise ProblemError(f"{path}:{tok.line}: token {tok.value!r} outside the (define ...) form")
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


def _read(path: str | Path, kind: str) -> tuple[Path, str, Node, dict[str, Node]]:
    """(path, text, top-level form, its sections by keyword) of a domain or problem file."""
    from tamp.inputs import InputError, read_text

    path = Path(path)
    try:
        text = read_text(path, f"{kind} file")
    except InputError as exc:
        raise ProblemError(str(exc)) from None
    root = parse_sexpr(text, str(path))
    return path, text, root, _sections(root, str(path), kind)


def _sections(root: Node, path: str, kind: str) -> dict[str, Node]:
    if root.head() != "define":
        raise ProblemError(f"{path}:{root.line}: expected (define ({kind} NAME) ...), got {root.head()!r}")
    out: dict[str, Node] = {}
    for item in root.items[1:]:
        if isinstance(item, Node) and item.head():
            out.setdefault(item.head(), item)
    return out


def _library_error(exc: Exception, path: str, text: str) -> ProblemError:
    """A pddl/lark exception as ``file:line: message (token)``."""
    line = getattr(exc, "line", None)
    token = getattr(exc, "token", None)
    if line is None or line < 0:
        found = re.findall(r"'([^']+)'|\(([^()\s]+)\)", str(exc))
        names = [a or b for a, b in found]
        for name in names:
            m = re.search(rf"(?<![\w-]){re.escape(name)}(?![\w-])", text)
            if m:
                line, token = text.count("\n", 0, m.start()) + 1, name
                break
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if type(exc).__name__.startswith("Unexpected"):
        col = getattr(exc, "column", None)
        bad = token if token is not None else (text.splitlines()[line - 1][col - 1:].split()[0] if line and col else "?")
        msg = f"syntax error at {str(bad)!r}" + (f" (column {col})" if col else "")
    elif token is not None:
        msg = f"{msg} (token {str(token)!r})"
    return ProblemError(f"{path}:{line if line else '?'}: {msg}")


@dataclass
class Action:
    name: str  # = the skill name
    param: str  # variable name, e.g. ?o
    param_type: str
    line: int


@dataclass
class Domain:
    name: str
    path: Path
    types: dict[str, str | None]  # type -> parent
    predicates: dict[str, list[str]]  # name -> parameter types
    actions: dict[str, Action]
    checkpoint: str | None = None

    def is_a(self, t: str, ancestor: str) -> bool:
        seen = set()
        while t is not None and t not in seen:
            if t == ancestor:
                return True
            seen.add(t)
            t = self.types.get(t)
        return ancestor == "object"


@dataclass
class Literal:
    atom: GroundAtom
    line: int

    def __str__(self) -> str:
        return self.atom.pddl_str()


@dataclass
class Problem:
    name: str
    path: Path
    domain: Domain
    objects: dict[str, str]  # name -> declared type
    goal: list[Literal]
    scene: Path | None = None

    @property
    def atoms(self) -> list[GroundAtom]:
        return [lit.atom for lit in self.goal]


def _augment(text: str, spans: list[tuple[int, str]]) -> str:
    """Insert strings at character offsets (processed right to left, so offsets stay valid)."""
    for pos, s in sorted(spans, reverse=True):
        text = text[:pos] + s + text[pos:]
    return text


def read_domain(path: str | Path) -> Domain:
    """Read and check a domain file: actions must be registered skills with one object parameter."""
    from pddl.parser.domain import DomainParser

    from tamp.skills.registry import available_skills

    path, text, root, secs = _read(path, "domain")
    p = str(path)
    # supply the empty :precondition / :effect that pddl 0.5 requires of every action
    inserts = []
    for node in root.items[1:]:
        if isinstance(node, Node) and node.head() == ":action":
            keys = {t.value.lower() for t in node.items if isinstance(t, Tok)}
            extra = ("" if ":precondition" in keys else " :precondition (and)") + ("" if ":effect" in keys else " :effect (and)")
            if extra:
                inserts.append((node.end, extra))
    try:
        parsed = DomainParser()(_augment(text, inserts))
    except Exception as exc:  # lark and pddl errors alike
        raise _library_error(exc, p, text) from None
    types = {str(k): (str(v) if v is not None else None) for k, v in parsed.types.items()}
    for parent in [v for v in types.values() if v is not None]:
        types.setdefault(parent, None)
    for t in (MOVABLE_TYPE, FIXTURE_TYPE):
        if t not in types:
            raise ProblemError(f"{p}:{secs.get(':types', root).line}: domain must declare type {t!r} (movable objects and fixtures)")
    preds = {str(pr.name): [next(iter(t.type_tags), "object") if t.type_tags else "object" for t in pr.terms] for pr in parsed.predicates}
    skills = available_skills()
    actions = {}
    for node in root.items[1:]:
        if not (isinstance(node, Node) and node.head() == ":action"):
            continue
        name = node.items[1].value if len(node.items) > 1 and isinstance(node.items[1], Tok) else "?"
        if name not in skills:
            raise ProblemError(f"{p}:{node.line}: action {name!r} is not a registered skill (registered: {', '.join(sorted(skills))})")
        params = _params_of(node)
        if len(params) != 1:
            raise ProblemError(f"{p}:{node.line}: action {name!r} must take exactly one object parameter (its target), got {len(params)}")
        var, typ = params[0]
        if typ not in types and typ != "object":
            raise ProblemError(f"{p}:{node.line}: action {name!r}: unknown type {typ!r}")
        actions[name] = Action(name, var, typ, node.line)
    if not actions:
        raise ProblemError(f"{p}:{root.line}: domain declares no actions; add one (:action SKILL :parameters (?o - movable)) per skill")
    ck = directives(text).get("checkpoint")
    return Domain(str(parsed.name), path, types, preds, actions, ck[0] if ck else None)


def _typed(items: list) -> list[tuple[str, str]]:
    """A PDDL typed list ``a b - t c`` -> [(a, t), (b, t), (c, object)]."""
    toks = [t.value for t in items if isinstance(t, Tok)]
    out, pending = [], []
    i = 0
    while i < len(toks):
        if toks[i] == "-" and i + 1 < len(toks):
            out += [(v, toks[i + 1]) for v in pending]
            pending = []
            i += 2
            continue
        pending.append(toks[i])
        i += 1
    return out + [(v, "object") for v in pending]


def _params_of(action: Node) -> list[tuple[str, str]]:
    items = action.items
    for k, it in enumerate(items):
        if isinstance(it, Tok) and it.value.lower() == ":parameters" and k + 1 < len(items) and isinstance(items[k + 1], Node):
            return _typed(items[k + 1].items)
    return []


def read_problem(path: str | Path, domain: Domain | None = None) -> Problem:
    """Read and check a problem: objects, goal literals (bare, negated or an ``(and ...)``), scene."""
    from pddl.parser.problem import ProblemParser

    path, text, root, secs = _read(path, "problem")
    p = str(path)
    dom_node = secs.get(":domain")
    if dom_node is None or len(dom_node.items) < 2:
        raise ProblemError(f"{p}:{root.line}: problem lacks (:domain NAME)")
    dom_name = dom_node.items[1].value
    if domain is None:
        cand = path.parent.parent / "domain.pddl"
        if not cand.exists():
            cand = path.parent / "domain.pddl"
        if not cand.exists():
            raise ProblemError(f"{p}:{dom_node.line}: no domain.pddl next to the problem or one folder up (domain {dom_name!r})")
        domain = read_domain(cand)
    if dom_name.lower() != domain.name.lower():
        raise ProblemError(f"{p}:{dom_node.line}: problem is for domain {dom_name!r}, but {domain.path} defines {domain.name!r}")
    if ":goal" not in secs:
        raise ProblemError(f"{p}:{root.line}: problem has no (:goal ...)")
    aug = text
    if ":init" not in secs:  # the perceived state is the init; pddl 0.5 wants the section anyway
        aug = _augment(text, [(secs[":goal"].start, "(:init) ")])
    objects: dict[str, str] = {}
    obj_node = secs.get(":objects")
    for name, t in (_typed(obj_node.items[1:]) if obj_node is not None else []):
        t = SEGMENT_TYPE if t == "object" else t
        if t not in domain.types:
            raise ProblemError(f"{p}:{obj_node.line}: object {name!r} has unknown type {t!r} (domain types: {', '.join(domain.types)})")
        objects[name] = t
    # our checks first (they know lines and the domain), then the library's parse for everything else
    goal = _goal_literals(secs[":goal"], p, domain, objects)
    try:
        parsed = ProblemParser()(aug)
    except Exception as exc:
        raise _library_error(exc, p, text) from None
    seen: dict[tuple, Literal] = {}
    for lit in goal:
        key = (lit.atom.predicate, lit.atom.args)
        other = seen.get(key)
        if other is not None and other.atom.negated != lit.atom.negated:
            raise ProblemError(f"{p}:{lit.line}: contradictory goal: {lit} and {other} (line {other.line})")
        seen[key] = lit
    goal = list({(lit.atom.predicate, lit.atom.args, lit.atom.negated): lit for lit in goal}.values())
    scene = directives(text).get("scene")
    scene_path = (path.parent / scene[0]).resolve() if scene else None
    return Problem(str(parsed.name), path, domain, objects, goal, scene_path)


def _goal_literals(goal: Node, p: str, domain: Domain, objects: dict[str, str]) -> list[Literal]:
    if len(goal.items) != 2 or not isinstance(goal.items[1], Node):
        raise ProblemError(f"{p}:{goal.line}: (:goal ...) takes one formula: a literal or an (and ...) of literals")
    body = goal.items[1]
    parts = body.items[1:] if body.head() == "and" else [body]
    out = []
    for part in parts:
        if not isinstance(part, Node):
            raise ProblemError(f"{p}:{part.line}: expected a literal, got {part.value!r}")
        neg = part.head() == "not"
        atom = part
        if neg:
            if len(part.items) != 2 or not isinstance(part.items[1], Node):
                raise ProblemError(f"{p}:{part.line}: (not ...) takes one atom")
            atom = part.items[1]
        head = atom.head()
        if head in ("and", "or", "not", "imply", "exists", "forall", "when") or head is None:
            raise ProblemError(f"{p}:{atom.line}: goals are conjunctions of literals; {head!r} is not supported here")
        args = [t.value for t in atom.items[1:] if isinstance(t, Tok)]
        if len(args) != len(atom.items) - 1:
            raise ProblemError(f"{p}:{atom.line}: arguments of {head!r} must be object names")
        if head not in domain.predicates:
            raise ProblemError(f"{p}:{atom.line}: unknown predicate {head!r} (domain predicates: {', '.join(domain.predicates)})")
        want = domain.predicates[head]
        if len(args) != len(want):
            raise ProblemError(f"{p}:{atom.line}: predicate {head!r} takes {len(want)} argument(s), got {len(args)} in ({head} {' '.join(args)})")
        for a in args:
            if a not in objects:
                raise ProblemError(f"{p}:{atom.line}: unknown object {a!r} in ({head} {' '.join(args)}) (objects: {', '.join(objects)})")
        if len(set(args)) != len(args):
            raise ProblemError(f"{p}:{atom.line}: ({head} {' '.join(args)}) relates an object to itself")
        out.append(Literal(GroundAtom(head, tuple(args), neg), atom.line))
    if not out:
        raise ProblemError(f"{p}:{goal.line}: empty goal")
    return out
