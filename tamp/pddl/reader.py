"""Reading domain and problem files: parsed once, every error naming the file, the line and the token.

Directives ride in comments, so the files stay plain PDDL::

    ; @checkpoint erdt-shelf            (domain: default shipped checkpoint)
    ; @scene ../scenes/two_boards.yaml  (problem: scene file, relative to the problem)

Reading imports no skill registry: whether a domain's actions are loaded
skills is ``tamp.pddl.check.check_skills``, a separate step.
"""

from __future__ import annotations

import re
from pathlib import Path

from tamp.pddl.formula import QUANTIFIERS, Atom, Formula, Junction, Not, Quantified
from tamp.pddl.model import FIXTURE_TYPE, MOVABLE_TYPE, SEGMENT_TYPE, Action, Derived, Domain, Literal, Problem, ProblemError
from tamp.pddl.sexpr import Node, Tok, directives, name_of, parse_sexpr, sections, typed
from tamp.predicates import GroundAtom

CONNECTIVES = ("and", "or", "not", "imply", "exists", "forall", "when")


def _read(path: str | Path, kind: str) -> tuple[Path, str, Node, dict[str, Node]]:
    """(path, text, top-level form, its sections by keyword) of a domain or problem file."""
    from tamp.inputs import InputError, read_text

    path = Path(path)
    try:
        text = read_text(path, f"{kind} file")
    except InputError as exc:
        raise ProblemError(str(exc)) from None
    root = parse_sexpr(text, str(path))
    return path, text, root, sections(root, str(path), kind)


def read_domain(path: str | Path) -> Domain:
    """Read a domain: types with ``movable`` and ``fixture``, predicates, actions with one typed object parameter."""
    path, text, root, secs = _read(path, "domain")
    p = str(path)
    name = name_of(root, "domain", p)
    tnode = secs.get(":types")
    types: dict[str, str | None] = {}
    for t, parent in typed(tnode.items[1:], p, tnode.line) if tnode is not None else []:
        types[t] = None if parent == "object" else parent
    for parent in [v for v in types.values() if v is not None]:
        types.setdefault(parent, None)
    for t in (MOVABLE_TYPE, FIXTURE_TYPE):
        if t not in types:
            raise ProblemError(f"{p}:{(tnode or root).line}: domain must declare type {t!r} (movable objects and fixtures)")
    preds = _predicates(secs.get(":predicates"), types, p)
    actions, derived, action_nodes = {}, {}, []
    for node in root.items[1:]:
        if isinstance(node, Node) and node.head() == ":action":
            action_nodes.append(node)  # read once every derived predicate is known: a precondition may use one
        elif isinstance(node, Node) and node.head() == ":derived":
            d = _derived(node, types, preds, p)
            if d.name in derived:
                raise ProblemError(f"{p}:{node.line}: derived predicate {d.name!r} is defined twice")
            if d.name in preds and preds[d.name] != [t for _, t in d.params]:
                raise ProblemError(f"{p}:{node.line}: derived predicate {d.name!r}: its parameters' types differ from its declaration "
                                   f"in (:predicates ...)")
            derived[d.name] = d
            preds[d.name] = [t for _, t in d.params]  # declared in (:predicates ...) as PDDL 2.2 asks, or only here
    for node in action_nodes:
        a = _action(node, types, preds, p)
        if a.name in actions:
            raise ProblemError(f"{p}:{node.line}: action {a.name!r} is defined twice (line {actions[a.name].line})")
        actions[a.name] = a
    if not actions:
        raise ProblemError(f"{p}:{root.line}: domain declares no actions; add one (:action SKILL :parameters (?o - movable)) per skill")
    ck = directives(text).get("checkpoint")
    return Domain(name, path, types, preds, actions, ck[0] if ck else None, derived)


def _derived(node: Node, types: dict[str, str | None], preds: dict[str, list[str]], p: str) -> Derived:
    """``(:derived (NAME ?x - T ...) BODY)``, BODY a literal or an ``(and ...)`` of literals over the parameters."""
    if len(node.items) != 3 or not isinstance(node.items[1], Node) or not isinstance(node.items[2], Node) or node.items[1].head() is None:
        raise ProblemError(f"{p}:{node.line}: a derived predicate is (:derived (NAME ?x - TYPE ...) (and LITERAL ...))")
    head, body = node.items[1], node.items[2]
    name = head.items[0].value
    params = tuple(typed(head.items[1:], p, head.line))
    for var, t in params:
        if not var.startswith("?") or (t != "object" and t not in types):
            raise ProblemError(f"{p}:{head.line}: derived predicate {name!r}: parameter {var!r} - {t!r} needs a ?variable of a domain type")
    names = {v for v, _ in params}
    parts = []
    for part in (body.items[1:] if body.head() == "and" else [body]):
        neg = isinstance(part, Node) and part.head() == "not"
        atom = part.items[1] if neg and len(part.items) == 2 else part
        if not isinstance(atom, Node) or atom.head() in CONNECTIVES or atom.head() is None:
            raise ProblemError(f"{p}:{getattr(part, 'line', node.line)}: derived predicate {name!r}: its body is a conjunction of "
                               f"literals (no or, exists, forall)")
        pred, vs = atom.head(), tuple(t.value for t in atom.items[1:] if isinstance(t, Tok))
        if pred not in preds:
            raise ProblemError(f"{p}:{atom.line}: derived predicate {name!r}: unknown predicate {pred!r} in its body")
        if len(vs) != len(preds[pred]) or any(v not in names for v in vs):
            raise ProblemError(f"{p}:{atom.line}: derived predicate {name!r}: ({pred} {' '.join(vs)}) must use {len(preds[pred])} of its "
                               f"parameters ({', '.join(sorted(names))})")
        parts.append((pred, vs, neg))
    if not parts:
        raise ProblemError(f"{p}:{node.line}: derived predicate {name!r} has an empty body")
    return Derived(name, params, tuple(parts), node.line)


def _predicates(node: Node | None, types: dict[str, str | None], p: str) -> dict[str, list[str]]:
    preds: dict[str, list[str]] = {}
    for pr in (node.items[1:] if node is not None else []):
        if not isinstance(pr, Node) or pr.head() is None:
            raise ProblemError(f"{p}:{pr.line}: syntax error at {getattr(pr, 'value', '(')!r}: a predicate is (NAME ?x - TYPE ...)")
        params = typed(pr.items[1:], p, pr.line)
        for var, t in params:
            if not var.startswith("?"):
                raise ProblemError(f"{p}:{pr.line}: predicate {pr.head()!r}: parameter {var!r} must be a ?variable")
            if t != "object" and t not in types:
                raise ProblemError(f"{p}:{pr.line}: predicate {pr.head()!r}: unknown type {t!r}")
        preds[pr.items[0].value] = [t for _, t in params]
    return preds


def _action(node: Node, types: dict[str, str | None], preds: dict[str, list[str]], p: str) -> Action:
    name = node.items[1].value if len(node.items) > 1 and isinstance(node.items[1], Tok) else "?"
    params: list[tuple[str, str]] = []
    items, pre = node.items, None
    for k, it in enumerate(items):
        if isinstance(it, Tok) and it.value.lower() == ":parameters" and k + 1 < len(items) and isinstance(items[k + 1], Node):
            params = typed(items[k + 1].items, p, items[k + 1].line)
        if isinstance(it, Tok) and it.value.lower() == ":precondition":
            if k + 1 >= len(items) or not isinstance(items[k + 1], Node):
                raise ProblemError(f"{p}:{it.line}: action {name!r}: :precondition takes one formula, e.g. (and)")
            pre = items[k + 1]
    if len(params) != 1:
        raise ProblemError(f"{p}:{node.line}: action {name!r} must take exactly one object parameter (its target), got {len(params)}")
    var, typ = params[0]
    if typ not in types and typ != "object":
        raise ProblemError(f"{p}:{node.line}: action {name!r}: unknown type {typ!r} (domain types: {', '.join(types)})")
    formula = _formula(pre, {var}, types, preds, (p, name)) if pre is not None else None
    return Action(name, var, typ, node.line, formula)


def _formula(node, scope: set[str], types: dict[str, str | None], preds: dict[str, list[str]], where: tuple[str, str]) -> Formula | None:
    """A precondition over the variables in ``scope`` (``tamp.pddl.formula``); ``(and)``: None (no precondition).
    ``where``: (file, action name), for the errors."""
    def fail(n, what: str):
        return ProblemError(f"{where[0]}:{n.line}: action {where[1]!r}: precondition: {what}")

    if not isinstance(node, Node) or node.head() is None:
        raise fail(node, f"expected a formula, got {getattr(node, 'value', '()')[:40]!r}")
    head = node.head()
    if head in ("and", "or"):
        parts = tuple(_formula(x, scope, types, preds, where) for x in node.items[1:])
        parts = tuple(x for x in parts if x is not None)
        return None if not parts else parts[0] if len(parts) == 1 else Junction(head, parts)
    if head == "not":
        if len(node.items) != 2:
            raise fail(node, "(not ...) takes one formula")
        body = _formula(node.items[1], scope, types, preds, where)
        if body is None:
            raise fail(node, "(not (and)) is never true")
        return Not(body)
    if head in QUANTIFIERS:
        if len(node.items) != 3 or not isinstance(node.items[1], Node):
            raise fail(node, f"({head} (?x - TYPE) FORMULA)")
        bound = typed(node.items[1].items, where[0], node.items[1].line)
        for v, t in bound:
            if not v.startswith("?") or (t != "object" and t not in types) or v in scope:
                raise fail(node, f"{head}: {v!r} - {t!r} needs a new ?variable of a domain type")
        body = _formula(node.items[2], scope | {v for v, _ in bound}, types, preds, where)
        if body is None or not bound:
            raise fail(node, f"({head} ...) needs a variable and a non-empty formula")
        for v, t in reversed(bound):
            body = Quantified(head, v, SEGMENT_TYPE if t == "object" else t, body)
        return body
    if head in CONNECTIVES:
        raise fail(node, f"{head!r} is not supported in a precondition (and, or, not, forall, exists)")
    args = [t.value for t in node.items[1:] if isinstance(t, Tok)]
    if head not in preds:
        raise fail(node, f"unknown predicate {head!r} (domain predicates: {', '.join(preds)})")
    if len(args) != len(node.items) - 1 or len(args) != len(preds[head]):
        raise fail(node, f"({head} ...) takes {len(preds[head])} argument(s), each a ?variable")
    for a in args:
        if a not in scope:
            raise fail(node, f"{a!r} in ({head} {' '.join(args)}) is not the action's parameter or a quantified variable "
                             f"(in scope: {', '.join(sorted(scope))})")
    if len(set(args)) != len(args):
        raise fail(node, f"({head} {' '.join(args)}) relates a segment to itself")
    return Atom(head, tuple(args))


def read_problem(path: str | Path, domain: Domain | None = None) -> Problem:
    """Read a problem: objects, goal literals (bare, negated or an ``(and ...)``), scene."""
    path, text, root, secs = _read(path, "problem")
    p = str(path)
    name = name_of(root, "problem", p)
    dom_node = secs.get(":domain")
    if dom_node is None or len(dom_node.items) < 2 or not isinstance(dom_node.items[1], Tok):
        raise ProblemError(f"{p}:{root.line}: problem lacks (:domain NAME)")
    dom_name = dom_node.items[1].value
    domain = domain if domain is not None else _domain_beside(path, dom_node.line, dom_name)
    if dom_name.lower() != domain.name.lower():
        raise ProblemError(f"{p}:{dom_node.line}: problem is for domain {dom_name!r}, but {domain.path} defines {domain.name!r}")
    if ":goal" not in secs:
        raise ProblemError(f"{p}:{root.line}: problem has no (:goal ...)")
    objects: dict[str, str] = {}
    obj_node = secs.get(":objects")
    for obj, t in (typed(obj_node.items[1:], p, obj_node.line) if obj_node is not None else []):
        t = SEGMENT_TYPE if t == "object" else t
        if t not in domain.types:
            raise ProblemError(f"{p}:{obj_node.line}: object {obj!r} has unknown type {t!r} (domain types: {', '.join(domain.types)})")
        objects[obj] = t
    goal = _unique(_goal_literals(secs[":goal"], p, domain, objects), p)
    scene = directives(text).get("scene")
    problem = Problem(name, path, domain, objects, goal, (path.parent / scene[0]).resolve() if scene else None)
    _unique(problem.literals, p)  # a derived literal's body must not contradict another literal
    return problem


SHIPPED_DOMAINS = Path(__file__).resolve().parent.parent.parent / "domains"  # domains/<name>/domain.pddl of this checkout


def shipped_domain_file(name: str) -> Path:
    return SHIPPED_DOMAINS / name / "domain.pddl"


def _domain_beside(path: Path, line: int, dom_name: str) -> Domain:
    """The domain file one folder up or next to the problem; else the shipped domain the problem names."""
    cands = [path.parent.parent / "domain.pddl", path.parent / "domain.pddl"]
    if re.fullmatch(r"[a-z0-9_-]+", dom_name.lower()):  # a plain name, never a path
        cands.append(shipped_domain_file(dom_name.lower()))
    for cand in cands:
        if cand.exists():
            return read_domain(cand)
    shipped = ", ".join(sorted(d.name for d in SHIPPED_DOMAINS.iterdir() if (d / "domain.pddl").exists())) if SHIPPED_DOMAINS.is_dir() else "none"
    raise ProblemError(f"{path}:{line}: no domain.pddl next to the problem or one folder up, and no shipped domain {dom_name!r} "
                       f"(shipped: {shipped}); pass --domain-file")


def _unique(goal: list[Literal], p: str) -> list[Literal]:
    """The goal without repeats; a literal and its negation together are a contradiction."""
    seen: dict[tuple, Literal] = {}
    for lit in goal:
        key = (lit.atom.predicate, lit.atom.args)
        other = seen.get(key)
        if other is not None and other.atom.negated != lit.atom.negated:
            raise ProblemError(f"{p}:{lit.line}: contradictory goal: {lit} and {other} (line {other.line})")
        seen[key] = lit
    return list({(lit.atom.predicate, lit.atom.args, lit.atom.negated): lit for lit in goal}.values())


def _goal_literals(goal: Node, p: str, domain: Domain, objects: dict[str, str]) -> list[Literal]:
    if len(goal.items) != 2 or not isinstance(goal.items[1], Node):
        raise ProblemError(f"{p}:{goal.line}: (:goal ...) takes one formula: a literal or an (and ...) of literals")
    body = goal.items[1]
    out = [_literal(part, p, domain, objects) for part in (body.items[1:] if body.head() == "and" else [body])]
    if not out:
        raise ProblemError(f"{p}:{goal.line}: empty goal")
    return out


def _literal(part, p: str, domain: Domain, objects: dict[str, str]) -> Literal:
    if not isinstance(part, Node):
        raise ProblemError(f"{p}:{part.line}: expected a literal, got {part.value[:40]!r}")
    neg = part.head() == "not"
    atom = part
    if neg:
        if len(part.items) != 2 or not isinstance(part.items[1], Node):
            raise ProblemError(f"{p}:{part.line}: (not ...) takes one atom")
        atom = part.items[1]
    head = atom.head()
    if head in CONNECTIVES or head is None:
        raise ProblemError(f"{p}:{atom.line}: goals are conjunctions of literals; {head!r} is not supported here")
    args = [t.value for t in atom.items[1:] if isinstance(t, Tok)]
    shown = f"({head} {' '.join(args)})"
    if len(args) != len(atom.items) - 1:
        raise ProblemError(f"{p}:{atom.line}: arguments of {head!r} must be object names")
    if head not in domain.predicates:
        raise ProblemError(f"{p}:{atom.line}: unknown predicate {head!r} (domain predicates: {', '.join(domain.predicates)})")
    if neg and head in domain.derived:
        raise ProblemError(f"{p}:{part.line}: (not ({head} ...)): a negated derived predicate is a disjunction, and goals are "
                           f"conjunctions; negate the literals of its definition instead")
    want = domain.predicates[head]
    if len(args) != len(want):
        raise ProblemError(f"{p}:{atom.line}: predicate {head!r} takes {len(want)} argument(s), got {len(args)} in {shown}")
    for a in args:
        if a not in objects:
            raise ProblemError(f"{p}:{atom.line}: unknown object {a!r} in {shown} (objects: {', '.join(objects)})")
    if len(set(args)) != len(args):
        raise ProblemError(f"{p}:{atom.line}: {shown} relates an object to itself")
    return Literal(GroundAtom(head, tuple(args), neg), atom.line)
