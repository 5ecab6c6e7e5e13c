"""PDDL: the model (frozen types that print as PDDL), one reader with file:line errors, the skill check apart."""

from tamp.pddl.check import check_skills
from tamp.pddl.model import FIXTURE_TYPE, MOVABLE_TYPE, SEGMENT_TYPE, Action, Domain, Literal, Problem, ProblemError
from tamp.pddl.reader import read_domain, read_problem

__all__ = ["FIXTURE_TYPE", "MOVABLE_TYPE", "SEGMENT_TYPE", "Action", "Domain", "Literal", "Problem", "ProblemError",
           "check_skills", "read_domain", "read_problem"]
