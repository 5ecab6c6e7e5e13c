"""Checking a domain against the skills that are loaded: a step apart from reading it."""

from __future__ import annotations

from collections.abc import Iterable

from tamp.pddl.model import Domain, ProblemError


def check_skills(domain: Domain, skills: Iterable[str] | None = None) -> None:
    """Every action of ``domain`` must be a skill in ``skills`` (default: the registered skills, entry points included)."""
    if skills is None:
        from tamp.skills.registry import available_skills

        skills = available_skills()
    known = set(skills)
    for a in domain.actions.values():
        if a.name not in known:
            raise ProblemError(f"{domain.path}:{a.line}: action {a.name!r} is not a registered skill (registered: {', '.join(sorted(known))})")
