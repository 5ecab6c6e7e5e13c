"""Skill registry: built-ins plus every entry point in the group ``tamp.skills``.

A package adds a skill with one line in its ``pyproject.toml``::

    [project.entry-points."tamp.skills"]
    nudge = "my_pkg.nudge:Nudge"
"""

from __future__ import annotations

import logging
from importlib.metadata import entry_points

from tamp.skills.base import Skill

log = logging.getLogger(__name__)
GROUP = "tamp.skills"

_cache: dict[str, type[Skill]] | None = None


def _builtins() -> dict[str, type[Skill]]:
    from tamp.skills.pick_place import PickPlace
    from tamp.skills.push import Push

    return {"push": Push, "pick_place": PickPlace}


def _discover() -> dict[str, type[Skill]]:
    found = _builtins()
    for ep in entry_points(group=GROUP):
        try:
            cls = ep.load()
        except Exception as exc:  # a broken plugin must not hide the others
            log.warning("skill entry point %s = %s failed to load: %s", ep.name, ep.value, exc)
            continue
        if not (isinstance(cls, type) and issubclass(cls, Skill)):
            log.warning("skill entry point %s = %s is not a Skill subclass; ignored", ep.name, ep.value)
            continue
        if ep.name != cls.name:
            log.warning("skill entry point %s names class %s whose name is %r; using %r", ep.name, ep.value, cls.name, cls.name)
        prev = found.get(cls.name)
        if prev is not None and prev is not cls:
            log.warning("skill %r from %s shadows %s.%s", cls.name, ep.value, prev.__module__, prev.__qualname__)
        found[cls.name] = cls
    return found


def available_skills(refresh: bool = False) -> dict[str, type[Skill]]:
    """Name -> skill class of every registered skill."""
    global _cache
    if _cache is None or refresh:
        _cache = _discover()
    return dict(_cache)


def get_skill(name: str) -> Skill:
    """An instance of the skill called ``name``; unknown names list the known ones."""
    skills = available_skills()
    if name not in skills:
        raise KeyError(f"unknown skill {name!r}; registered skills: {', '.join(sorted(skills))}")
    return skills[name]()
