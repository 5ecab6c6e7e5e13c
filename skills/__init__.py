"""Skills as operators: parametric robot skills found by name in a registry.

Built-in skills are ``push`` and ``pick_place``; other packages add skills
through the entry-point group ``tamp.skills`` (see the README).
"""

from tamp.skills.base import Param, Skill, SkillOutcome
from tamp.skills.registry import available_skills, get_skill

__all__ = ["Param", "Skill", "SkillOutcome", "available_skills", "get_skill"]
